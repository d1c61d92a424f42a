"""The device format of a parameter revision: what a prosthesis is loaded with, and what RegenLab
imports back.

The checksum is the SHA-256 of the canonical parameters: the complete `ControllerParams` as a
JSON object with its keys sorted, no whitespace (`","` and `":"` separators) and every number
written as the shortest text that reads back as the same float64 (Python's `repr`), UTF-8.  The
device recomputes it before it accepts the set, so a value changed in transit is refused.
"""

from __future__ import annotations

import hashlib
import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .control import ControllerParams
from .metadata import labelled

DEVICE_FORMAT = "regenlab.controller-parameters"
DEVICE_FORMAT_VERSION = 1


def canonical_parameters(params: ControllerParams) -> bytes:
    """The bytes the checksum is taken of (see the module docstring)."""
    return json.dumps(params.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=False).encode()


def parameters_sha256(params: ControllerParams) -> str:
    return hashlib.sha256(canonical_parameters(params)).hexdigest()


class DeviceParameterExport(BaseModel):
    """One approved revision in the device format."""

    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True,
                              json_schema_extra=labelled(format_version=("device format version", ""),
                                                         revision=("revision number", "")))

    format: Literal["regenlab.controller-parameters"] = DEVICE_FORMAT
    format_version: Literal[1] = DEVICE_FORMAT_VERSION
    revision_id: str = Field(min_length=1, max_length=64, description="The exported revision's id")
    revision: int = Field(ge=1, le=1_000_000, description="The revision's number in its patient's history")
    label: str = Field(max_length=200)
    parameters: ControllerParams
    checksum_sha256: str = Field(pattern=r"^[0-9a-f]{64}$",
                                 description="SHA-256 of the canonical parameters (lower-case hex)")
