"""The fidelity report: every figure of the dissertation RegenLab recomputes, against it.

A figure (`FigureDefinition`) names where the dissertation gives it, what it is, its unit (SI),
the dissertation's value with a tolerance or its band, and why the tolerance is what it is.
`fidelity_report` computes each with a device profile and controller parameters and returns
one row per figure: RegenLab's value, the residual (value − the dissertation's value, or how
far outside the band, 0 inside), whether it is within tolerance, and the inputs used.

Three sources feed the rows, each computed once per process for given inputs:
- the swing model on the reference gait (`simulate.simulate_swing_reference`, (5.4)) at 0.8, 1.0
  and 1.2 m/s, baseline and optimised swing;
- a demo trial (`synthetic.generate_trial`, then `analysis.analyze`, in memory: the log file's
  round trip is tested elsewhere): 45 strides per speed at 500 Hz, seed 1, the controller switching
  every 15 strides, whole unflagged strides grouped by the speed they were generated at;
- the passive PWM drive of chapters 3–4 with the Table 3.2 and Table 4.1 parameter sets.
Bands written in the dissertation's words are quoted in each figure's reason.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from regenlab_schema import PWM_DRIVE_PRESETS, ControllerParams, DeviceProfile, PwmDriveParams

from .errors import ParameterError
from .pwm.metrics import DESIGN_SPEED_RAD_S

SPEEDS_M_S = (0.8, 1.0, 1.2)
SWING_CONFIGURATIONS = ("baseline", "optimized_swing")
#: The demo trial: `regenlab generate-trial --speeds 0.8,1.0,1.2 --strides 45 --seed 1`.
DEMO_STRIDES_PER_SPEED = 45
DEMO_SWITCH_EVERY = 15
DEMO_SAMPLE_RATE_HZ = 500.0
DEMO_SEED = 1
#: The lowest supply voltage of Fig 3.5's sweep (section 3.4.2) [V].
LOW_VOLTAGE_V = 1.0

Inputs = dict[str, Any]
Measure = Callable[["_Sources"], tuple[float, Inputs]]


@dataclass(frozen=True)
class Target:
    """The dissertation's figure: a printed value with a tolerance, or a band (None: unbounded)."""

    value: float | None = None
    tolerance: float | None = None
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if (self.value is None) != (self.tolerance is None):
            raise ParameterError("target", "a printed value needs its tolerance, and a tolerance its value")
        if self.value is None and self.low is None and self.high is None:
            raise ParameterError("target", "give a value with a tolerance or at least one end of a band")

    @property
    def bounds(self) -> tuple[float | None, float | None]:
        """The accepted interval: value ± tolerance, or the band."""
        if self.value is not None and self.tolerance is not None:
            return self.value - self.tolerance, self.value + self.tolerance
        return self.low, self.high

    def residual(self, value: float) -> float:
        """value − the printed value; for a band, how far below (negative) or above it, 0 inside."""
        if self.value is not None:
            return value - self.value
        if self.low is not None and value < self.low:
            return value - self.low
        if self.high is not None and value > self.high:
            return value - self.high
        return 0.0

    def holds(self, value: float) -> bool:
        """Within the tolerance or the band (a non-finite value never is)."""
        low, high = self.bounds
        return math.isfinite(value) and (low is None or value >= low) and (high is None or value <= high)

    def to_dict(self) -> dict[str, float | None]:
        low, high = self.bounds
        return {"value": self.value, "tolerance": self.tolerance, "low": low, "high": high}


@dataclass(frozen=True)
class FigureDefinition:
    """One figure of the dissertation that RegenLab recomputes."""

    id: str
    chapter: int
    reference: str  #: where the dissertation gives it: section, figure, table
    description: str
    unit: str  #: SI unit of the value ("1" dimensionless)
    target: Target
    tolerance_reason: str
    measure: Measure = field(repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "chapter": self.chapter, "reference": self.reference, "description": self.description,
                "unit": self.unit, "dissertation": self.target.to_dict(), "tolerance_reason": self.tolerance_reason}


@dataclass(frozen=True)
class FigureRow:
    """A figure with RegenLab's value, the residual, the verdict and the inputs used."""

    figure: FigureDefinition
    value: float
    residual: float
    ok: bool
    inputs: Inputs

    def to_dict(self) -> dict[str, Any]:
        finite = math.isfinite(self.value)
        return {**self.figure.to_dict(), "regenlab": self.value if finite else None,
                "residual": self.residual if finite else None, "ok": self.ok, "inputs": self.inputs}


@dataclass(frozen=True)
class FidelityReport:
    """Every requested figure's row, and the inputs shared by them."""

    rows: tuple[FigureRow, ...]
    profile: Inputs
    params: Inputs

    @property
    def passed(self) -> bool:
        return all(row.ok for row in self.rows)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(row.figure.id for row in self.rows if not row.ok)

    def row(self, figure_id: str) -> FigureRow:
        for candidate in self.rows:
            if candidate.figure.id == figure_id:
                return candidate
        raise ParameterError("figure_id", f"no figure {figure_id!r} in this report")

    def to_dict(self) -> dict[str, Any]:
        return {"figures": [row.to_dict() for row in self.rows], "passed": self.passed, "failed": list(self.failed),
                "profile": self.profile, "params": self.params}


# --- the inputs, and what is computed from them (once per process) ------------------------


def _digest(model: DeviceProfile | ControllerParams) -> str:
    return hashlib.sha256(model.model_dump_json().encode()).hexdigest()[:16]


def profile_inputs(profile: DeviceProfile) -> Inputs:
    """The device-profile fields the chapter 5 figures depend on most, and a digest of all of them."""
    drive, leg = profile.drive, profile.leg
    return {"sha256_16": _digest(profile), "friction_frame": drive.friction_frame,
            "inertia_about_knee_kg_m2": leg.inertia_about_knee_kg_m2, "com_distance_m": leg.com_distance_m,
            "embedded_power_w": drive.embedded_power_w}


def params_inputs(params: ControllerParams) -> Inputs:
    """The baseline extension ramp (the dissertation gives none of it) and a digest of all parameters."""
    return {"sha256_16": _digest(params),
            "baseline_extension_onset_knee_angle_rad": params.baseline_extension_onset_knee_angle_rad,
            "baseline_extension_time_constant_s": params.baseline_extension_time_constant_s,
            "baseline_extension_terminal_damping_nms_rad": params.baseline_extension_terminal_damping_nms_rad}


@dataclass(frozen=True)
class _SwingFigures:
    reverse_drive: float
    regen_efficiency: float
    extension_regeneration_j: float
    peak_flexion_rad: float
    terminal_knee_angle_rad: float
    terminal_knee_velocity_rad_s: float


@lru_cache(maxsize=32)
def _swing(profile_json: str, params_json: str, speed_m_s: float, configuration: str) -> _SwingFigures:
    from .simulate import simulate_swing_reference

    profile = DeviceProfile.model_validate_json(profile_json)
    params = ControllerParams.model_validate_json(params_json)
    r = simulate_swing_reference(speed_m_s, configuration, profile, params)
    joint = float(np.asarray(r.swing.joint_mech_j)[0])
    return _SwingFigures(
        reverse_drive=float(np.asarray(r.swing.motor_mech_j)[0]) / joint,
        regen_efficiency=float(np.asarray(r.swing.electrical_j)[0]) / joint,
        extension_regeneration_j=-float(np.asarray(r.swing_extension.electrical_j)[0]),
        peak_flexion_rad=float(r.peak_flexion_rad[0]),
        terminal_knee_angle_rad=float(r.terminal_knee_angle_rad[0]),
        terminal_knee_velocity_rad_s=float(r.terminal_knee_velocity_rad_s[0]),
    )


@dataclass(frozen=True)
class _DemoGroup:
    """Means over the unflagged whole strides of one controller at one walking speed."""

    n_strides: int
    reverse_drive: float
    regen_efficiency: float
    regeneration_j: float
    extension_regeneration_j: float
    extension_lead_j: float  #: swing extension's regeneration less the larger of the other two phases'
    clutch_j: float
    battery_j: float
    embedded_power_w: float


@dataclass(frozen=True)
class _DemoTrial:
    """The demo trial's groups by (speed, controller) and its clutches' energy over the whole log."""

    groups: dict[tuple[float, str], _DemoGroup]
    carrier_clutch_j: float
    ring_clutch_j: float


@lru_cache(maxsize=4)
def _demo(profile_json: str, params_json: str) -> _DemoTrial:
    from .analysis import analyze
    from .synthetic import TrialSpec, generate_trial

    profile = DeviceProfile.model_validate_json(profile_json)
    params = ControllerParams.model_validate_json(params_json)
    spec = TrialSpec(speeds_m_s=SPEEDS_M_S, strides_per_speed=DEMO_STRIDES_PER_SPEED, switch_every=DEMO_SWITCH_EVERY,
                     sample_rate_hz=DEMO_SAMPLE_RATE_HZ, seed=DEMO_SEED)
    trial = generate_trial(spec, profile, params)
    starts = np.array([truth.t_start_s for truth in trial.truth])
    groups: dict[tuple[float, str], list[Any]] = {}
    for stride in analyze(trial.samples).strides:
        if stride.flags:
            continue
        # the speed block the stride was generated in: the truth stride its middle falls in
        k = int(np.searchsorted(starts, 0.5 * (stride.t_start_s + stride.t_end_s))) - 1
        speed = SPEEDS_M_S[trial.truth[k].index // DEMO_STRIDES_PER_SPEED]
        groups.setdefault((speed, stride.controller), []).append(stride)
    samples = trial.samples
    clutch = {name: float(np.trapezoid(samples["battery_voltage_v"] * samples[name], samples.t_s))
              for name in ("clutch_carrier_current_a", "clutch_ring_current_a")}
    return _DemoTrial({key: _demo_group(strides) for key, strides in groups.items()},
                      clutch["clutch_carrier_current_a"], clutch["clutch_ring_current_a"])


def _demo_group(strides: list[Any]) -> _DemoGroup:
    def mean(values: list[float | None]) -> float:
        finite = [value for value in values if value is not None and math.isfinite(value)]
        return float(np.mean(finite)) if finite else math.nan

    return _DemoGroup(
        n_strides=len(strides),
        reverse_drive=mean([s.reverse_drive_efficiency for s in strides]),
        regen_efficiency=mean([s.regen_efficiency for s in strides]),
        regeneration_j=mean([-s.electrical_j for s in strides]),
        extension_regeneration_j=mean([-s.phases["swing_extension"].electrical_j for s in strides]),
        extension_lead_j=mean([-s.phases["swing_extension"].electrical_j + min(
            s.phases["stance_flexion"].electrical_j, s.phases["swing_flexion"].electrical_j) for s in strides]),
        clutch_j=mean([s.clutch_j for s in strides]),
        battery_j=mean([s.battery_j for s in strides]),
        embedded_power_w=mean([s.embedded_j / s.duration_s for s in strides]),
    )


@dataclass(frozen=True)
class _Sources:
    """What the figures are computed from; the heavy parts are cached per process."""

    profile: DeviceProfile
    params: ControllerParams

    def swing(self, speed_m_s: float, configuration: str) -> tuple[_SwingFigures, Inputs]:
        figures = _swing(self.profile.model_dump_json(), self.params.model_dump_json(), speed_m_s, configuration)
        return figures, {"source": "swing model, reference gait", "speed_m_s": speed_m_s,
                         "configuration": configuration, "sample_rate_hz": 1000.0,
                         "profile_sha256_16": _digest(self.profile), "params_sha256_16": _digest(self.params)}

    def demo_trial(self) -> tuple[_DemoTrial, Inputs]:
        trial = _demo(self.profile.model_dump_json(), self.params.model_dump_json())
        return trial, {"source": "demo trial (generate-trial, analyze)", "seed": DEMO_SEED,
                       "strides_per_speed": DEMO_STRIDES_PER_SPEED, "switch_every": DEMO_SWITCH_EVERY,
                       "sample_rate_hz": DEMO_SAMPLE_RATE_HZ,
                       "profile_sha256_16": _digest(self.profile), "params_sha256_16": _digest(self.params)}

    def demo(self, speed_m_s: float, configuration: str) -> tuple[_DemoGroup, Inputs]:
        trial, inputs = self.demo_trial()
        group = trial.groups.get((speed_m_s, configuration))
        if group is None:
            raise ParameterError("demo trial", f"no unflagged {configuration} stride at {speed_m_s} m/s")
        return group, {**inputs, "speed_m_s": speed_m_s, "configuration": configuration, "strides": group.n_strides}


def _drive_inputs(preset: str, **extra: Any) -> Inputs:
    drive = PWM_DRIVE_PRESETS[preset]
    return {"source": "passive PWM drive model", "drive": preset, "supply_voltage_v": drive.supply_voltage_v,
            "pwm_frequency_hz": drive.pwm_frequency_hz, **extra}


@lru_cache(maxsize=1)
def _table_3_2_metrics() -> tuple[float, float, float]:
    from .pwm.metrics import controllability_metrics

    metrics = controllability_metrics(PWM_DRIVE_PRESETS["table3.2"], DESIGN_SPEED_RAD_S)
    return metrics.range_score, metrics.linearity_score, metrics.generation_score


@lru_cache(maxsize=1)
def _low_voltage_linearity() -> float:
    from .pwm.metrics import linearity_score

    drive = PWM_DRIVE_PRESETS["table3.2"]
    low = PwmDriveParams(**{**drive.model_dump(), "supply_voltage_v": LOW_VOLTAGE_V})
    return linearity_score(low, DESIGN_SPEED_RAD_S)


@lru_cache(maxsize=2)
def _stability_limit(preset: str) -> float:
    from .pwm.damping_emulation import EMULATION_CONTROLLER_PRESETS, DampingRig
    from .pwm.emulation_linear import stability_limit

    return stability_limit(PWM_DRIVE_PRESETS["table4.1"], DampingRig(), EMULATION_CONTROLLER_PRESETS[preset])


# --- the figures --------------------------------------------------------------------------


def _chapter_3_4() -> list[FigureDefinition]:
    def metric(index: int) -> Measure:
        return lambda _sources: (_table_3_2_metrics()[index], _drive_inputs(
            "table3.2", omega_design_rad_s=DESIGN_SPEED_RAD_S))

    def linearity_drop(_sources: _Sources) -> tuple[float, Inputs]:
        return _table_3_2_metrics()[1] / _low_voltage_linearity(), _drive_inputs(
            "table3.2", omega_design_rad_s=DESIGN_SPEED_RAD_S, low_supply_voltage_v=LOW_VOLTAGE_V)

    def skew(_sources: _Sources) -> tuple[float, Inputs]:
        _range, linearity, generation = _table_3_2_metrics()
        return generation - linearity, _drive_inputs("table3.2", omega_design_rad_s=DESIGN_SPEED_RAD_S)

    def b_max(_sources: _Sources) -> tuple[float, Inputs]:
        drive = PWM_DRIVE_PRESETS["table4.1"]
        return drive.output_winding_short_circuit_damping_nms_rad, _drive_inputs(
            "table4.1", torque_constant_nm_per_a=drive.torque_constant_nm_per_a, gear_ratio=drive.gear_ratio,
            winding_resistance_ohm=drive.winding_resistance_ohm)

    def b_crit(preset: str) -> Measure:
        return lambda _sources: (_stability_limit(preset), _drive_inputs(
            "table4.1", rig="Table 4.1 (I_0, B_0)", controller_preset=preset))

    fig_3_5 = "Fig 3.5 (top), section 3.4.2"
    return [
        FigureDefinition(
            "ch3.range_score", 3, fig_3_5,
            f"Range metric S_R (3.22) at ω_D = {DESIGN_SPEED_RAD_S:g} rad/s, Table 3.2 drive at 24 V, 45 kHz",
            "1", Target(value=1.0, tolerance=1e-9),
            "stated, not read off the figure: 'At the nominal EPS voltage of 24 V, the range limitation issue is not "
            "present', i.e. S_R = 1 exactly (ω_MAX ≥ ω_D, (3.16)); the tolerance is float rounding", metric(0)),
        FigureDefinition(
            "ch3.generation_score", 3, fig_3_5, "Generation metric S_P (3.25) at ω_D, Table 3.2 drive at 24 V, 45 kHz",
            "1", Target(low=0.8, high=1.0),
            "stated in words: at 24 V 'the system is close to its maximum power transfer capability'; the figure's "
            "curve is not in the text, so 'close to' is taken as within 20 % of the MPT bound S_P = 1", metric(2)),
        FigureDefinition(
            "ch3.linearity_decay", 3, fig_3_5,
            "Linearity metric S_L (3.23) at 24 V over S_L at 1 V, Table 3.2 drive at 45 kHz", "1", Target(high=1.0),
            "stated in words: 'linearity monotonically decays' with supply voltage and is 'poor relative to lower "
            "voltages' at 24 V; the figure's values are not in the text, so only the direction is checked",
            linearity_drop),
        FigureDefinition(
            "ch3.generation_over_linearity", 3, "Fig 3.5 (bottom), section 3.4.2",
            "S_P − S_L at the nominal 45 kHz and 24 V, Table 3.2 drive", "1", Target(low=0.0),
            "stated in words: 'At the nominal PWM frequency of 45 kHz, the tradeoff is largely skewed towards higher "
            "power generation at the expense of nonlinear behavior'; only the direction is checked", skew),
        FigureDefinition(
            "ch4.b_max", 4, "Table 4.1, section 4.6", "Short-circuit damping B_MAX = (kn)²/R of the Table 4.1 rig",
            "N·m·s/rad", Target(value=1.93, tolerance=0.005),
            "printed to two decimals ('B_MAX = (kn)²/R ≈ 1.93 Nm·s/rad'): ±0.005 is its rounding", b_max),
        FigureDefinition(
            "ch4.b_crit.high", 4, "Fig 4.5, sections 4.3.2 and 4.5.1",
            "Stability limit B_crit of conventional damping emulation (4.10) with Fig 4.5's raised gains "
            "(preset 'high', digital-loop delays as Padé terms), Table 4.1 rig", "N·m·s/rad", Target(low=0.1, high=1.5),
            "Fig 4.5's gains are stable at B = 0.1 and unstable after the step to 1.5 N·m·s/rad, so B_crit lies "
            "between; the dissertation gives no gain values, and the rig's measured limit B ≈ 0.69 (section 4.5.1) "
            "was taken with other, unstated gains", b_crit("high")),
        FigureDefinition(
            "ch4.b_crit.moderate", 4, "Fig 4.4, section 4.3.3",
            "Stability limit B_crit of conventional damping emulation (4.10) with Fig 4.4's adequate gains "
            "(preset 'moderate'), Table 4.1 rig", "N·m·s/rad", Target(low=1.4),
            "Fig 4.4's conventional loop tracks B = 1.4 N·m·s/rad with an energy leak but stays stable, so B_crit "
            "is above 1.4; no upper end is given", b_crit("moderate")),
    ]


def _at(speed_m_s: float) -> str:
    return f"{speed_m_s:.1f}"


_REVERSE_DRIVE_REASON = (
    "'The ratio of mechanical energy at the motor and joint indicates the reverse drive efficiency of the system, "
    "between 30 and 40%'; ±0.02 for reading a per-stride scatter")


def _efficiency_reason(configuration: str, band: tuple[float, float]) -> str:
    stated = "baseline 10–15 %" if configuration == "baseline" else "optimised 20 %"
    return ("'going from 10 to 20% efficiency in low speeds and from 15 to 20% efficiency in high speeds' (section "
            f"5.5): {stated}; {band[0]:g}–{band[1]:g} for reading Fig 5.11's per-stride scatter")


_EXTENSION_REASON = {
    "baseline": "section 5.4.3: 'between 0.4 and 0.7 J for the baseline controller', read as swing extension (the "
                "sentence follows one on swing flexion, which 'is unaffected', yet its values differ by controller); "
                "widened to 0.25–0.8 J: the dissertation gives the baseline ramp's parameters only in Fig 5.6",
    "optimized_swing": "section 5.4.3: 'between 1 and 1.7 J for the two optimized cases', read as swing extension; "
                       "widened to 0.8–1.8 J for reading a per-stride scatter",
}


def _swing_figures(speed: float) -> list[FigureDefinition]:
    def swing(configuration: str, pick: Callable[[_SwingFigures], float]) -> Measure:
        def measure(sources: _Sources) -> tuple[float, Inputs]:
            figures, inputs = sources.swing(speed, configuration)
            return pick(figures), inputs

        return measure

    def gain(sources: _Sources) -> tuple[float, Inputs]:
        optimised, inputs = sources.swing(speed, "optimized_swing")
        baseline, _ = sources.swing(speed, "baseline")
        difference = optimised.regen_efficiency - baseline.regen_efficiency
        return difference, {**inputs, "configuration": "optimized_swing − baseline"}

    at, out = _at(speed), []
    where = f"swing model at {at} m/s"
    for configuration in SWING_CONFIGURATIONS:
        tag = f"{configuration}@{at}"
        band = (0.07, 0.17) if configuration == "baseline" else (0.16, 0.26)
        extension = (0.25, 0.8) if configuration == "baseline" else (0.8, 1.8)
        out += [
            FigureDefinition(f"ch5.swing.reverse_drive.{tag}", 5, "section 5.4.3, Fig 5.10",
                             f"Reverse-drive efficiency E_M/E_K over the swing, {configuration}, {where}", "1",
                             Target(low=0.28, high=0.42), _REVERSE_DRIVE_REASON,
                             swing(configuration, lambda f: f.reverse_drive)),
            FigureDefinition(f"ch5.swing.regen_efficiency.{tag}", 5, "Fig 5.11, sections 5.4.3 and 5.5",
                             f"Regeneration efficiency E_E/E_K over the swing, {configuration}, {where}", "1",
                             Target(low=band[0], high=band[1]), _efficiency_reason(configuration, band),
                             swing(configuration, lambda f: f.regen_efficiency)),
            FigureDefinition(f"ch5.swing.extension_regeneration.{tag}", 5, "section 5.4.3, Fig 5.10 (bottom rows)",
                             f"Regeneration −E_E in swing extension, {configuration}, {where}", "J",
                             Target(low=extension[0], high=extension[1]), _EXTENSION_REASON[configuration],
                             swing(configuration, lambda f: f.extension_regeneration_j)),
            FigureDefinition(f"ch5.swing.peak_flexion.{tag}", 5, "sections 5.3.3 and 5.4.2, Fig 5.9",
                             f"Peak swing knee flexion, {configuration}, {where}", "rad",
                             Target(low=math.radians(55.0), high=math.radians(70.0)),
                             "the swing-flexion goal is the 'biomimetic peak knee angle' (section 5.3.3); in Fig 5.9 "
                             "the controllers differ by 'about 4 degrees at 1.2 m/s' and stay 'within the able-bodied "
                             "reference range'; the figure's values are not in the text: 55–70° spans that range",
                             swing(configuration, lambda f: f.peak_flexion_rad)),
            FigureDefinition(f"ch5.swing.terminal_angle.{tag}", 5, "section 5.3.3",
                             f"Knee angle at heel strike, {configuration}, {where}", "rad",
                             Target(high=math.radians(5.0)),
                             "'the kinematic goal of full leg extension at the end of the swing phase is also "
                             "adequately achieved (within a few degrees)': at most 5°",
                             swing(configuration, lambda f: f.terminal_knee_angle_rad)),
        ]
    out += [
        FigureDefinition(f"ch5.swing.regen_gain@{at}", 5, "section 5.5, Fig 5.11",
                         f"Regeneration efficiency gained by the optimised swing over baseline, {where}", "1",
                         Target(low=0.04),
                         "'the overall regeneration efficiency was increased by about 10% over baseline behaviors "
                         "(going from 10 to 20% efficiency in low speeds and from 15 to 20% efficiency in high "
                         "speeds)': at least the 5 % of fast walking, less 0.01 for reading the figure", gain),
        FigureDefinition(f"ch5.swing.impact_velocity.baseline@{at}", 5, "sections 5.3.1 and 5.3.3",
                         f"Knee extension velocity at the hard stop (impact), baseline, {where}", "rad/s",
                         Target(low=math.radians(30.0), high=math.radians(250.0)),
                         "the baseline slows the shank to 'a comfortable level of terminal impact at the extension "
                         "hard stop (users find that some impact is useful …)' (section 5.3.1); the optimisation's "
                         "goal is 80 °/s, met within 'tens of degrees per second' (section 5.3.3); 30–250 °/s: "
                         "some impact, no slam, with a baseline ramp the dissertation shows only in Fig 5.6",
                         swing("baseline", lambda f: -f.terminal_knee_velocity_rad_s)),
    ]
    return out


def _demo_figures(speed: float) -> list[FigureDefinition]:
    def demo(configuration: str, pick: Callable[[_DemoGroup], float]) -> Measure:
        def measure(sources: _Sources) -> tuple[float, Inputs]:
            group, inputs = sources.demo(speed, configuration)
            return pick(group), inputs

        return measure

    def gain(sources: _Sources) -> tuple[float, Inputs]:
        optimised, inputs = sources.demo(speed, "optimized_swing")
        baseline, base_inputs = sources.demo(speed, "baseline")
        return optimised.regeneration_j - baseline.regeneration_j, {
            **inputs, "configuration": "optimized_swing − baseline",
            "strides": [base_inputs["strides"], optimised.n_strides]}

    def stance_gain(sources: _Sources) -> tuple[float, Inputs]:
        stance, inputs = sources.demo(speed, "optimized_stance_swing")
        swing, swing_inputs = sources.demo(speed, "optimized_swing")
        return stance.regeneration_j - swing.regeneration_j, {
            **inputs, "configuration": "optimized_stance_swing − optimized_swing",
            "strides": [swing_inputs["strides"], stance.n_strides]}

    def stance_share(sources: _Sources) -> tuple[float, Inputs]:
        stance, inputs = sources.demo(speed, "optimized_stance_swing")
        swing, swing_inputs = sources.demo(speed, "optimized_swing")
        extra = stance.regeneration_j - swing.regeneration_j
        return (swing.battery_j - stance.battery_j) / extra, {
            **inputs, "configuration": "optimized_stance_swing − optimized_swing",
            "strides": [swing_inputs["strides"], stance.n_strides], "extra_regeneration_j": extra}

    at, out = _at(speed), []
    where = f"demo trial at {at} m/s, mean of whole strides"
    for configuration in SWING_CONFIGURATIONS:
        tag = f"{configuration}@{at}"
        efficiency = (0.07, 0.17) if configuration == "baseline" else (0.15, 0.26)
        regeneration = (1.0, 3.0) if configuration == "baseline" else (1.5, 4.0)
        extension = (0.25, 0.8) if configuration == "baseline" else (0.8, 1.8)
        out += [
            FigureDefinition(f"ch5.demo.reverse_drive.{tag}", 5, "section 5.4.3, Fig 5.10",
                             f"Reverse-drive efficiency E_M/E_K per stride, {configuration}, {where}", "1",
                             Target(low=0.28, high=0.42), _REVERSE_DRIVE_REASON,
                             demo(configuration, lambda g: g.reverse_drive)),
            FigureDefinition(f"ch5.demo.regen_efficiency.{tag}", 5, "Fig 5.11, sections 5.4.3 and 5.5",
                             f"Regeneration efficiency E_E/E_K per stride, {configuration}, {where}", "1",
                             Target(low=efficiency[0], high=efficiency[1]),
                             _efficiency_reason(configuration, efficiency),
                             demo(configuration, lambda g: g.regen_efficiency)),
            FigureDefinition(f"ch5.demo.regeneration.{tag}", 5, "section 5.6, Fig 5.10",
                             f"Regeneration −E_E per stride, {configuration}, {where}", "J",
                             Target(low=regeneration[0], high=regeneration[1]),
                             "'the motor regenerates between 1.5 and 4 J per stride with the optimized control laws "
                             "(increasing with walking speed)'" if configuration != "baseline" else
                             "about 1 J per stride below the optimised laws' 1.5–4 J (sections 5.4.4 and 5.6): "
                             "1–3 J, for reading a per-stride scatter",
                             demo(configuration, lambda g: g.regeneration_j)),
            FigureDefinition(f"ch5.demo.extension_regeneration.{tag}", 5, "section 5.4.3, Fig 5.10 (bottom rows)",
                             f"Regeneration −E_E in swing extension per stride, {configuration}, {where}", "J",
                             Target(low=extension[0], high=extension[1]), _EXTENSION_REASON[configuration],
                             demo(configuration, lambda g: g.extension_regeneration_j)),
            FigureDefinition(f"ch5.demo.extension_largest.{tag}", 5, "sections 5.3.1 and 5.4.3, Fig 5.10",
                             f"Regeneration in swing extension less the larger of stance flexion's and swing "
                             f"flexion's, per stride, {configuration}, {where}", "J", Target(low=0.0),
                             "section 5.3.1: 'extension providing the largest amount of negative joint energy', and "
                             "section 5.4.3 quotes swing extension's regeneration as the phase the laws change "
                             "(0.4–0.7 J baseline, 1–1.7 J optimised) with stance flexion's smaller except under "
                             "the stance law: read as swing extension regenerating the most of the three phases",
                             demo(configuration, lambda g: g.extension_lead_j)),
            FigureDefinition(f"ch5.demo.clutch.{tag}", 5, "section 5.4.4, Figs 5.12–5.13",
                             f"Clutch energy per stride, {configuration}, {where}", "J", Target(low=4.0, high=6.0),
                             "'the clutches … and the embedded system … consume approximately twice' the 1.5–4 J "
                             "regenerated (section 5.6), with hold currents of 'about a quarter of an Ampere' (ring) "
                             "and 'close to 1 A' on average (carrier, section 5.4.4): 4–6 J per stride",
                             demo(configuration, lambda g: g.clutch_j)),
        ]
    out += [
        FigureDefinition(f"ch5.demo.regen_gain@{at}", 5, "sections 5.4.4 and 5.6",
                         f"Regeneration gained per stride by the optimised swing over baseline, {where}", "J",
                         Target(low=0.3, high=1.5),
                         "'about 1 J per stride lower energy demand with the optimized control laws' and 'an overall "
                         "increase of about 1 J in regeneration per level walking stride': 0.3–1.5 J", gain),
        FigureDefinition(f"ch5.demo.stance_law_battery_share@{at}", 5, "section 5.4.4, Fig 5.13",
                         f"Share of the stance-optimised configuration's extra regeneration over optimised swing that "
                         f"reaches the battery, {where}", "1", Target(high=0.5),
                         "'while the stance optimized configuration causes more regeneration, … that additional power "
                         "is not reflected in the battery because the higher motor current in stance flexion causes "
                         "an increased demand of power in the carrier clutch': at most half of it", stance_share),
        *([FigureDefinition(f"ch5.demo.stance_law_gain@{at}", 5, "section 5.4.3, Fig 5.10",
                            "Regeneration gained per stride by the stance flexion law (5.5) over optimised swing, "
                            f"{where}",
                            "J", Target(value=0.35, tolerance=0.15),
                            "'additional 0.35 J relative to optimization of swing alone at 0.8 m/s'; ±0.15 J for "
                            "reading the per-stride scatter of Fig 5.10", stance_gain)] if speed == 0.8 else []),
        FigureDefinition(f"ch5.demo.embedded_power@{at}", 5, "section 5.4.4",
                         f"Embedded-system energy per stride over the stride's duration, baseline, {where}", "W",
                         Target(value=1.2, tolerance=0.05),
                         "'current to power the embedded system and sensors (around 1.2 W or 75 mA continuously)': "
                         "±0.05 W is the rounding of the printed 1.2 W",
                         demo("baseline", lambda g: g.embedded_power_w)),
    ]
    return out


def _carrier_over_ring(sources: _Sources) -> tuple[float, Inputs]:
    trial, inputs = sources.demo_trial()
    return trial.carrier_clutch_j / trial.ring_clutch_j, {
        **inputs, "carrier_clutch_j": trial.carrier_clutch_j, "ring_clutch_j": trial.ring_clutch_j}


def _all_figures() -> tuple[FigureDefinition, ...]:
    figures = _chapter_3_4()
    for speed in SPEEDS_M_S:
        figures += _swing_figures(speed)
    for speed in SPEEDS_M_S:
        figures += _demo_figures(speed)
    figures.append(FigureDefinition(
        "ch5.demo.carrier_over_ring", 5, "section 5.6, Fig 5.12",
        "Carrier clutch energy over ring clutch energy, the whole demo trial (all speeds and controllers)", "1",
        Target(low=4.0),
        "'the activation of the carrier clutch required at least four times more power per stride than the "
        "activation of the ring clutch'", _carrier_over_ring))
    ids = [figure.id for figure in figures]
    assert len(set(ids)) == len(ids), "figure ids must be unique"
    return tuple(figures)


#: Every figure of the dissertation RegenLab recomputes, in report order.
FIGURES: tuple[FigureDefinition, ...] = _all_figures()
FIGURE_IDS: tuple[str, ...] = tuple(figure.id for figure in FIGURES)


def fidelity_report(profile: DeviceProfile | None = None, params: ControllerParams | None = None, *,
                    only: Collection[str] | None = None) -> FidelityReport:
    """Compute every figure (or those in `only`) with a device profile and controller parameters
    (default `DeviceProfile()` / `ControllerParams()`): chapter 3 Fig 3.5, chapter 4 Table 4.1 and
    Figs 4.4–4.5, chapter 5 sections 5.3–5.6 (Figs 5.9–5.13)."""
    profile = profile or DeviceProfile()
    params = params or ControllerParams()
    if only is not None:
        unknown = sorted(set(only) - set(FIGURE_IDS))
        if unknown:
            raise ParameterError("only", f"unknown figure ids {unknown}")
    sources = _Sources(profile, params)
    rows = []
    for figure in FIGURES:
        if only is not None and figure.id not in only:
            continue
        value, inputs = figure.measure(sources)
        value = float(value)
        residual = figure.target.residual(value)
        rows.append(FigureRow(figure, value, residual, figure.target.holds(value), inputs))
    return FidelityReport(tuple(rows), profile_inputs(profile), params_inputs(params))
