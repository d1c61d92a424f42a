"""Suggested control-law parameters: the real-time laws fitted to Appendix II's optimal swing.

For each walking speed the optimal current of swing flexion and of swing extension
(`swing.solve_swing_phase`, on the reference gait) emulates a knee damping B*(t) = −n·k·i*/θ̇_K.
The laws are fitted to those profiles across the speeds:

- swing flexion, (5.8) with (5.7): a motor damping held from toe-off, b_mot = (γ0 + γ1·w)/n(θ_K,TO)²;
  per speed the mean of B*/n² over the phase, carried to the knee at toe-off, then γ0, γ1 by least
  squares over the speeds;
- swing extension, (5.9): δ_M, δ0, δ1 by least squares of δ_M·w·sat((θ_on − θ_K)/θ_on) against B*
  over every extension sample of every speed, θ_on = θ_K(peak) − δ1·w − δ0.

The stance-flexion law (5.5) (β0, β1) is not part of Appendix II's swing problem and keeps its
values.  A fit outside the clinical ranges is fitted again within them (`fit_within_clinical`).
`optimal.suggestion` solves the optima and sets the suggestion beside the current and baseline
laws, for the service's jobs and `regenlab suggest` alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.control import clinical_range, outside_clinical_range

from .. import drive as drive_model
from ..simulate import simulate_swing_reference
from .swing import SwingPhaseSolution

FloatArray = npt.NDArray[np.float64]

SPEEDS_M_S = (0.8, 1.0, 1.2)


def _flexion_knee_damping(solution: SwingPhaseSolution, device: DeviceProfile) -> float:
    """The constant motor damping of (5.8) that B*(t) averages to over swing flexion, at the knee at toe-off."""
    n = drive_model.transmission_ratio(solution.knee_angle_rad, device.drive)
    motor = solution.knee_damping_nms_rad / n**2
    kept = np.isfinite(motor) & (solution.knee_velocity_rad_s > 0.0)
    return float(np.mean(motor[kept]) * n[0] ** 2)


def _extension_law(x: FloatArray, knee: FloatArray, peak: FloatArray, speed: FloatArray) -> FloatArray:
    """(5.9): δ_M·w·sat((θ_on − θ_K)/θ_on, 0, ∞), θ_on = θ_peak − δ1·w − δ0, for x = (δ_M, δ0, δ1)."""
    onset = peak - x[2] * speed - x[1]
    ramp = np.where(onset > 0.0, np.maximum((onset - knee) / np.where(onset > 0.0, onset, 1.0), 0.0), 0.0)
    return x[0] * speed * ramp


#: (5.9)'s (δ_M, δ0, δ1) bounds of the unconstrained fit: [lows], [highs]
EXTENSION_FIT_BOUNDS = ((0.0, -np.pi, -np.pi), (100.0, np.pi, np.pi))
EXTENSION_FIELDS = ("extension_delta_m_nms_rad_per_m_s", "extension_delta0_rad", "extension_delta1_rad_per_m_s")
FITTED_FIELDS = ("flexion_gamma0_nms_rad", "flexion_gamma1_nms_rad_per_m_s") + EXTENSION_FIELDS  #: what a fit changes


def _fit_extension(solutions: Sequence[SwingPhaseSolution], start: ControllerParams,
                   bounds: tuple[Sequence[float], Sequence[float]] = EXTENSION_FIT_BOUNDS) -> FloatArray:
    knee, peak, speed, target = [], [], [], []
    for solution in solutions:
        kept = np.isfinite(solution.knee_damping_nms_rad) & (solution.knee_velocity_rad_s < 0.0)
        knee.append(solution.knee_angle_rad[kept])
        target.append(solution.knee_damping_nms_rad[kept])
        peak.append(np.full(int(kept.sum()), solution.problem.initial_knee_angle_rad))
        speed.append(np.full(int(kept.sum()), solution.problem.walking_speed_m_s))
    knee_a, peak_a, speed_a, target_a = (np.concatenate(part) for part in (knee, peak, speed, target))
    x0 = np.clip([getattr(start, name) for name in EXTENSION_FIELDS], bounds[0], bounds[1])
    found = least_squares(lambda x: _extension_law(x, knee_a, peak_a, speed_a) - target_a, x0, bounds=bounds)
    return found.x


def reference_swing_figures(speed: float, configuration: str, device: DeviceProfile, params: ControllerParams) -> dict[str, float]:
    """The reference gait's swing at `speed` under the laws of `configuration` ((5.7)–(5.9) in
    (5.4)): each swing phase's electrical energy (5.3) [J], peak flexion [rad], terminal knee
    angle [rad] and velocity [rad/s]."""
    result = simulate_swing_reference(speed, configuration, device, params)
    return {"swing_flexion_electrical_j": float(np.asarray(result.swing_flexion.electrical_j)[0]),
            "swing_extension_electrical_j": float(np.asarray(result.swing_extension.electrical_j)[0]),
            "swing_electrical_j": float(np.asarray(result.swing.electrical_j)[0]),
            "peak_flexion_rad": float(result.peak_flexion_rad[0]),
            "terminal_knee_velocity_rad_s": float(result.terminal_knee_velocity_rad_s[0]),
            "terminal_knee_angle_rad": float(result.terminal_knee_angle_rad[0])}


def fit_laws(optima: Sequence[tuple[SwingPhaseSolution, SwingPhaseSolution]], device: DeviceProfile,
             current: ControllerParams,
             extension_bounds: tuple[Sequence[float], Sequence[float]] = EXTENSION_FIT_BOUNDS) -> ControllerParams:
    """`current` with (5.7)/(5.8)'s γ0, γ1 and (5.9)'s δ_M, δ0, δ1 fitted to optimal (flexion,
    extension) pairs of any speeds (module docstring), (5.9)'s within `extension_bounds`; one
    speed alone fits γ1 = 0."""
    speeds = np.array([flexion.problem.walking_speed_m_s for flexion, _ in optima], dtype=np.float64)
    flexion = np.array([_flexion_knee_damping(solution, device) for solution, _ in optima])
    if np.ptp(speeds) > 0.0:
        gamma1, gamma0 = np.polyfit(speeds, flexion, 1)
    else:
        gamma1, gamma0 = 0.0, float(np.mean(flexion))
    delta_m, delta0, delta1 = _fit_extension([extension for _, extension in optima], current, extension_bounds)
    return ControllerParams(**{**current.model_dump(), "flexion_gamma0_nms_rad": float(gamma0),
                               "flexion_gamma1_nms_rad_per_m_s": float(gamma1),
                               "extension_delta_m_nms_rad_per_m_s": float(delta_m),
                               "extension_delta0_rad": float(delta0), "extension_delta1_rad_per_m_s": float(delta1)})


def clamped_to_clinical(params: ControllerParams) -> ControllerParams:
    """`params` with every value outside its clinical range (Table 5.3's value and the sense of
    its law, `regenlab_schema.control`) moved to the nearer end."""
    values = params.model_dump()
    for name, value, allowed in outside_clinical_range(params):
        values[name] = min(max(value, allowed.low), allowed.high)
    return ControllerParams(**values)


def fit_within_clinical(pairs: Sequence[tuple[SwingPhaseSolution, SwingPhaseSolution]], device: DeviceProfile,
                        current: ControllerParams) -> tuple[ControllerParams, ControllerParams, list[dict[str, Any]]]:
    """The laws (5.7)/(5.8) and (5.9) fitted to the optima (`fit_laws`) and, if that fit leaves a
    clinical range (`x-clinical-range` of `ControllerParams`), fitted within them: (5.9)'s δ_M, δ0,
    δ1 fitted again with the ranges as bounds (clamping them one by one would throw away what the
    others could make up: on the reference gait the unconstrained δ0, δ1 lie far outside, and
    clamping them costs 7–13 % of the swing's regeneration at 0.8–1.2 m/s, refitting none),
    anything else still outside clamped to the nearer end.  (fitted, suggested, the values the fit
    put outside: {"name", "fitted", "suggested", "clinical_range": [low, high]})."""
    fitted = fit_laws(pairs, device, current)
    outside = outside_clinical_range(fitted)
    suggested = fitted
    if any(name in EXTENSION_FIELDS for name, _, _ in outside):
        bounds = ([clinical_range(name).low for name in EXTENSION_FIELDS],
                  [clinical_range(name).high for name in EXTENSION_FIELDS])
        suggested = fit_laws(pairs, device, current, extension_bounds=bounds)
    suggested = clamped_to_clinical(suggested)
    constrained = [{"name": name, "fitted": value, "suggested": getattr(suggested, name),
                    "clinical_range": [allowed.low, allowed.high]} for name, value, allowed in outside]
    return fitted, suggested, constrained
