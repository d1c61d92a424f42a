"""Request and response models of the drive designer routes (`/api/drive/...`).

Physical quantities carry the bounds of `regenlab_schema.quantities`; the bounds on grid
sizes, durations and gains keep one request within a couple of seconds of CPU; the core
checks the physics itself.  The request models for the core's rig, controller, scenario and
table axes take their defaults from the core's dataclasses (a test holds their fields to the
core's).  The response models of the core's result records are derived from the dataclasses
(`core_models.record_model`): the routes send the core's own `to_dict()` dictionaries, so the
numbers are exactly the core's and the documented shape is the core's.  Every number carries
its label, symbol and unit (`regenlab_schema.metadata`).
"""

from __future__ import annotations

import inspect
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from regenlab_core.pwm import emulation_linear, lookup, surfaces
from regenlab_core.pwm import metrics as pwm_metrics
from regenlab_core.pwm.damping_emulation import DampingRig, EmulationController, EmulationRun, EmulationScenario
from regenlab_core.pwm.emulation_summary import EmulationSummary
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams
from regenlab_schema.metadata import labelled
from regenlab_schema.quantities import (
    Bounds,
    CurrentA,
    DampingNmsRad,
    DutyCycle,
    FilterTimeConstantS,
    FrictionTorqueNm,
    InertiaKgM2,
    IntegralGainPerAS,
    LoopDelayS,
    MotorSpeedRadS,
    ProportionalGainPerA,
    TorqueAmplitudeNm,
    ViscousFrictionNmsRad,
)

from .core_models import record_model

# --- limits -----------------------------------------------------------------------------

MAX_GRID_POINTS = 201  #: per axis of the z(u, ω) grid (201 × 201 cells at most)
MAX_LINE_POINTS = 401  #: boundary line and torque–velocity speed samples
MAX_DUTY_LEVELS = 19
MAX_EMULATION_S = 3.0  #: simulated time of each emulation run [s]
MAX_FORCING_HZ = 20.0
MAX_TRACE_POINTS = 5000
MAX_LOCUS_POINTS = 1000
MAX_TABLE_CURRENTS = 1024
MAX_TABLE_VELOCITIES = 512
MAX_TABLE_CELLS = 131_072  #: 256 kB of int16, about a second to build and check

ForcingFrequencyHz = Bounds(0.1, MAX_FORCING_HZ, "Hz").annotated()  #: f of the external torque
EmulationTimeS = Bounds(0.0, MAX_EMULATION_S, "s", low_open=True).annotated()  #: a time within one run

_RIG, _GAINS, _SCENARIO, _AXES = DampingRig(), EmulationController(), EmulationScenario(), lookup.TableAxes()


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True)


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra=labelled())


def _shown(**fields: tuple[str, str]) -> ConfigDict:
    return ConfigDict(json_schema_extra=labelled(**fields))


def _table_4_1() -> PwmDriveParams:
    return PWM_DRIVE_PRESETS["table4.1"]


def _table_3_2() -> PwmDriveParams:
    return PWM_DRIVE_PRESETS["table3.2"]


# --- presets ----------------------------------------------------------------------------


class RigIn(_In):
    """The damping-emulation rig at the gearhead output (Table 4.1)."""

    model_config = _shown(inertia_kg_m2=("rig inertia", "I_0"), damping_nms_rad=("rig viscous damping", "B_0"),
                          coulomb_friction_nm=("rig Coulomb friction", "τ_0"))

    inertia_kg_m2: InertiaKgM2 = Field(_RIG.inertia_kg_m2, description="I_0, moment of inertia [kg·m²]")
    damping_nms_rad: ViscousFrictionNmsRad = Field(
        _RIG.damping_nms_rad, description="B_0, intrinsic viscous damping [N·m·s/rad]")
    coulomb_friction_nm: FrictionTorqueNm = Field(_RIG.coulomb_friction_nm, description="τ_0, Coulomb friction [N·m]")


class ControllerIn(_In):
    """PI current controller, velocity filter and digital-loop delays (sections 4.2–4.4)."""

    model_config = _shown(
        proportional_gain_per_a=("proportional gain", "k_P"), integral_gain_per_a_s=("integral gain", "k_I"),
        velocity_filter_time_constant_s=("velocity filter time constant", "T_F"),
        reference_delay_s=("reference delay", "τ_ref"), duty_delay_s=("duty delay", "τ_u"))

    proportional_gain_per_a: ProportionalGainPerA = Field(_GAINS.proportional_gain_per_a,
                                                          description="k_P, duty per ampere [1/A]")
    integral_gain_per_a_s: IntegralGainPerAS = Field(_GAINS.integral_gain_per_a_s, description="k_I [1/(A·s)]")
    velocity_filter_time_constant_s: FilterTimeConstantS = Field(_GAINS.velocity_filter_time_constant_s,
                                                                 description="T_F, velocity filter [s]")
    reference_delay_s: LoopDelayS = Field(_GAINS.reference_delay_s, description="Delay from q̂ to i_REF [s]")
    duty_delay_s: LoopDelayS = Field(_GAINS.duty_delay_s, description="Delay from the PI output to the bridge [s]")


class ScenarioIn(_In):
    """External torque a·sin(2πft) and the damping command B, stepping once (section 4.3.3)."""

    model_config = _shown(
        torque_amplitude_nm=("torque amplitude", "a"), frequency_hz=("forcing frequency", "f"),
        damping_nms_rad=("damping before the step", "B"), damping_after_nms_rad=("damping after the step", "B"),
        step_time_s=("step time", "t_step"), duration_s=("duration", "T"))

    torque_amplitude_nm: TorqueAmplitudeNm = Field(_SCENARIO.torque_amplitude_nm,
                                                   description="a, external torque amplitude [N·m]")
    frequency_hz: ForcingFrequencyHz = Field(_SCENARIO.frequency_hz, description="f, forcing frequency [Hz]")
    damping_nms_rad: DampingNmsRad = Field(_SCENARIO.damping_nms_rad,
                                                  description="B before the step [N·m·s/rad]")
    damping_after_nms_rad: DampingNmsRad = Field(_SCENARIO.damping_after_nms_rad,
                                                        description="B after the step [N·m·s/rad]")
    step_time_s: EmulationTimeS | None = Field(_SCENARIO.step_time_s,
                                               description="Time of the B step [s]; null: no step")
    duration_s: EmulationTimeS = Field(_SCENARIO.duration_s, description="Simulated time [s]")
    include_coulomb_friction: bool = Field(_SCENARIO.include_coulomb_friction, description="Add the rig's τ_0 to (4.7)")


class DrivePresetOut(_Out):
    id: str
    description: str
    params: PwmDriveParams


class EmulationCaseOut(_Out):
    id: str
    description: str
    controller_preset: str
    scenario: ScenarioIn


class DrivePresetsOut(_Out):
    """Built-in parameter sets: drives (Tables 3.2, 4.1), emulation controllers and cases."""

    drives: list[DrivePresetOut]
    controllers: dict[str, ControllerIn]
    emulation_cases: list[EmulationCaseOut]
    rig: RigIn


# --- surface (Figs 3.4 and 4.12) --------------------------------------------------------


class SurfaceIn(_In):
    model_config = _shown(
        omega_max_rad_s=("top motor speed", "ω_top"), omega_points=("speed samples", "N_ω"),
        duty_points=("duty samples", "N_u"), boundary_points=("boundary samples", "N_b"),
        output_speed_max_rad_s=("top output speed", "q̇_max"), speed_points=("output speed samples", "N_q̇"),
        duty_levels=("duty contours", "u"))

    drive: PwmDriveParams = Field(default_factory=_table_3_2)
    omega_max_rad_s: MotorSpeedRadS | None = Field(
        None, description="Top of the z(u, ω) speed axis [rad/s]; null: 1.25·ω_MAX")
    omega_points: int = Field(121, ge=2, le=MAX_GRID_POINTS, description="Speed samples of the z grid")
    duty_points: int = Field(101, ge=2, le=MAX_GRID_POINTS, description="Duty samples of the z grid")
    boundary_points: int = Field(121, ge=2, le=MAX_LINE_POINTS, description="Samples of the regime boundary")
    output_speed_max_rad_s: MotorSpeedRadS | None = Field(
        None,
        description="Output speed range ±q̇_max of Fig 4.12 [rad/s]; null: 1.25·ω_MAX/n")
    speed_points: int = Field(201, ge=2, le=MAX_LINE_POINTS, description="Output speed samples of Fig 4.12")
    duty_levels: list[DutyCycle] = Field(list(surfaces.DEFAULT_DUTY_LEVELS), min_length=0,
                                         max_length=MAX_DUTY_LEVELS, description="Duty contours of Fig 4.12 [1]")


DampingSurfaceOut = record_model(surfaces.DampingSurface, name="DampingSurfaceOut",
                                 grids=("damping_nms_rad", "avg_current_a", "regime"))
TorqueVelocityOut = record_model(surfaces.TorqueVelocityRegion, name="TorqueVelocityOut",
                                 grids=("contour_torque_nm", "contour_current_a"))


class SurfaceOut(_Out):
    surface: DampingSurfaceOut
    torque_velocity: TorqueVelocityOut


# --- metrics (Fig 3.5) ------------------------------------------------------------------


class MetricsIn(_In):
    model_config = _shown(omega_design_rad_s=("design speed", "ω_D"))

    drive: PwmDriveParams = Field(default_factory=_table_3_2)
    omega_design_rad_s: MotorSpeedRadS = Field(700.0, description="ω_D, design speed [rad/s]")


ControllabilityOut = record_model(pwm_metrics.ControllabilityMetrics, name="ControllabilityOut")
MetricSweepOut = record_model(pwm_metrics.MetricSweep, name="MetricSweepOut")


class MetricsOut(_Out):
    design: ControllabilityOut
    supply_voltage: MetricSweepOut = Field(description="1–48 V at the drive's PWM frequency")
    pwm_frequency: MetricSweepOut = Field(description="50 Hz–200 kHz at the drive's supply voltage")


# --- emulation (Figs 4.3–4.5) -----------------------------------------------------------


class EmulationIn(_In):
    model_config = _shown(max_points=("trace samples", "N_max"), locus_points=("root-locus samples", "N_B"))

    drive: PwmDriveParams = Field(default_factory=_table_4_1)
    rig: RigIn = Field(default_factory=RigIn)
    controller_preset: Literal["high", "moderate"] | None = Field(
        None, description="Built-in gains; used when `controller` is not given (default: high)")
    controller: ControllerIn | None = Field(None, description="Explicit gains instead of a preset")
    scenario: ScenarioIn = Field(default_factory=ScenarioIn)
    max_points: int = Field(2000, ge=100, le=MAX_TRACE_POINTS, description="Samples per returned trace, at most")
    locus_points: int = Field(400, ge=10, le=MAX_LOCUS_POINTS, description="B samples of the root locus, 0–10·B_MAX")

    @field_validator("controller")
    @classmethod
    def _one_controller(cls, value: ControllerIn | None, info: ValidationInfo) -> ControllerIn | None:
        if value is not None and info.data.get("controller_preset") is not None:
            raise ValueError("give controller_preset or controller, not both")
        return value


EmulationTraceOut = record_model(EmulationRun, name="EmulationTraceOut", exclude=("scenario",),
                                 add={"diverged": bool})
EmulationSummaryOut = record_model(
    EmulationSummary, name="EmulationSummaryOut", nullable_floats=True, add={"final_amplitude_ratio": float | None},
    description=f"{inspect.getdoc(EmulationSummary)}\n\nfinal_amplitude_ratio: the final peak velocity over the ideal "
                "damper's amplitude (4.9) [1].  A value that is not finite is sent as null.")


class EmulationRunOut(_Out):
    trace: EmulationTraceOut
    summary: EmulationSummaryOut


RootLocusOut = record_model(emulation_linear.RootLocus, name="RootLocusOut", exclude=("poles",),
                            add={"pole_real_per_s": list[list[float]], "pole_imag_rad_s": list[list[float]]},
                            description=f"{inspect.getdoc(emulation_linear.RootLocus)}\n\nThe complex poles are sent "
                                        "as their real and imaginary parts, pole_real_per_s and pole_imag_rad_s.")


class EmulationOut(_Out):
    controller: ControllerIn = Field(description="The gains used")
    b_max_nms_rad: float = Field(description="B_MAX = (k·n)²/R at the output, section 4.6")
    b_crit_nms_rad: float | None = Field(
        description="Stability limit of conventional emulation (4.10); null: stable up to 10·B_MAX")
    decimation: int = Field(description="Every how many simulated samples one is returned")
    conventional: EmulationRunOut
    passive: EmulationRunOut
    root_locus: RootLocusOut
    passive_pole_real_per_s: list[float] = Field(description="Eigenvalues of A in (4.13), independent of B")


# --- lookup table (4.15) ----------------------------------------------------------------


class TableResolutionIn(_In):
    """Table axes: current rows 0–current_max_a, motor speed columns 0–velocity_max_rad_s."""

    model_config = _shown(current_max_a=("top current row", "i_max"), n_current=("current rows", "N_i"),
                          velocity_max_rad_s=("top speed column", "ω_max"), n_velocity=("speed columns", "N_ω"))

    current_max_a: CurrentA = Field(_AXES.current_max_a, description="Top current row [A]")
    n_current: int = Field(_AXES.n_current, ge=2, le=MAX_TABLE_CURRENTS, description="Current rows")
    velocity_max_rad_s: MotorSpeedRadS = Field(_AXES.velocity_max_rad_s, description="Top speed column [rad/s]")
    n_velocity: int = Field(_AXES.n_velocity, ge=2, le=MAX_TABLE_VELOCITIES, validate_default=True,
                            description="Speed columns")

    @field_validator("n_velocity")
    @classmethod
    def _bounded_cells(cls, value: int, info: ValidationInfo) -> int:
        cells = value * info.data.get("n_current", 1)
        if cells > MAX_TABLE_CELLS:
            raise ValueError(f"n_current × n_velocity = {cells} cells exceeds the limit of {MAX_TABLE_CELLS}")
        return value


class LookupTableIn(_In):
    drive: PwmDriveParams = Field(default_factory=_table_3_2)
    resolution: TableResolutionIn = Field(default_factory=TableResolutionIn)


RegionErrorOut = record_model(lookup.RegionError, name="RegionErrorOut")
ErrorReportOut = record_model(lookup.ErrorReport, name="ErrorReportOut")
PlaneOut = record_model(lookup.PlaneFit, name="PlaneOut")


class CurrentAxisOut(_Out):
    min_a: float
    step_a: float
    count: int
    max_a: float


class VelocityAxisOut(_Out):
    min_rad_s: float
    step_rad_s: float
    count: int
    max_rad_s: float


class LookupTableOut(_Out):
    """The feedforward of section 4.4.2: int16 duties (units 1/duty_scale, −1 = use the plane (4.15))."""

    format: str
    format_version: int
    units: dict[str, str]
    duty_scale: int
    use_plane_sentinel: int
    evaluation: str
    current_axis: CurrentAxisOut
    velocity_axis: VelocityAxisOut
    plane: PlaneOut
    params: PwmDriveParams
    report: ErrorReportOut | None
    duty: list[list[int]]
