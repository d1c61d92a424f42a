"""What the design explorer draws of one design: its evaluation, the stride's tracking, and the
mechanism of Fig 2 at sampled knee angles.

`explore_design` is `evaluate_design`'s evaluation plus the series behind its numbers (the reference and the
simulated knee angle of (W19), u of (W13)–(W17) and q_C of (W6) over the stride, thinned to at
most `SERIES_POINTS` points) and `mechanism_geometry`, the links of Fig 2 placed in the sagittal
plane for each knee angle (see its docstring for the frame).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import BallscrewFriction, CrankSliderDesign, CrankSliderFixed

from .design import DesignEvaluation, simulate_design
from .gait_input import KneeGait
from .kinematics import crank_angle_rad, screw_discriminant_m2, screw_length_m

FloatArray = npt.NDArray[np.float64]

#: points of each series sent to a browser: the RK4 grid (~1 ms) is far finer than a plot needs
SERIES_POINTS = 400
#: knee angles at which the mechanism is placed, evenly over the stride's range
GEOMETRY_SAMPLES = 41


@dataclass(frozen=True)
class MechanismGeometry:
    """Fig 2 at each knee angle: points [m] in the sagittal plane, x forward, y up, knee at the origin.

    d lies along the thigh (up from the knee), a is turned from d by the crank angle θ_2 of (W2),
    so it turns with the shank; the screw runs from d's end along c, then b at γ to c, to a's end.
    `feasible` says where b is real and positive (W1)."""

    knee_angle_rad: list[float]
    crank_angle_rad: list[float]
    screw_length_m: list[float | None]
    feasible: list[bool]
    thigh_mount_m: list[tuple[float, float]]
    offset_end_m: list[tuple[float, float] | None]
    crank_end_m: list[tuple[float, float]]


def mechanism_geometry(design: CrankSliderDesign, offset_c_m: float, knee_angle_rad: FloatArray) -> MechanismGeometry:
    """The links of Fig 2 for each knee angle: θ_2 from (W2), b from (W1), placed as the class says."""
    theta2 = crank_angle_rad(knee_angle_rad, design.phi_l_rad)
    disc = screw_discriminant_m2(theta2, design.a_m, design.d_m, offset_c_m, design.gamma_rad)
    b = screw_length_m(theta2, design.a_m, design.d_m, offset_c_m, design.gamma_rad)
    feasible = (disc > 0.0) & (np.nan_to_num(b, nan=-1.0) > 0.0)
    thigh = np.array([0.0, design.d_m])
    direction = np.pi / 2 + theta2
    crank = design.a_m * np.stack([np.cos(direction), np.sin(direction)], axis=-1)
    offsets: list[tuple[float, float] | None] = []
    for point, length, ok in zip(crank, b, feasible, strict=True):
        span = point - thigh
        # the angle between the screw's chord and c: the chord is c + b at γ to c
        turn = np.arctan2(length * np.sin(design.gamma_rad), offset_c_m + length * np.cos(design.gamma_rad))
        chord = np.arctan2(span[1], span[0]) + turn
        end = thigh + offset_c_m * np.array([np.cos(chord), np.sin(chord)])
        offsets.append((float(end[0]), float(end[1])) if ok else None)
    return MechanismGeometry(
        knee_angle_rad=[float(v) for v in knee_angle_rad], crank_angle_rad=[float(v) for v in theta2],
        screw_length_m=[float(v) if ok else None for v, ok in zip(b, feasible, strict=True)],
        feasible=[bool(v) for v in feasible], thigh_mount_m=[(0.0, float(design.d_m))] * len(theta2),
        offset_end_m=offsets, crank_end_m=[(float(x), float(y)) for x, y in crank])


@dataclass(frozen=True)
class Exploration:
    """`evaluate_design`'s evaluation, the stride's series (None when infeasible) and the mechanism."""

    evaluation: DesignEvaluation
    series: dict[str, list[float]] | None
    geometry: MechanismGeometry

    def to_dict(self) -> dict[str, object]:
        return {"evaluation": self.evaluation.to_dict(), "series": self.series, "geometry": asdict(self.geometry)}


def explore_design(name: str, design: CrankSliderDesign, gait: KneeGait, fixed: CrankSliderFixed | None = None,
                   ballscrew: BallscrewFriction | None = None) -> Exploration:
    """One design on one stride for the explorer: evaluation, thinned series and the mechanism of Fig 2."""
    fixed = fixed or CrankSliderFixed()
    evaluation, simulation = simulate_design(name, design, gait, fixed, ballscrew)
    angles = np.linspace(float(np.min(gait.knee_angle_rad)), float(np.max(gait.knee_angle_rad)), GEOMETRY_SAMPLES)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # a degenerate design draws as not real
        geometry = mechanism_geometry(design, fixed.offset_c_m, angles)
    if simulation is None:
        return Exploration(evaluation, None, geometry)
    keep = np.unique(np.linspace(0, simulation.t_s.size - 1, SERIES_POINTS).round().astype(int))
    series = {
        "t_s": simulation.t_s[keep],
        "reference_knee_angle_rad": gait.knee_angle_rad[::2][keep],
        "simulated_knee_angle_rad": simulation.knee_angle_rad[0, keep],
        "u": simulation.u[0, keep],
        "charge_c": simulation.charge_c[0, keep],
        "knee_moment_nm": gait.knee_moment_nm[::2][keep],
    }
    return Exploration(evaluation, {key: [float(v) for v in values] for key, values in series.items()}, geometry)
