"""Response models derived from the core's result dataclasses, field for field.

`record_model(Record)` is a pydantic model with the fields of the frozen dataclass `Record` in
its order, each typed as its `to_dict()` writes it into JSON: an array becomes a list (a list
of lists for the `grids`, 2-D arrays such as z(u, ω)), a tuple a list, a nested dataclass the
model derived from it before, a contract model (`PwmDriveParams`) itself.  The model's
description is the dataclass's docstring and every number's `x-unit` is the unit its name ends
in (`regenlab_schema.metadata`), so a field added, renamed or retyped in the core changes the
API's documented shape with it instead of leaving a hand-kept copy behind.  What a route
sends beyond the dataclass (a property such as `diverged`, arrays split into parts) is named
explicitly with `add`.

Extra keys are forbidden: the API fuzz checks every response against these schemas.
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Collection, Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, create_model

from regenlab_schema.metadata import labelled

_DERIVED: dict[type, type[BaseModel]] = {}


def _json_type(annotation: Any, *, grid: bool, nullable: bool, where: str) -> Any:
    """The JSON-side type of one dataclass field."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [_json_type(arg, grid=grid, nullable=False, where=where) for arg in args if arg is not type(None)]
        return typing.Union[tuple([*options, None])] if len(options) < len(args) else typing.Union[tuple(options)]
    if origin is np.ndarray:
        scalar = int if np.issubdtype(typing.get_args(args[1])[0], np.integer) else float
        return list[list[scalar]] if grid else list[scalar]  # type: ignore[valid-type]
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return list[_json_type(args[0], grid=False, nullable=False, where=where)]  # type: ignore[misc]
    if annotation in _DERIVED:
        return _DERIVED[annotation]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if annotation in (float, int, str, bool):
        return annotation | None if nullable and annotation is float else annotation
    raise TypeError(f"{where}: no JSON type for {annotation!r}; derive the nested record first or `add` the field")


def record_model(record: type, *, name: str, grids: Collection[str] = (), exclude: Collection[str] = (),
                 add: Mapping[str, Any] | None = None, nullable_floats: bool = False,
                 description: str | None = None) -> type[BaseModel]:
    """The response model of the core dataclass `record` (see the module docstring).

    `grids` names the 2-D array fields, `exclude` fields a route does not send, `add` extra
    fields (name → type) it does send; with `nullable_floats` every float may be null, for a
    route that sends non-finite values as null.  Nested dataclasses must be derived first."""
    if not dataclasses.is_dataclass(record):
        raise TypeError(f"{record!r} is not a dataclass")
    hints = typing.get_type_hints(record)
    names = [item.name for item in dataclasses.fields(record)]
    unknown = sorted((set(grids) | set(exclude)) - set(names))
    if unknown:
        raise TypeError(f"{record.__name__} has no field {', '.join(unknown)}")
    fields: dict[str, Any] = {
        field: (_json_type(hints[field], grid=field in grids, nullable=nullable_floats,
                           where=f"{record.__name__}.{field}"), ...)
        for field in names if field not in exclude
    }
    fields.update({field: (kind, ...) for field, kind in (add or {}).items()})
    model = create_model(name, __config__=ConfigDict(extra="forbid", json_schema_extra=labelled()),
                         __doc__=description or inspect.getdoc(record), **fields)
    _DERIVED[record] = model
    return model
