"""The record of an identification: what `regenlab identify --json` prints, plus the whole
identified profile and the torque points a plot needs (`regenlab_core.identify.identification_record`).

The drive friction (and the leg, when identified) is in the frame and with the field names of the
profile it was identified against (`friction_frame`); `ci95` and `estimates` keep the fit's own
values, also where the profile holds a negative friction estimate at 0.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from .device import DeviceProfile, DriveParams, LegParams
from .metadata import labelled


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class StrideRejectionRecord(_Record):
    """A stride the identification left out, and why."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        index=("stride", "j"), t_start_s=("stride start", "t_0")))

    index: int = Field(description="Stride number in the trial (0 = the first complete stride)")
    t_start_s: float = Field(description="Time of the stride's heel strike [s]")
    reason: str = Field(description="Why it was left out (text, no unit)")


class IdentifiedTorque(_Record):
    """The friction torque at the knee of the used swing samples, implied by the shank's motion
    through (5.4) and n·k·i, and modelled by (5.1) with the identified friction; at most
    `MAX_TORQUE_POINTS` of the `n_samples`, evenly spaced in time."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        t_s=("time", "t"), implied_friction_torque_nm=("friction torque at the knee implied by (5.4)", "τ_F"),
        modelled_friction_torque_nm=("friction torque at the knee modelled by (5.1)", "τ̂_F"),
        n_samples=("swing samples used", "N")))

    t_s: list[float] = Field(description="Sample times [s]")
    implied_friction_torque_nm: list[float] = Field(description="Friction torque implied by (5.4) and n·k·i [N·m]")
    modelled_friction_torque_nm: list[float] = Field(description="Friction torque of (5.1), identified values [N·m]")
    n_samples: int = Field(description="Used swing samples, of which these are a selection")


class IdentificationRecord(_Record):
    """An identified drive (and leg), its 95 % intervals, fit quality and what was left out."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        r2=("coefficient of determination", "R²"), rms_residual_nm=("RMS residual torque", "τ_rms"),
        strides_used=("strides used", "n"), samples_used=("swing samples used", "N"),
        heel_strike_lead_s=("heel-strike lead", "Δt_HS")))

    drive: DriveParams = Field(description="The profile's drive with the identified friction (units per field)")
    leg: LegParams | None = Field(None, description="The identified leg (I, l = m·l/m); absent unless asked for")
    ci95: dict[str, tuple[float, float]] = Field(description="95 % interval of each estimate, by field (its unit)")
    r2: float | None = Field(description="Coefficient of determination of the torque balance [1]")
    rms_residual_nm: float = Field(description="RMS residual torque of the balance [N·m]")
    strides_used: int = Field(description="Strides whose swings the fit used")
    strides_rejected: list[StrideRejectionRecord] = Field(description="Strides left out, with the reason")
    samples_used: int = Field(description="Swing samples the fit used")
    samples_rejected: dict[str, int] = Field(description="Swing samples left out, by reason")
    heel_strike_lead_s: float = Field(description="How far before the load's F0 crossing the heel strike was put [s]")
    friction_frame: str = Field(description="Frame of the friction values (section 5.2.1): lead_screw or knee")
    estimates: dict[str, float] = Field(description="The fit's estimates, by field (unit of the field)")
    warnings: list[str] = Field(description="Human-readable warnings (text, no unit)")
    torque: IdentifiedTorque = Field(description="Modelled vs implied friction torque at the knee, for a plot")
    device: DeviceProfile = Field(description="The whole identified device profile: what adopting it stores")
    profile: DeviceProfile = Field(description="The device profile identified against (the one the trial's "
                                   "analysis applies): the known parameters and the frame of the friction")
