"""A suggestion as the service and `regenlab suggest` run it: the optimal swing of every case
solved with progress, the laws fitted to it within their clinical ranges
(`suggest.fit_within_clinical`), and the record a clinician reads.

A case is one swing split into its two phases: the reference gait at one walking speed
(`reference_cases`), or one recorded stride (`recorded_cases`, from a `predict.PredictionBasis`).
Each phase is solved by shooting (`swing.solve_swing_phase`, Appendix II, (5.23)–(5.30)); a
stride whose shooting does not converge is reported with its residual and left out of the fit,
never used.  When a fitted value lies outside its clinical range, the suggestion is the fit
within the ranges (`suggest.fit_within_clinical`); `constrained` names every value the
unconstrained fit put outside, and the figures are those of the suggested set, the one that
becomes the draft revision.  The record also carries, for up to
`PLOTTED_CASES` cases, the optimal trajectories in the style of Figs 5.4–5.5 (knee angle and
velocity beside the nominal ones, the optimal current, the motor damping B*/n² against the
regenerating band 0 < B < B_E = k²/R).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from regenlab_schema import ControllerParams, DeviceProfile

from .. import drive as drive_model
from ..errors import ParameterError
from ..predict import PredictionBasis, predict_basis
from .servo import ShootingError
from .suggest import fit_within_clinical, reference_swing_figures
from .swing import SwingPhaseProblem, SwingPhaseSolution, recorded_phases, reference_phase, solve_swing_phase

Progress = Callable[[float, str], None]  #: (percent done, what is being done)

PLOTTED_CASES = 3
PLOT_POINTS = 200  #: samples kept per plotted phase
SOLVING_SHARE_PERCENT = 85.0  #: of the progress bar: the shootings; the rest fits and simulates
FIGURES = ("swing_flexion_electrical_j", "swing_extension_electrical_j", "swing_electrical_j", "peak_flexion_rad",
           "terminal_knee_velocity_rad_s")


@dataclass(frozen=True)
class SuggestionCase:
    """One swing to solve: its label in progress and results, and its two phases."""

    label: str
    flexion: SwingPhaseProblem
    extension: SwingPhaseProblem


def reference_cases(speeds_m_s: Sequence[float]) -> list[SuggestionCase]:
    """The reference gait at each speed, section 5.3.3's goals (`swing.reference_phase`)."""
    return [SuggestionCase(f"{speed:g} m/s", reference_phase(speed, "swing_flexion"),
                           reference_phase(speed, "swing_extension")) for speed in speeds_m_s]


def recorded_cases(basis: PredictionBasis, name: str) -> tuple[list[SuggestionCase], list[dict[str, Any]]]:
    """Every recorded stride of `basis` as a case (`swing.recorded_phases`: its own inputs of (5.4),
    section 5.3.3's goals), and the strides that cannot be one (no peak inside the swing, a
    non-uniform grid) with the reason."""
    cases, refused = [], []
    for swing in basis.swings:
        label = f"{name} stride {swing.index}"
        try:
            cases.append(SuggestionCase(label, *recorded_phases(swing)))
        except ParameterError as error:
            refused.append({"case": label, "phase": None, "error": str(error), "boundary_error": None})
    return cases, refused


def _solve_cases(cases: Sequence[SuggestionCase], device: DeviceProfile, progress: Progress
                 ) -> tuple[list[tuple[SuggestionCase, SwingPhaseSolution, SwingPhaseSolution]], list[dict[str, Any]]]:
    solved, failed = [], []
    total, done = 2 * len(cases), 0
    for case in cases:
        pair = []
        for problem in (case.flexion, case.extension):
            done += 1
            what = f"{problem.phase.replace('_', ' ')} of {case.label} ({done} of {total})"
            try:
                solution = solve_swing_phase(problem, device)
            except ShootingError as error:
                failed.append({"case": case.label, "phase": problem.phase, "error": str(error),
                               "boundary_error": error.residual if math.isfinite(error.residual) else None})
                progress(SOLVING_SHARE_PERCENT * done / total, f"{what}: not converged, residual {error.residual:.2g}")
                break
            pair.append(solution)
            progress(SOLVING_SHARE_PERCENT * done / total,
                     f"{what}: shooting residual {solution.boundary_error:.2g}")
        if len(pair) == 2:
            solved.append((case, pair[0], pair[1]))
        elif not pair:
            done += 1  # the extension of a flexion that failed is not attempted
    return solved, failed


def _downsampled(values: np.ndarray, every: int) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=np.float64)[::every]]


def _plotted_phase(case: SuggestionCase, solution: SwingPhaseSolution, device: DeviceProfile) -> dict[str, Any]:
    """One phase of a Fig 5.4/5.5-style plot: the optimum beside the nominal knee motion."""
    problem = solution.problem
    every = max(1, int(np.ceil(problem.t_s.shape[0] / PLOT_POINTS)))
    n = drive_model.transmission_ratio(solution.knee_angle_rad, device.drive)
    nominal_angle = problem.nominal_knee_angle_rad
    nominal_velocity = problem.nominal_knee_velocity_rad_s
    return {
        "case": case.label, "phase": problem.phase, "walking_speed_m_s": problem.walking_speed_m_s,
        "t_s": _downsampled(problem.t_s, every),
        "knee_angle_rad": _downsampled(solution.knee_angle_rad, every),
        "nominal_knee_angle_rad": None if nominal_angle is None else _downsampled(nominal_angle, every),
        "knee_velocity_rad_s": _downsampled(solution.knee_velocity_rad_s, every),
        "nominal_knee_velocity_rad_s": None if nominal_velocity is None else _downsampled(nominal_velocity, every),
        "current_a": _downsampled(solution.current_a, every),
        "motor_damping_nms_rad": _downsampled(solution.knee_damping_nms_rad / n**2, every),
        "energy_j": solution.energy_j, "boundary_error": solution.boundary_error, "iterations": solution.iterations,
    }


def _mean_figures(prediction: dict[str, Any]) -> dict[str, float]:
    """A prediction's strides averaged into the figures of `reference_swing_figures`."""
    strides = prediction["strides"]

    def mean(values: list[float]) -> float:
        return float(np.mean(values))

    flexion = mean([s["phases"]["swing_flexion"]["electrical_j"] for s in strides])
    extension = mean([s["phases"]["swing_extension"]["electrical_j"] for s in strides])
    return {"swing_flexion_electrical_j": flexion, "swing_extension_electrical_j": extension,
            "swing_electrical_j": flexion + extension,
            "peak_flexion_rad": mean([s["peak_flexion_rad"] for s in strides]),
            "terminal_knee_velocity_rad_s": mean([s["terminal_velocity_rad_s"] for s in strides])}


def _reference_rows(speeds_m_s: Sequence[float], device: DeviceProfile, current: ControllerParams,
                    suggested: ControllerParams) -> list[dict[str, Any]]:
    return [{"case": f"{speed:g} m/s", "walking_speed_m_s": speed, "n_strides": 1,
             "suggested": {k: v for k, v in reference_swing_figures(speed, "optimized_swing", device, suggested).items()
                           if k in FIGURES},
             "current": {k: v for k, v in reference_swing_figures(speed, "optimized_swing", device, current).items()
                         if k in FIGURES},
             "baseline": {k: v for k, v in reference_swing_figures(speed, "baseline", device, current).items()
                          if k in FIGURES}}
            for speed in speeds_m_s]


def _recorded_rows(basis: PredictionBasis, current: ControllerParams,
                   suggested: ControllerParams) -> list[dict[str, Any]]:
    speeds = [swing.inputs.walking_speed_m_s for swing in basis.swings]
    return [{"case": f"{len(basis.swings)} recorded strides", "walking_speed_m_s": float(np.mean(speeds)),
             "n_strides": len(basis.swings),
             "suggested": _mean_figures(predict_basis(basis, suggested, configuration="optimized_swing")),
             "current": _mean_figures(predict_basis(basis, current, configuration="optimized_swing")),
             "baseline": _mean_figures(predict_basis(basis, current, configuration="baseline"))}]


def suggestion_record(cases: Sequence[SuggestionCase], device: DeviceProfile, current: ControllerParams, *,
                      basis: PredictionBasis | None = None, refused: Sequence[dict[str, Any]] = (),
                      progress: Progress = lambda percent, message: None) -> dict[str, Any]:
    """Solve every case's two phases, fit (5.7)/(5.8) and (5.9) to the optima within the clinical
    ranges (`fit_within_clinical`), and set the suggestion beside `current` and the baseline laws:
    on the recorded strides of `basis` when given (`predict.predict_basis`), else on the reference
    gait at each case's speed.  Raises ParameterError naming `cases` when no case converges."""
    if not cases:
        raise ParameterError("cases", "nothing to solve: no stride or speed given")
    solved, failed = _solve_cases(cases, device, progress)
    failed = [*refused, *failed]
    if not solved:
        raise ParameterError("cases", "no case's optimal swing converged: "
                             + "; ".join(item["error"] for item in failed[:3]))
    progress(SOLVING_SHARE_PERCENT + 2.0, f"fitting the laws to {len(solved)} optimal swings")
    fitted, suggested, constrained = fit_within_clinical([(flexion, extension) for _, flexion, extension in solved],
                                                         device, current)
    progress(SOLVING_SHARE_PERCENT + 5.0, "simulating the suggestion beside the current and baseline laws")
    rows = (_recorded_rows(basis, current, suggested) if basis is not None else
            _reference_rows([case.flexion.walking_speed_m_s for case, _, _ in solved], device, current, suggested))
    return {
        "source": "trials" if basis is not None else "reference",
        "parameters": {"current": current.model_dump(), "fitted": fitted.model_dump(),
                       "suggested": suggested.model_dump()},
        "constrained": constrained, "figures": rows,
        "cases_solved": len(solved), "cases_failed": failed,
        "b_e_nms_rad": device.drive.winding_short_circuit_damping_nms_rad,
        "optima": [{"case": case.label, "phases": [_plotted_phase(case, flexion, device),
                                                   _plotted_phase(case, extension, device)]}
                   for case, flexion, extension in solved[:PLOTTED_CASES]],
    }
