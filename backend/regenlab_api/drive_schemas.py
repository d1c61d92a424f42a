"""Request and response models of the drive designer routes (`/api/drive/...`).

Physical quantities carry the bounds of `regenlab_schema.quantities`; the bounds on grid
sizes, durations and gains keep one request within a couple of seconds of CPU; the core
checks the physics itself.  Response models document the core's `to_dict()`
shapes (every array is a plain list, units in the names); the routes send the core's own
dictionaries, so the numbers are exactly the core's.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from regenlab_core.pwm.surfaces import DEFAULT_DUTY_LEVELS
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams
from regenlab_schema.quantities import (
    Bounds,
    CurrentA,
    DampingNmsPerRad,
    DutyCycle,
    FilterTimeConstantS,
    FrictionTorqueNm,
    InertiaKgM2,
    IntegralGainPerAS,
    LoopDelayS,
    MotorSpeedRadS,
    ProportionalGainPerA,
    TorqueAmplitudeNm,
    ViscousFrictionNmsPerRad,
)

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


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _table_4_1() -> PwmDriveParams:
    return PWM_DRIVE_PRESETS["table4.1"]


def _table_3_2() -> PwmDriveParams:
    return PWM_DRIVE_PRESETS["table3.2"]


# --- presets ----------------------------------------------------------------------------


class RigIn(_In):
    """The damping-emulation rig at the gearhead output (Table 4.1)."""

    inertia_kg_m2: InertiaKgM2 = Field(0.002, description="I_0, moment of inertia [kg·m²]")
    damping_nms_per_rad: ViscousFrictionNmsPerRad = Field(
        0.013, description="B_0, intrinsic viscous damping [N·m·s/rad]")
    coulomb_friction_nm: FrictionTorqueNm = Field(0.0173, description="τ_0, Coulomb friction [N·m]")


class ControllerIn(_In):
    """PI current controller, velocity filter and digital-loop delays (sections 4.2–4.4)."""

    proportional_gain_per_a: ProportionalGainPerA = Field(0.02, description="k_P, duty per ampere [1/A]")
    integral_gain_per_a_s: IntegralGainPerAS = Field(200.0, description="k_I [1/(A·s)]")
    velocity_filter_time_constant_s: FilterTimeConstantS = Field(5e-3, description="T_F, velocity filter [s]")
    reference_delay_s: LoopDelayS = Field(2e-3, description="Delay from q̂ to i_REF [s]")
    duty_delay_s: LoopDelayS = Field(1.5 / 5.8e3, description="Delay from the PI output to the bridge [s]")


class ScenarioIn(_In):
    """External torque a·sin(2πft) and the damping command B, stepping once (section 4.3.3)."""

    torque_amplitude_nm: TorqueAmplitudeNm = Field(0.5, description="a, external torque amplitude [N·m]")
    frequency_hz: ForcingFrequencyHz = Field(5.0, description="f, forcing frequency [Hz]")
    damping_nms_per_rad: DampingNmsPerRad = Field(0.1, description="B before the step [N·m·s/rad]")
    damping_after_nms_per_rad: DampingNmsPerRad = Field(1.5, description="B after the step [N·m·s/rad]")
    step_time_s: EmulationTimeS | None = Field(1.0, description="Time of the B step [s]; null: no step")
    duration_s: EmulationTimeS = Field(2.0, description="Simulated time [s]")
    include_coulomb_friction: bool = Field(False, description="Add the rig's τ_0 to (4.7)")


class DrivePresetOut(BaseModel):
    id: str
    description: str
    params: PwmDriveParams


class EmulationCaseOut(BaseModel):
    id: str
    description: str
    controller_preset: str
    scenario: ScenarioIn


class DrivePresetsOut(BaseModel):
    """Built-in parameter sets: drives (Tables 3.2, 4.1), emulation controllers and cases."""

    drives: list[DrivePresetOut]
    controllers: dict[str, ControllerIn]
    emulation_cases: list[EmulationCaseOut]
    rig: RigIn


# --- surface (Figs 3.4 and 4.12) --------------------------------------------------------


class SurfaceIn(_In):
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
    duty_levels: list[DutyCycle] = Field(list(DEFAULT_DUTY_LEVELS), min_length=0, max_length=MAX_DUTY_LEVELS,
                                     description="Duty contours of Fig 4.12 [1]")


class DampingSurfaceOut(BaseModel):
    """Fig 3.4 (a): |z(u, ω)| at the motor shaft, (3.15); grids indexed [speed][duty]."""

    duty: list[float]
    omega_rad_s: list[float]
    damping_nms_per_rad: list[list[float]]
    avg_current_a: list[list[float]]
    regime: list[list[int]]
    boundary_omega_rad_s: list[float]
    boundary_duty: list[float]
    boundary_damping_nms_per_rad: list[float]
    max_speed_rad_s: float
    short_circuit_damping_nms_per_rad: float
    regime_names: list[str]


class TorqueVelocityOut(BaseModel):
    """Fig 4.12: passively reachable torque at the gear output; contour j has duty duty_levels[j]."""

    gear_ratio: float
    output_speed_rad_s: list[float]
    motor_speed_rad_s: list[float]
    open_torque_nm: list[float]
    shorted_torque_nm: list[float]
    open_current_a: list[float]
    shorted_current_a: list[float]
    duty_levels: list[float]
    contour_torque_nm: list[list[float]]
    contour_current_a: list[list[float]]
    output_max_speed_rad_s: float
    output_short_circuit_damping_nms_per_rad: float


class SurfaceOut(BaseModel):
    surface: DampingSurfaceOut
    torque_velocity: TorqueVelocityOut


# --- metrics (Fig 3.5) ------------------------------------------------------------------


class MetricsIn(_In):
    drive: PwmDriveParams = Field(default_factory=_table_3_2)
    omega_design_rad_s: MotorSpeedRadS = Field(700.0, description="ω_D, design speed [rad/s]")


class ControllabilityOut(BaseModel):
    """S_R (3.22), S_L (3.23), S_P (3.25) of the requested drive at ω_D."""

    omega_design_rad_s: float
    range_score: float
    linearity_score: float
    linearity_error_estimate: float
    generation_score: float
    best_duty: float
    max_supply_power_w: float
    ideal_supply_power_w: float


class MetricSweepOut(BaseModel):
    """Fig 3.5: the metrics along `axis` (a PwmDriveParams field) at `values`."""

    axis: str
    values: list[float]
    range_score: list[float]
    linearity_score: list[float]
    generation_score: list[float]
    best_duty: list[float]
    omega_design_rad_s: float
    time_constant_s: float
    full_range_voltage_v: float


class MetricsOut(BaseModel):
    design: ControllabilityOut
    supply_voltage: MetricSweepOut = Field(description="1–48 V at the drive's PWM frequency")
    pwm_frequency: MetricSweepOut = Field(description="50 Hz–200 kHz at the drive's supply voltage")


# --- emulation (Figs 4.3–4.5) -----------------------------------------------------------


class EmulationIn(_In):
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


class EmulationTraceOut(BaseModel):
    """One run's samples (see `EmulationRun`): SI units in the names; power positive into the mechanism."""

    scheme: str
    diverged: bool
    diverged_at_s: float | None
    time_s: list[float]
    velocity_rad_s: list[float]
    filtered_velocity_rad_s: list[float]
    motor_current_a: list[float]
    motor_torque_nm: list[float]
    ideal_damper_torque_nm: list[float]
    duty: list[float]
    motor_power_w: list[float]
    motor_energy_j: list[float]
    active_energy_j: list[float]
    resistive_energy_j: list[float]
    supply_energy_j: list[float]
    magnetic_energy_j: list[float]
    damping_nms_per_rad: list[float]


class EmulationSummaryOut(BaseModel):
    """Figures of one run against the ideal damper (4.9); null where a value is undefined."""

    scheme: str
    peak_velocity_before_step_rad_s: float | None
    peak_velocity_final_rad_s: float | None
    ideal_peak_velocity_before_step_rad_s: float | None
    ideal_peak_velocity_final_rad_s: float
    final_amplitude_ratio: float | None
    diverged: bool
    diverged_at_s: float | None
    saturated: bool
    saturated_fraction: float
    active_energy_j: float
    net_motor_energy_j: float
    active_time_fraction: float
    max_magnetic_energy_j: float
    supply_energy_j: float


class EmulationRunOut(BaseModel):
    trace: EmulationTraceOut
    summary: EmulationSummaryOut


class RootLocusOut(BaseModel):
    """Poles of (4.10) over B (Fig 4.3); pole arrays indexed [B sample][pole]."""

    damping_nms_per_rad: list[float]
    pole_real_per_s: list[list[float]]
    pole_imag_rad_s: list[list[float]]
    max_real_part_per_s: list[float]


class EmulationOut(BaseModel):
    controller: ControllerIn = Field(description="The gains used")
    b_max_nms_per_rad: float = Field(description="B_MAX = (k·n)²/R at the output, section 4.6")
    b_crit_nms_per_rad: float | None = Field(
        description="Stability limit of conventional emulation (4.10); null: stable up to 10·B_MAX")
    decimation: int = Field(description="Every how many simulated samples one is returned")
    conventional: EmulationRunOut
    passive: EmulationRunOut
    root_locus: RootLocusOut
    passive_pole_real_per_s: list[float] = Field(description="Eigenvalues of A in (4.13), independent of B")


# --- lookup table (4.15) ----------------------------------------------------------------


class TableResolutionIn(_In):
    """Table axes: current rows 0–current_max_a, motor speed columns 0–velocity_max_rad_s."""

    current_max_a: CurrentA = Field(2.0, description="Top current row [A]")
    n_current: int = Field(400, ge=2, le=MAX_TABLE_CURRENTS, description="Current rows")
    velocity_max_rad_s: MotorSpeedRadS = Field(1200.0, description="Top speed column [rad/s]")
    n_velocity: int = Field(130, ge=2, le=MAX_TABLE_VELOCITIES, validate_default=True, description="Speed columns")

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


class RegionErrorOut(BaseModel):
    points: int
    max_abs_current_error_a: float
    rms_current_error_a: float
    max_abs_damping_error_nms_per_rad: float
    rms_damping_error_nms_per_rad: float
    max_damping_error_fraction_of_max: float


class ErrorReportOut(BaseModel):
    """Accuracy against the averaged model on a test grid `density` times finer than the cells."""

    density: int
    table: RegionErrorOut
    plane: RegionErrorOut


class PlaneOut(BaseModel):
    alpha1_a: float
    alpha2_a_s_per_rad: float
    alpha3_a: float
    max_residual_a: float
    rms_residual_a: float
    points: int
    fit_velocity_max_rad_s: float
    fit_current_max_a: float | None


class CurrentAxisOut(BaseModel):
    min_a: float
    step_a: float
    count: int
    max_a: float


class VelocityAxisOut(BaseModel):
    min_rad_s: float
    step_rad_s: float
    count: int
    max_rad_s: float


class LookupTableOut(BaseModel):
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
