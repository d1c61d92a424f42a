"""The leg and its ECT actuator as a 3D scene: segment sizes, the crank slide behind (5.2), per-frame poses.

The scene lies in the sagittal plane: x forward, y to the patient's left, z up, the hip fixed
(a treadmill replay).  Segment angles follow the README: from the downward vertical, positive
when the distal end moves forward, θ_K = θ_T − θ_S (5.4).  Every node is a primitive (box or
sphere) posed at its centre; a box's local −z axis runs along its segment, proximal to distal.

The ECT's lead screw drives the knee through a crank slide (dissertation section 5.2.1,
Fig 5.1): the screw, pivoted in the shank housing at the distance d below the knee, pushes a
crank of length a fixed to the thigh.  The dissertation gives only the parabola (5.2) fitted
to that mechanism's ratio, so RegenLab fits the mechanism back to the parabola with the
crank-slider relations of the crank-slider paper, (W1)–(W3) without offset (c = 0):
θ_2 = π − ϕ_l − θ_K (W2), b² = a² + d² − 2ad·cos θ_2 (W1), G = dθ_2/db (W3), and
n(θ_K) = N_LG / (l·G) with l the screw lead [m/rad].  The ratio's shape depends on d/a and
ϕ_l only, so the fit is made once per parabola and scaled to the housing.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from regenlab_schema import DeviceProfile, DriveParams

from .crank_slider import kinematics as cs
from .energy import power_signals
from .gait import PHASES

__all__ = ["ActuatorPlacement", "ActuatorScene", "CrankSlide", "FRAMES_PER_STRIDE", "Joints", "LEG_NODES", "LegDimensions",
           "LegPoses", "NODES", "SceneNode", "StrideMotion", "average_stride_motion", "crank_slide_ratio",
           "ect_crank_slide", "hip_height_dimensions", "housing_crank_slide", "leg_dimensions", "leg_poses", "line_angle", "link_node",
           "phase_labels", "predicted_stride_motion", "recorded_stride_motion", "screw_length_m", "screw_placement",
           "segment_direction", "segment_wxyz"]

FloatArray = npt.NDArray[np.float64]
FRAMES_PER_STRIDE = 101  #: frames of a replayed stride: 0, 1, ..., 100 %

# Winter, Biomechanics and Motor Control of Human Movement (2009), Table 4.1: segment lengths as
# fractions of body height H.  Hip to floor is 0.530 H; the device record gives that length as
# its walking-speed scale L (section 5.5), so each fraction is divided by 0.530.
_HIP_HEIGHT_OF_H = 0.530
_THIGH_OF_H, _SHANK_OF_H, _ANKLE_OF_H, _FOOT_OF_H = 0.245, 0.246, 0.039, 0.152
_HOUSING_OF_SHANK = 0.55  #: housing (actuator, battery, electronics) over the upper shank
_SCREW_BASE_OF_HOUSING = 0.8  #: screw pivot near the housing's lower end
_SWING_RANGE_RAD = math.radians(90.0)  #: range of the parabola fit (the range of Fig 5.1 (b))


@dataclass(frozen=True)
class LegDimensions:
    """Segment sizes [m]: hip to knee, knee to ankle, ankle to floor, foot length, and the housing."""

    thigh_length_m: float
    shank_length_m: float
    ankle_height_m: float
    foot_length_m: float
    housing_length_m: float

    @property
    def hip_height_m(self) -> float:
        """Hip above the floor with the leg straight [m]."""
        return self.thigh_length_m + self.shank_length_m + self.ankle_height_m


def leg_dimensions(device: DeviceProfile) -> LegDimensions:
    """Segment sizes from the device record's leg length L (walking-speed scale, section 5.5) [m]."""
    return hip_height_dimensions(device.walking_speed_scale_m_per_rad)


def hip_height_dimensions(hip_height_m: float) -> LegDimensions:
    """Segment sizes of a leg `hip_height_m` [m] from hip to floor in Winter's anthropometric
    proportions (Table 4.1 of Winter 2009) [m]."""
    height_m = hip_height_m / _HIP_HEIGHT_OF_H
    shank_m = _SHANK_OF_H * height_m
    return LegDimensions(thigh_length_m=_THIGH_OF_H * height_m, shank_length_m=shank_m,
                         ankle_height_m=_ANKLE_OF_H * height_m, foot_length_m=_FOOT_OF_H * height_m,
                         housing_length_m=_HOUSING_OF_SHANK * shank_m)


@dataclass(frozen=True)
class CrankSlide:
    """The ECT crank slide: crank a [m], screw pivot d below the knee [m], ϕ_l of (W2) [rad],
    lead l [m/rad], N_LG [-], and the fit's largest error against the parabola (5.2) [-]."""

    crank_m: float
    base_m: float
    phi_l_rad: float
    lead_m_per_rad: float
    low_gear_stage_ratio: float
    max_ratio_error: float

    def place(self, joints: Joints, width_m: float) -> ActuatorPlacement:
        """The crank fixed to the thigh at θ_2 = π − ϕ_l − θ_K from the shank axis (W2); the screw
        from its pivot, d down the shank axis, to the crank pin, b of (W1) long."""
        crank_angle = joints.shank_angle_rad + joints.knee_angle_rad + self.phi_l_rad - np.pi
        pin = joints.knee_m + self.crank_m * segment_direction(crank_angle)
        pivot = joints.knee_m + self.base_m * segment_direction(joints.shank_angle_rad)
        crank, crank_centre, crank_q = link_node("actuator/crank", joints.knee_m, pin, self.crank_m, width_m)
        nodes, position, wxyz = screw_placement(pivot, pin, width_m)
        return ActuatorPlacement(nodes=(crank,) + nodes, position_m={"actuator/crank": crank_centre, **position},
                                 wxyz={"actuator/crank": crank_q, **wxyz},
                                 screw_length_m=screw_length_m(self, joints.knee_angle_rad),
                                 ratio=crank_slide_ratio(self, joints.knee_angle_rad))


def screw_length_m(slide: CrankSlide, knee_angle_rad: npt.ArrayLike) -> FloatArray:
    """Pivot-to-pin screw length b at the knee angle: (W2) then (W1) solved for b, c = 0 [m]."""
    theta2 = cs.crank_angle_rad(knee_angle_rad, slide.phi_l_rad)
    return cs.screw_length_m(theta2, slide.crank_m, slide.base_m, 0.0, 0.0)


def crank_slide_ratio(slide: CrankSlide, knee_angle_rad: npt.ArrayLike) -> FloatArray:
    """Motor-to-knee ratio of the mechanism, n = N_LG / (l·G), G of (W3) at b of (W1) [-]:
    what the parabola (5.2) approximates (Fig 5.1 (b))."""
    b = screw_length_m(slide, knee_angle_rad)
    g = cs.crank_ratio_rad_per_m(b, slide.crank_m, slide.base_m, 0.0, 0.0)
    return slide.low_gear_stage_ratio / (slide.lead_m_per_rad * g)


@functools.lru_cache(maxsize=64)
def _unit_fit(alpha0: float, alpha1: float, alpha2: float, stage_ratio: float) -> tuple[float, float, float, float]:
    """(d/a, ϕ_l, l/a, largest error) of the crank slide whose ratio fits the parabola (5.2) over 0–90°."""
    knee = np.linspace(0.0, _SWING_RANGE_RAD, 91)
    target = alpha0 + alpha1 * knee + alpha2 * knee**2

    def residual(p: FloatArray) -> FloatArray:
        unit = CrankSlide(1.0, p[0], p[1], p[2], stage_ratio, 0.0)
        return np.nan_to_num(crank_slide_ratio(unit, knee) - target, nan=1e6)

    fit = least_squares(residual, x0=[10.0, 1.2, 0.08], bounds=([1.5, 0.05, 1e-4], [50.0, math.pi - 1.7, 10.0]))
    return float(fit.x[0]), float(fit.x[1]), float(fit.x[2]), float(np.abs(fit.fun).max())


def ect_crank_slide(drive: DriveParams, base_m: float) -> CrankSlide:
    """The crank slide whose ratio N_LG/(l·G) ((W1)–(W3)) fits the drive's parabola (5.2), with the
    screw pivot `base_m` [m] below the knee."""
    d_over_a, phi_l, lead_over_a, error = _unit_fit(drive.transmission_alpha0, drive.transmission_alpha1_per_rad,
                                                    drive.transmission_alpha2_per_rad2, drive.low_gear_stage_ratio)
    crank_m = base_m / d_over_a
    return CrankSlide(crank_m=crank_m, base_m=base_m, phi_l_rad=phi_l, lead_m_per_rad=lead_over_a * crank_m,
                      low_gear_stage_ratio=drive.low_gear_stage_ratio, max_ratio_error=error)


@dataclass(frozen=True)
class StrideMotion:
    """A stride to replay: times [s], knee and thigh angles [rad] (README conventions), motor
    electrical power P_E of (5.3) [W] (NaN where unknown) and the gait phase at each frame."""

    time_s: FloatArray
    knee_angle_rad: FloatArray
    thigh_angle_rad: FloatArray
    electrical_power_w: FloatArray
    phase: tuple[str, ...]

    @property
    def shank_angle_rad(self) -> FloatArray:
        """θ_S = θ_T − θ_K, the angle relation of (5.4) [rad]."""
        return self.thigh_angle_rad - self.knee_angle_rad


def phase_labels(fractions: Sequence[float], percent: FloatArray) -> tuple[str, ...]:
    """The phase of `PHASES` (Fig 5.2) at each percent of the stride, the phases lasting the given fractions."""
    edges = 100.0 * np.cumsum(fractions)
    index = np.minimum(np.searchsorted(edges, percent, side="right"), len(PHASES) - 1)
    return tuple(PHASES[k] for k in index)


def _phase_fractions(record: Mapping[str, Any]) -> list[float]:
    durations = [float(record["phases"][name]["duration_s"]) for name in PHASES]
    total = sum(durations)
    return [d / total for d in durations] if total > 0 else [0.25] * len(PHASES)


def _stride_signals(columns: Mapping[str, npt.ArrayLike], record: Mapping[str, Any], drive: DriveParams,
                    percent: FloatArray) -> dict[str, FloatArray]:
    """Knee and thigh angle and P_E (5.3) of one stride at `percent` of its duration."""
    t = np.asarray(columns["t_s"], dtype=np.float64)
    start, end = float(record["t_start_s"]), float(record["t_end_s"])
    lo, hi = int(np.searchsorted(t, start, "left")), int(np.searchsorted(t, end, "right"))
    window = {name: np.asarray(columns[name], dtype=np.float64)[lo:hi] for name in
              ("knee_angle_rad", "shank_angle_rad", "knee_velocity_rad_s", "motor_current_a") if name in columns}
    thigh = (np.asarray(columns["thigh_angle_rad"], dtype=np.float64)[lo:hi] if "thigh_angle_rad" in columns
             else window["knee_angle_rad"] + window["shank_angle_rad"])
    power = (power_signals(window["knee_angle_rad"], window["knee_velocity_rad_s"], window["motor_current_a"],
                           drive).electrical_w if "motor_current_a" in window else np.full(hi - lo, np.nan))
    at = start + percent / 100.0 * (end - start)
    return {"knee": np.interp(at, t[lo:hi], window["knee_angle_rad"]), "thigh": np.interp(at, t[lo:hi], thigh),
            "power": np.interp(at, t[lo:hi], power)}


def recorded_stride_motion(columns: Mapping[str, npt.ArrayLike], record: Mapping[str, Any],
                           drive: DriveParams, frames: int = FRAMES_PER_STRIDE) -> StrideMotion:
    """One recorded stride (a stride record's heel strike to the next) at `frames` instants, its
    phases those of Fig 5.2 and P_E that of (5.3)."""
    percent = np.linspace(0.0, 100.0, frames)
    signals = _stride_signals(columns, record, drive, percent)
    return StrideMotion(time_s=percent / 100.0 * float(record["duration_s"]), knee_angle_rad=signals["knee"],
                        thigh_angle_rad=signals["thigh"], electrical_power_w=signals["power"],
                        phase=phase_labels(_phase_fractions(record), percent))


def average_stride_motion(columns: Mapping[str, npt.ArrayLike], records: Sequence[Mapping[str, Any]],
                          drive: DriveParams, frames: int = FRAMES_PER_STRIDE) -> StrideMotion:
    """The mean of the strides at each percent of their own duration (Fig 5.8's time base),
    lasting their mean duration, its phases their mean shares."""
    if not records:
        raise ValueError("an average stride needs at least one stride")
    percent = np.linspace(0.0, 100.0, frames)
    each = [_stride_signals(columns, record, drive, percent) for record in records]
    mean = {name: np.mean([signals[name] for signals in each], axis=0) for name in ("knee", "thigh", "power")}
    duration_s = float(np.mean([float(record["duration_s"]) for record in records]))
    fractions = np.mean([_phase_fractions(record) for record in records], axis=0)
    return StrideMotion(time_s=percent / 100.0 * duration_s, knee_angle_rad=mean["knee"], thigh_angle_rad=mean["thigh"],
                        electrical_power_w=mean["power"], phase=phase_labels(list(fractions), percent))


def predicted_stride_motion(recorded: StrideMotion, record: Mapping[str, Any], predicted_t_s: npt.ArrayLike,
                            predicted_knee_angle_rad: npt.ArrayLike) -> StrideMotion:
    """The recorded stride with its swing's knee angle replaced by a prediction of the swing model
    (5.4) under other laws (5.5)–(5.9) (`regenlab_core.predict`, times in the log's time [s]).
    The thigh keeps its recorded motion, the prediction's exogenous input, so the shank follows
    θ_S = θ_T − θ_K; P_E is unknown (NaN) where predicted."""
    t_pred = np.asarray(predicted_t_s, dtype=np.float64)
    at = float(record["t_start_s"]) + recorded.time_s
    inside = (at >= t_pred[0]) & (at <= t_pred[-1]) if t_pred.size else np.zeros(at.shape, dtype=bool)
    knee = recorded.knee_angle_rad.copy()
    knee[inside] = np.interp(at[inside], t_pred, np.asarray(predicted_knee_angle_rad, dtype=np.float64))
    power = recorded.electrical_power_w.copy()
    power[inside] = np.nan
    return StrideMotion(time_s=recorded.time_s, knee_angle_rad=knee, thigh_angle_rad=recorded.thigh_angle_rad,
                        electrical_power_w=power, phase=recorded.phase)


@dataclass(frozen=True)
class SceneNode:
    """A primitive of the leg: `shape` "box" (size x, y, z [m]) or "sphere" (size[0] the radius [m])."""

    name: str
    shape: str
    size_m: tuple[float, float, float]
    color_rgb: tuple[int, int, int]


@dataclass(frozen=True)
class LegPoses:
    """Per-frame world poses of every node: centre [m] (frames, 3) and orientation wxyz (frames, 4),
    with the screw length b [m] and the mechanism's ratio n [-] of each frame."""

    nodes: tuple[SceneNode, ...]
    position_m: dict[str, FloatArray]
    wxyz: dict[str, FloatArray]
    screw_length_m: FloatArray
    ratio: FloatArray


def segment_direction(angle_rad: npt.ArrayLike) -> FloatArray:
    """Unit vector of a segment at `angle_rad` from the downward vertical, forward positive: the
    angle convention of (5.4) (frames, 3)."""
    angle = np.asarray(angle_rad, dtype=np.float64)
    return np.stack([np.sin(angle), np.zeros_like(angle), -np.cos(angle)], axis=-1)


def segment_wxyz(angle_rad: npt.ArrayLike) -> FloatArray:
    """Rotation about −y by the angle of (5.4)'s convention, taking a node's local −z onto
    `segment_direction` (frames, 4)."""
    half = 0.5 * np.asarray(angle_rad, dtype=np.float64)
    return np.stack([np.cos(half), np.zeros_like(half), -np.sin(half), np.zeros_like(half)], axis=-1)


LEG_NODES = ("thigh", "knee", "shank", "housing", "foot")
NODES = LEG_NODES + ("actuator/crank", "actuator/motor", "actuator/screw")  #: the ECT leg's nodes
BONE_RGB, JOINT_RGB, HOUSING_RGB, ACTUATOR_RGB = (214, 196, 170), (90, 90, 100), (150, 160, 175), (70, 110, 200)


@dataclass(frozen=True)
class Joints:
    """Where the leg's joints are at each frame: the knee [m] (frames, 3) and the thigh and shank
    angles of (5.4)'s convention and the knee angle θ_K = θ_T − θ_S [rad] (frames,)."""

    knee_m: FloatArray
    thigh_angle_rad: FloatArray
    shank_angle_rad: FloatArray
    knee_angle_rad: FloatArray


@dataclass(frozen=True)
class ActuatorPlacement:
    """An actuator's nodes and their per-frame centres [m] and wxyz, with its screw length b [m]
    and its motor-to-knee ratio [-] at each frame."""

    nodes: tuple[SceneNode, ...]
    position_m: dict[str, FloatArray]
    wxyz: dict[str, FloatArray]
    screw_length_m: FloatArray
    ratio: FloatArray


class ActuatorScene(Protocol):
    """An actuator drawn on the leg: the ECT's crank slide (`CrankSlide`) or a crank-slider
    design of the crank-slider paper (`crank_slider.scene.CrankSliderMount`)."""

    def place(self, joints: Joints, width_m: float) -> ActuatorPlacement: ...


def line_angle(vector: FloatArray) -> FloatArray:
    """The segment angle of a sagittal vector in the convention of (5.4) (its `segment_direction` angle) [rad]."""
    return np.arctan2(vector[..., 0], -vector[..., 2])


def screw_placement(pivot_m: FloatArray, pin_m: FloatArray, width_m: float) -> tuple[tuple[SceneNode, ...],
                                                                                   dict[str, FloatArray],
                                                                                   dict[str, FloatArray]]:
    """The motor (from the pivot along the screw, 0.6 of its shortest length) and the screw rod
    (ending at the pin, its longest length) of a screw between `pivot_m` and `pin_m` (frames, 3):
    the screw b of (W1), pivot to pin."""
    b = np.linalg.norm(pin_m - pivot_m, axis=-1)
    angle = line_angle(pin_m - pivot_m)
    along = segment_direction(angle)
    motor_m, rod_m = 0.6 * float(np.min(b)), float(np.max(b))
    nodes = (SceneNode("actuator/motor", "box", (0.35 * width_m, 0.35 * width_m, motor_m), ACTUATOR_RGB),
             SceneNode("actuator/screw", "box", (0.12 * width_m, 0.12 * width_m, rod_m), ACTUATOR_RGB))
    position = {"actuator/motor": pivot_m + 0.5 * motor_m * along, "actuator/screw": pin_m - 0.5 * rod_m * along}
    quaternion = segment_wxyz(angle)
    return nodes, position, {"actuator/motor": quaternion, "actuator/screw": quaternion}


def link_node(name: str, start_m: FloatArray, end_m: FloatArray, length_m: float, width_m: float) -> tuple[
        SceneNode, FloatArray, FloatArray]:
    """A rigid link of `length_m` [m] from `start_m` to `end_m` (frames, 3), a or d of (W1): its node,
    centre and wxyz."""
    node = SceneNode(name, "box", (0.12 * width_m, 1.0 * width_m, length_m), ACTUATOR_RGB)
    return node, (start_m + end_m) / 2, segment_wxyz(line_angle(end_m - start_m))


def _leg_nodes(dims: LegDimensions, width_m: float) -> tuple[SceneNode, ...]:
    return (SceneNode("thigh", "box", (width_m, width_m, dims.thigh_length_m), BONE_RGB),
            SceneNode("knee", "sphere", (0.6 * width_m, 0.0, 0.0), JOINT_RGB),
            SceneNode("shank", "box", (0.3 * width_m, 0.3 * width_m, dims.shank_length_m), JOINT_RGB),
            SceneNode("housing", "box", (1.1 * width_m, 0.9 * width_m, dims.housing_length_m), HOUSING_RGB),
            SceneNode("foot", "box", (dims.foot_length_m, 0.8 * width_m, dims.ankle_height_m), BONE_RGB))


def leg_poses(motion: StrideMotion, dims: LegDimensions, actuator: ActuatorScene) -> LegPoses:
    """World poses of the leg and its actuator at each frame of `motion`.

    Thigh from the hip at θ_T, shank from the knee at θ_S = θ_T − θ_K (5.4), foot rigid with the
    shank, the housing over the upper shank; the actuator places itself on the joints."""
    thigh, shank = motion.thigh_angle_rad, motion.shank_angle_rad
    width_m = 0.11 * dims.thigh_length_m
    hip = np.array([0.0, 0.0, dims.hip_height_m])
    knee = hip + dims.thigh_length_m * segment_direction(thigh)
    ankle = knee + dims.shank_length_m * segment_direction(shank)
    shank_q, foot_centre = segment_wxyz(shank), np.array([0.25 * dims.foot_length_m, 0.0, -0.5 * dims.ankle_height_m])
    rot = np.stack([np.cos(shank), np.sin(shank)], axis=-1)  # foot offset turned with the shank
    foot = ankle + np.stack([rot[:, 0] * foot_centre[0] - rot[:, 1] * foot_centre[2], np.zeros_like(shank),
                             rot[:, 1] * foot_centre[0] + rot[:, 0] * foot_centre[2]], axis=-1)
    position = {"thigh": (hip + knee) / 2, "knee": knee, "shank": (knee + ankle) / 2,
                "housing": knee + 0.5 * dims.housing_length_m * segment_direction(shank), "foot": foot}
    wxyz = {"thigh": segment_wxyz(thigh), "knee": segment_wxyz(thigh), "shank": shank_q, "housing": shank_q,
            "foot": shank_q}
    placed = actuator.place(Joints(knee, thigh, shank, motion.knee_angle_rad), width_m)
    return LegPoses(nodes=_leg_nodes(dims, width_m) + placed.nodes, position_m={**position, **placed.position_m},
                    wxyz={**wxyz, **placed.wxyz}, screw_length_m=placed.screw_length_m, ratio=placed.ratio)


def housing_crank_slide(device: DeviceProfile, dims: LegDimensions) -> CrankSlide:
    """The device's crank slide fitted to its parabola (5.2), the screw pivot near the lower end of
    the housing."""
    return ect_crank_slide(device.drive, _SCREW_BASE_OF_HOUSING * dims.housing_length_m)
