"""The `regenlab.pwm_drive` parameter set: a DC/BLDC motor braked passively by PWM shorting
of its leads through a bridge into a supply (dissertation chapters 3–4, Fig 3.3 (a)).

Two sets are built in: the dissertation's Table 3.2 (Maxon EC22 + IRFU1018E bridge at 24 V,
the model-validation bench, and the motor of the ECT knee of Table 5.2) and Table 4.1 (the
damping-emulation rig: EC-4pole 22 with a 72.1:1 gearhead at 16 V).  Table 4.1 does not list
the bridge and supply parasitics; its set takes R_E, R_ON, v_D and R_D from Table 3.2 (the
same MOSFET bridge design).  All quantities are SI and every field name carries its unit.
"""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import ConfigDict, Field, model_validator

from .device import MotorParams
from .metadata import labelled
from .quantities import (
    DiodeVoltageV,
    GearRatio,
    InductanceH,
    PwmFrequencyHz,
    SeriesResistanceOhm,
    SupplyVoltageV,
    SwitchResistanceOhm,
)

PWM_DRIVE_SCHEMA_VERSION = 1


class PwmDriveParams(MotorParams):
    """Motor, bridge, supply and gear of a passively switched drive (Table 3.1 symbols)."""

    model_config = ConfigDict(json_schema_extra=labelled(
        schema_version=("schema version", ""), winding_resistance_ohm=("winding resistance", "R_W"),
        torque_constant_nm_per_a=("torque constant", "k"), inductance_h=("winding inductance", "L"),
        supply_voltage_v=("supply voltage", "v_E"), supply_resistance_ohm=("supply resistance", "R_E"),
        switch_on_resistance_ohm=("MOSFET on resistance", "R_ON"),
        diode_forward_voltage_v=("diode forward voltage", "v_D"), diode_resistance_ohm=("diode resistance", "R_D"),
        pwm_frequency_hz=("PWM frequency", "f_PWM"), gear_ratio=("gear ratio (motor/output)", "n")),
        json_schema_serialization_defaults_required=True)

    schema_version: int = Field(PWM_DRIVE_SCHEMA_VERSION, description="Version of this parameter set's layout")
    name: str = Field("custom", max_length=80, description="Label shown with results")
    inductance_h: InductanceH = Field(28.3e-6, description="Motor winding inductance L [H]")
    supply_voltage_v: SupplyVoltageV = Field(24.0, description="Supply (EPS) voltage v_E [V]")
    supply_resistance_ohm: SeriesResistanceOhm = Field(0.1, description="Supply series resistance R_E [Ω]")
    switch_on_resistance_ohm: SwitchResistanceOhm = Field(8.1e-3, description="MOSFET on resistance R_ON [Ω]")
    diode_forward_voltage_v: DiodeVoltageV = Field(0.65, description="Diode forward voltage v_D [V]")
    diode_resistance_ohm: SwitchResistanceOhm = Field(18.2e-3, description="Diode series resistance R_D [Ω]")
    pwm_frequency_hz: PwmFrequencyHz = Field(45e3, description="PWM frequency 1/T_PWM [Hz]")
    gear_ratio: GearRatio = Field(1.0, description="Transmission ratio n, motor speed / output speed [1]")

    @property
    def pwm_period_s(self) -> float:
        """T_PWM [s]."""
        return 1.0 / self.pwm_frequency_hz

    @property
    def output_winding_short_circuit_damping_nms_rad(self) -> float:
        """B_MAX = (k·n)²/R_W at the gear output [N·m·s/rad] (section 4.6, from (4.16) at u = 1): the
        largest damping passive switching can emulate in steady state, ≈ 1.93 for Table 4.1."""
        return self.winding_short_circuit_damping_nms_rad * self.gear_ratio**2

    @model_validator(mode="after")
    def _known_version(self) -> "PwmDriveParams":
        if self.schema_version != PWM_DRIVE_SCHEMA_VERSION:
            raise ValueError(
                f"unknown pwm drive schema_version {self.schema_version}; this RegenLab reads version "
                f"{PWM_DRIVE_SCHEMA_VERSION}"
            )
        return self


_TABLE_3_2 = PwmDriveParams(name="table3.2")

_TABLE_4_1 = PwmDriveParams(
    name="table4.1",
    winding_resistance_ohm=0.527,
    torque_constant_nm_per_a=0.014,
    inductance_h=0.0503e-3,
    supply_voltage_v=16.0,
    pwm_frequency_hz=45e3,
    gear_ratio=72.1,
)

PwmDrivePreset = Literal["table3.2", "table4.1"]
PWM_DRIVE_PRESETS: dict[str, PwmDriveParams] = {"table3.2": _TABLE_3_2, "table4.1": _TABLE_4_1}

IDEAL_DRIVE = "ideal"  #: the knee's motor as an ideal damper: the saturated command realised exactly
#: What drives a simulated knee, by name: the ideal damper or a passive PWM preset (`--drive`, the API's `drive`).
KneeDriveName = Literal["ideal", "table3.2", "table4.1"]
KNEE_DRIVE_NAMES: tuple[str, ...] = get_args(KneeDriveName)
if KNEE_DRIVE_NAMES != (IDEAL_DRIVE, *PWM_DRIVE_PRESETS):
    raise RuntimeError("KneeDriveName must list the ideal drive and every PWM preset, in order")


def knee_drive_preset(name: str) -> PwmDriveParams | None:
    """The passive PWM drive a knee drive name stands for; None for the ideal damper."""
    if name not in KNEE_DRIVE_NAMES:
        raise ValueError(f"unknown drive {name!r}; one of {', '.join(KNEE_DRIVE_NAMES)}")
    return None if name == IDEAL_DRIVE else PWM_DRIVE_PRESETS[name]

