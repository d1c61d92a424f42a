"""The `regenlab.device` profile: drive, leg and patient parameters of one prosthesis fit.

Defaults are the dissertation's Table 5.2 (ECT drive in low gear, its friction read on the lead
screw where it was characterised) and its participant (85 kg); the leg's inertia and CoM
distance, which the dissertation does not give, are chosen as the README explains.  All
quantities are SI; each field name carries its unit.
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .layouts import NMS_RAD, OLD_NMS_RAD, LayoutStep, upgraded
from .metadata import labelled
from .quantities import (
    BodyMassKg,
    ComDistanceM,
    EmbeddedPowerW,
    FrictionCurrentSensitivityNmPerA,
    FrictionTorqueNm,
    GearRatio,
    InertiaKgM2,
    LegLengthM,
    SegmentMassKg,
    TorqueConstantNmPerA,
    TransmissionAlpha0,
    TransmissionAlpha1PerRad,
    TransmissionAlpha2PerRad2,
    ViscousFrictionNmsRad,
    WindingResistanceOhm,
    bounds_of,
)

DEVICE_SCHEMA_VERSION = 3
#: How each older layout of the profile becomes the next (see `layouts`): version 1 spelled
#: N·m·s/rad as `OLD_NMS_RAD`; version 2 read Table 5.2's friction at the knee and had a leg of
#: I = 0.25 kg·m², l = 0.25 m by default.
DEVICE_LAYOUT_STEPS: dict[int, LayoutStep] = {
    1: LayoutStep(renames={("drive", f"viscous_friction_{OLD_NMS_RAD}"): f"viscous_friction_{NMS_RAD}"}),
    2: LayoutStep(old_defaults={("drive", "friction_frame"): "knee", ("leg", "inertia_about_knee_kg_m2"): 0.25,
                                ("leg", "com_distance_m"): 0.25}),
}
#: the layout a stored profile without `schema_version` is read in unless it names its friction
#: frame (`DeviceProfile.read_stored`): the oldest, so that every old default it omits is kept
UNVERSIONED_STORED_LAYOUT = 1
#: where τ_C, b and β of (5.1) act: "lead_screw", the shaft below the low-gear stage where Table 5.2's
#: friction was characterised (reflected to the knee by n(θ)/N_LG), or "knee", applied literally in (5.1)
FrictionFrame = Literal["lead_screw", "knee"]
LOW_GEAR_STAGE_RATIO = 5.4  #: motor to lead screw in low gear, section 5.2.1 ("29.2:1 and 5.4:1")
SWING_RANGE_RAD = math.pi / 2  #: the low-gear knee range over which (5.2) must stay a gear ratio [rad]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_serialization_defaults_required=True)


class MotorParams(_Frozen):
    """A DC motor as every drive model of RegenLab sees it: torque constant k and winding
    resistance R_W (the ECT's of Table 5.2 by default, equal to Table 3.2's)."""

    model_config = ConfigDict(json_schema_extra=labelled(
        torque_constant_nm_per_a=("torque constant", "k"), winding_resistance_ohm=("winding resistance", "R_W")))

    torque_constant_nm_per_a: TorqueConstantNmPerA = Field(
        0.0105, description="Motor torque constant k [N·m/A] (Tables 3.2 and 5.2)"
    )
    winding_resistance_ohm: WindingResistanceOhm = Field(
        0.323, description="Motor winding resistance R [Ω] (Tables 3.2 and 5.2)"
    )

    @property
    def motor(self) -> "MotorParams":
        """The motor alone, to compare the motor of two parameter sets."""
        return MotorParams(torque_constant_nm_per_a=self.torque_constant_nm_per_a,
                           winding_resistance_ohm=self.winding_resistance_ohm)

    @property
    def winding_short_circuit_damping_nms_rad(self) -> float:
        """B_E = k²/R_W at the motor shaft, leads shorted through the winding alone [N·m·s/rad]
        (sections 3.2.1 and 5.7); the bridge's k²/(R_W + 2R_ON) is a different quantity."""
        return self.torque_constant_nm_per_a**2 / self.winding_resistance_ohm


class DriveParams(MotorParams):
    """ECT drive in low gear: motor, transmission parabola (5.2) and friction of (5.1)."""

    model_config = ConfigDict(json_schema_extra=labelled(
        torque_constant_nm_per_a=("torque constant", "k"), winding_resistance_ohm=("winding resistance", "R"),
        transmission_alpha0=("transmission ratio at extension", "α0"),
        transmission_alpha1_per_rad=("transmission ratio slope", "α1"),
        transmission_alpha2_per_rad2=("transmission ratio curvature", "α2"),
        coulomb_friction_nm=("Coulomb friction", "τ_C"), viscous_friction_nms_rad=("viscous friction", "b"),
        friction_current_sensitivity_nm_per_a=("friction per motor current", "β"),
        friction_frame=("friction frame", ""), low_gear_stage_ratio=("low-gear stage ratio", "N_LG"),
        embedded_power_w=("embedded-system power", "P_ES")))

    transmission_alpha0: TransmissionAlpha0 = Field(
        61.39, description="Transmission parabola α0 [-] in n(θ)=α2θ²+α1θ+α0 (5.2)"
    )
    transmission_alpha1_per_rad: TransmissionAlpha1PerRad = Field(
        25.96, description="Transmission parabola α1 [1/rad] (5.2)"
    )
    transmission_alpha2_per_rad2: TransmissionAlpha2PerRad2 = Field(
        -31.91, description="Transmission parabola α2 [1/rad²] (5.2)"
    )
    coulomb_friction_nm: FrictionTorqueNm = Field(0.033, description="Coulomb friction torque τ_C [N·m] (Table 5.2)")
    viscous_friction_nms_rad: ViscousFrictionNmsRad = Field(
        0.0022, description="Viscous friction b [N·m·s/rad] (Table 5.2)"
    )
    friction_current_sensitivity_nm_per_a: FrictionCurrentSensitivityNmPerA = Field(
        0.055, description="Friction sensitivity to motor current β [N·m/A] (Table 5.2)"
    )
    friction_frame: FrictionFrame = Field(
        "lead_screw", description="Where τ_C, b and β act: 'lead_screw' (below the low-gear stage, where Table 5.2's "
        "friction was characterised; at the knee τ_C and β scale by n(θ)/N_LG and b by its square) or 'knee' "
        "(Table 5.2 applied literally in (5.1))")
    low_gear_stage_ratio: GearRatio = Field(
        LOW_GEAR_STAGE_RATIO, description="N_LG, motor to lead screw in low gear [1] (section 5.2.1: 5.4:1)")
    embedded_power_w: EmbeddedPowerW = Field(
        1.2, description="Embedded system and sensors, continuous [W] (section 5.4.4)"
    )

    @model_validator(mode="after")
    def _transmission_within_gear_bounds_over_knee_range(self) -> "DriveParams":
        # n(θ) must stay a plausible gear ratio over the low-gear swing range (0..90°): at zero or
        # below torque would flip sign, and n² divides the commanded knee damping (control.py).
        theta_rad, n = self.transmission_extreme()
        if n not in bounds_of(GearRatio):
            raise ValueError(
                f"transmission ratio n(θ) = α2θ² + α1θ + α0 must stay within {bounds_of(GearRatio)} over "
                f"0–90°; it is {n:.3g} at θ = {math.degrees(theta_rad):.0f}°"
            )
        return self

    @property
    def friction_reflection(self) -> tuple[float, float]:
        """(r0, r1) with r(θ) = r0 + r1·n(θ) the ratio that carries τ_C, β|i| from their frame to the
        knee (b goes by r²): (1, 0) for the knee frame, (0, 1/N_LG) for the lead screw (section 5.2.1)."""
        if self.friction_frame == "knee":
            return 1.0, 0.0
        return 0.0, 1.0 / self.low_gear_stage_ratio

    def transmission_extreme(self) -> tuple[float, float]:
        """(θ [rad], n(θ)) of the smallest transmission ratio (5.2) over the 0–90° swing range:
        at an end of the range or at the parabola's vertex −α1/(2α2) when it lies inside."""
        a2, a1, a0 = self.transmission_alpha2_per_rad2, self.transmission_alpha1_per_rad, self.transmission_alpha0
        angles = [0.0, SWING_RANGE_RAD]
        if a2 != 0.0 and 0.0 < -a1 / (2.0 * a2) < SWING_RANGE_RAD:
            angles.append(-a1 / (2.0 * a2))
        return min(((theta, (a2 * theta + a1) * theta + a0) for theta in angles), key=lambda pair: pair[1])


class LegParams(_Frozen):
    """Prosthetic shank + foot as a pendulum about the knee (5.4)."""

    model_config = ConfigDict(json_schema_extra=labelled(
        shank_foot_mass_kg=("shank and foot mass", "m"), inertia_about_knee_kg_m2=("inertia about the knee", "I"),
        com_distance_m=("knee to centre of mass", "l")))

    shank_foot_mass_kg: SegmentMassKg = Field(
        3.0, description="Mass m of shank, prosthesis below the knee and foot [kg]"
    )
    inertia_about_knee_kg_m2: InertiaKgM2 = Field(
        0.30, description="Inertia I about the knee axis [kg·m²] (not given by the dissertation; README)")
    com_distance_m: ComDistanceM = Field(
        0.30, description="Distance l from knee axis to the shank+foot CoM [m] (not given by the dissertation; README)")

    @model_validator(mode="after")
    def _inertia_at_least_point_mass(self) -> "LegParams":
        point_mass = self.shank_foot_mass_kg * self.com_distance_m * self.com_distance_m
        if self.inertia_about_knee_kg_m2 < point_mass:
            raise ValueError(
                f"inertia_about_knee_kg_m2 = {self.inertia_about_knee_kg_m2:g} is below m·l² = {point_mass:.4g}, "
                "which no rigid body can have (parallel-axis theorem)"
            )
        return self


class DeviceProfile(_Frozen):
    """Everything RegenLab needs to know about one fitted prosthesis."""

    model_config = ConfigDict(json_schema_extra=labelled(
        schema_version=("schema version", ""), patient_body_mass_kg=("patient body mass", "m_B"),
        walking_speed_scale_m_per_rad=("walking-speed scale", "L")))

    schema_version: int = Field(DEVICE_SCHEMA_VERSION, description="Version of this profile's layout")
    drive: DriveParams = Field(default_factory=DriveParams, description="Drive parameters of the ECT low gear: motor, "
                               "transmission (5.2), friction (5.1) (units per field)")
    leg: LegParams = Field(default_factory=LegParams, description="Shank + foot pendulum about the knee (5.4) "
                           "(units per field)")
    patient_body_mass_kg: BodyMassKg = Field(85.0, description="Patient body mass [kg]")
    walking_speed_scale_m_per_rad: LegLengthM = Field(
        1.0,
        description="User-specific scale from mean stance shank angular velocity [rad/s] to walking speed [m/s] "
        "(section 5.5), i.e. an effective leg length [m]",
    )

    @model_validator(mode="before")
    @classmethod
    def _current_layout(cls, data: Any) -> Any:
        """A profile of an older layout version (a file, a log's record, a cache entry) in this one:
        its fields renamed, and the old defaults of the fields whose default changed where it omits
        them; an unknown version is an error naming the versions read.  Without a version it is
        read as its field names say, omitted fields taking today's defaults (a profile written now,
        in code or in a request); stored profiles are read through `read_stored`."""
        return upgraded(data, what="device profile", current=DEVICE_SCHEMA_VERSION, steps=DEVICE_LAYOUT_STEPS)

    @classmethod
    def read_stored(cls, document: Any) -> "DeviceProfile":
        """A stored profile (a device row, a log's `regenlab.device` record, a column-cache entry, a
        profile file), validated.  One without `schema_version` that does not name its friction
        frame was written before the lead-screw reading became the default, by hand or by another
        program, and is read in the oldest layout, UNVERSIONED_STORED_LAYOUT: each field it omits
        keeps the old default (friction at the knee, I = l = 0.25).  One that names its frame is
        read as its field names say, as the model validator reads it."""
        return cls.model_validate(stored_layout(document))

    @classmethod
    def read_stored_json(cls, raw: str | bytes) -> "DeviceProfile":
        """`read_stored` of a JSON text; invalid JSON is a ValidationError, as with model_validate_json."""
        try:
            document = json.loads(raw)
        except ValueError:
            return cls.model_validate_json(raw)  # raises the model's own JSON error
        return cls.read_stored(document)


def stored_layout(document: Any) -> Any:
    """`document` dated with UNVERSIONED_STORED_LAYOUT if it is a stored profile without
    `schema_version` and without `drive.friction_frame` (see `DeviceProfile.read_stored`)."""
    if not isinstance(document, dict) or "schema_version" in document:
        return document
    drive = document.get("drive")
    if isinstance(drive, dict) and "friction_frame" in drive:
        return document
    return {**document, "schema_version": UNVERSIONED_STORED_LAYOUT}
