"""The `regenlab.device` profile: drive, leg and patient parameters of one prosthesis fit.

Defaults are the dissertation's Table 5.2 (ECT drive in low gear) and its participant
(85 kg).  All quantities are SI; each field name carries its unit.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

DEVICE_SCHEMA_VERSION = 1


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class DriveParams(_Frozen):
    """ECT drive in low gear: motor, transmission parabola (5.2) and friction of (5.1)."""

    torque_constant_nm_per_a: float = Field(0.0105, gt=0, description="Motor torque constant k [N·m/A] (Table 5.2)")
    winding_resistance_ohm: float = Field(0.323, gt=0, description="Motor winding resistance R [Ω] (Table 5.2)")
    transmission_alpha0: float = Field(61.39, description="Transmission parabola α0 [-] in n(θ)=α2θ²+α1θ+α0 (5.2)")
    transmission_alpha1_per_rad: float = Field(25.96, description="Transmission parabola α1 [1/rad] (5.2)")
    transmission_alpha2_per_rad2: float = Field(-31.91, description="Transmission parabola α2 [1/rad²] (5.2)")
    coulomb_friction_nm: float = Field(0.033, ge=0, description="Coulomb friction torque τ_C [N·m] (Table 5.2)")
    viscous_friction_nms_per_rad: float = Field(0.0022, ge=0, description="Viscous friction b [N·m·s/rad] (Table 5.2)")
    friction_current_sensitivity_nm_per_a: float = Field(
        0.055, ge=0, description="Friction sensitivity to motor current β [N·m/A] (Table 5.2)"
    )
    embedded_power_w: float = Field(1.2, ge=0, description="Embedded system and sensors, continuous [W] (section 5.4.4)")

    @model_validator(mode="after")
    def _transmission_positive_over_knee_range(self) -> "DriveParams":
        # n(θ) must stay positive over the swing range used in low gear (0..90°) or torque would flip sign.
        import math

        for theta in (0.0, math.radians(45), math.radians(90)):
            n = self.transmission_alpha2_per_rad2 * theta**2 + self.transmission_alpha1_per_rad * theta
            if n + self.transmission_alpha0 <= 0:
                raise ValueError(
                    f"transmission ratio n(θ) must be positive over 0–90°; it is {n + self.transmission_alpha0:.3g} "
                    f"at θ = {math.degrees(theta):.0f}°"
                )
        return self


class LegParams(_Frozen):
    """Prosthetic shank + foot as a pendulum about the knee (5.4)."""

    shank_foot_mass_kg: float = Field(3.0, gt=0, description="Mass m of shank, prosthesis below the knee and foot [kg]")
    inertia_about_knee_kg_m2: float = Field(0.25, gt=0, description="Inertia I about the knee axis [kg·m²]")
    com_distance_m: float = Field(0.25, gt=0, description="Distance l from knee axis to the shank+foot CoM [m]")

    @model_validator(mode="after")
    def _inertia_at_least_point_mass(self) -> "LegParams":
        point_mass = self.shank_foot_mass_kg * self.com_distance_m**2
        if self.inertia_about_knee_kg_m2 < point_mass:
            raise ValueError(
                f"inertia_about_knee_kg_m2 = {self.inertia_about_knee_kg_m2:g} is below m·l² = {point_mass:.4g}, "
                "which no rigid body can have (parallel-axis theorem)"
            )
        return self


class DeviceProfile(_Frozen):
    """Everything RegenLab needs to know about one fitted prosthesis."""

    schema_version: int = Field(DEVICE_SCHEMA_VERSION, description="Version of this profile's layout")
    drive: DriveParams = Field(default_factory=DriveParams)
    leg: LegParams = Field(default_factory=LegParams)
    patient_body_mass_kg: float = Field(85.0, gt=0, le=400, description="Patient body mass [kg]")
    walking_speed_scale_m_per_rad: float = Field(
        1.0,
        gt=0,
        description="User-specific scale from mean stance shank angular velocity [rad/s] to walking speed [m/s] "
        "(section 5.5), i.e. an effective leg length [m]",
    )

    @model_validator(mode="after")
    def _known_version(self) -> "DeviceProfile":
        if self.schema_version != DEVICE_SCHEMA_VERSION:
            raise ValueError(
                f"unknown device profile schema_version {self.schema_version}; this RegenLab reads version "
                f"{DEVICE_SCHEMA_VERSION}"
            )
        return self
