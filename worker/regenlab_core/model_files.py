"""Parameter sets read from JSON files, with errors that name the file and the field."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from .errors import RegenLabError

Model = TypeVar("Model", bound=BaseModel)


class ModelFileError(RegenLabError):
    """A parameter file cannot be read or does not validate; the message names file and field."""


def load_model_file(model: type[Model], path: str | Path, what: str,
                    read: Callable[[bytes], Model] | None = None) -> Model:
    """`model` validated from the JSON file at `path`; `what` names the file in errors
    (for example "device profile"); `read` validates the file's bytes when the model reads
    stored documents its own way (`DeviceProfile.read_stored_json`)."""
    try:
        return (read or model.model_validate_json)(Path(path).read_bytes())
    except OSError as exc:
        raise ModelFileError(f"cannot read {what} {path}: {exc.strerror}") from exc
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "(top level)"
        raise ModelFileError(f"{what} {path}: field {where}: {first['msg']}") from exc
