"""Pydantic models of the two log channels' messages, and access to their JSON Schemas.

The JSON Schemas (`prosthesis_state.schema.json`, `prosthesis_state_block.schema.json`) are
the contract written into every log; these models mirror them field for field (a test
keeps them in agreement).  Units are in the field names and in the schemas' `x-unit` keyword.
Unknown extra fields are ignored, as the log contract says.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

SCHEMA_DIR = Path(__file__).resolve().parent
LOG_SCHEMA_VERSION = "1"
STATE_TOPIC = "/prosthesis/state"
STATE_BLOCK_TOPIC = "/prosthesis/state_block"
STATE_SCHEMA_NAME = "regenlab.ProsthesisState"
STATE_BLOCK_SCHEMA_NAME = "regenlab.ProsthesisStateBlock"
DEVICE_METADATA_NAME = "regenlab.device"

SCHEMA_FILES: dict[str, str] = {
    "ProsthesisState": "prosthesis_state.schema.json",
    "ProsthesisStateBlock": "prosthesis_state_block.schema.json",
    "DeviceProfile": "device.schema.json",
    "StrideRecord": "stride_record.schema.json",
    "PwmDriveParams": "pwm_drive.schema.json",
}


def schema_bytes(title: str) -> bytes:
    """The checked-in JSON Schema named by its title, exactly as stored (written into logs)."""
    return (SCHEMA_DIR / SCHEMA_FILES[title]).read_bytes()


@cache
def _schema(title: str) -> str:
    return schema_bytes(title).decode("utf-8")


def load_schema(title: str) -> dict[str, Any]:
    """The JSON Schema named by its title, parsed (a fresh dict each call)."""
    result: dict[str, Any] = json.loads(_schema(title))
    return result


class _Message(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore", strict=True, allow_inf_nan=False)


class ProsthesisState(_Message):
    """One sample on `/prosthesis/state` (schema `regenlab.ProsthesisState`)."""

    knee_angle_rad: float
    knee_velocity_rad_s: float
    shank_angle_rad: float
    shank_velocity_rad_s: float
    axial_force_n: float
    motor_current_a: float
    battery_current_a: float
    battery_voltage_v: float
    thigh_angle_rad: float | None = None
    motor_velocity_rad_s: float | None = None
    clutch_carrier_current_a: float | None = None
    clutch_ring_current_a: float | None = None
    commanded_damping_nms_rad: float | None = None
    gait_phase: str | None = None
    controller: str | None = None
    walking_speed_m_s: float | None = None
    shank_accel_x_m_s2: float | None = None
    shank_accel_y_m_s2: float | None = None


class ProsthesisStateBlock(_Message):
    """Many samples on `/prosthesis/state_block` (schema `regenlab.ProsthesisStateBlock`).

    Every field is an array with one value per entry of `t_s` [s, log-time base].
    """

    t_s: list[float]
    knee_angle_rad: list[float]
    knee_velocity_rad_s: list[float]
    shank_angle_rad: list[float]
    shank_velocity_rad_s: list[float]
    axial_force_n: list[float]
    motor_current_a: list[float]
    battery_current_a: list[float]
    battery_voltage_v: list[float]
    thigh_angle_rad: list[float] | None = None
    motor_velocity_rad_s: list[float] | None = None
    clutch_carrier_current_a: list[float] | None = None
    clutch_ring_current_a: list[float] | None = None
    commanded_damping_nms_rad: list[float] | None = None
    gait_phase: list[str] | None = None
    controller: list[str] | None = None
    walking_speed_m_s: list[float] | None = None
    shank_accel_x_m_s2: list[float] | None = None
    shank_accel_y_m_s2: list[float] | None = None
