"""What one viewer session replays: the leg's poses per frame, built in the API process by the
core's `leg_scene` from a trial's stored stride records and decoded columns (the ECT) or from a
crank-slider design's simulation (`crank_slider.scene`), and handed to the viewer process as
plain arrays (it never reads the database or a log)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_core import leg_scene
from regenlab_core.crank_slider.gait_input import KneeGait
from regenlab_core.crank_slider.scene import CrankSliderMount, simulated_stride_motion
from regenlab_core.crank_slider.simulation import Simulation
from regenlab_schema import CrankSliderDesign, CrankSliderFixed, DeviceProfile

from ..problems import invalid_request

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LegTrack:
    """One leg's nodes and, per frame, every node's centre [m] (frames, nodes, 3) and wxyz (frames, nodes, 4)."""

    nodes: tuple[leg_scene.SceneNode, ...]
    position_m: FloatArray
    wxyz: FloatArray


@dataclass(frozen=True)
class Replay:
    """A stride to play: its leg, an optional comparison leg, time [s], P_E of (5.3) [W] and phase per frame."""

    title: str
    leg: LegTrack
    comparison: LegTrack | None
    time_s: FloatArray
    electrical_power_w: FloatArray
    phase: tuple[str, ...]

    @property
    def frames(self) -> int:
        return int(self.time_s.shape[0])


def _track(poses: leg_scene.LegPoses) -> LegTrack:
    names = [node.name for node in poses.nodes]
    return LegTrack(nodes=poses.nodes, position_m=np.stack([poses.position_m[name] for name in names], axis=1),
                    wxyz=np.stack([poses.wxyz[name] for name in names], axis=1))


def _pick(records: Sequence[Mapping[str, Any]], indices: Sequence[int] | None, field: str) -> list[Mapping[str, Any]]:
    """The records of the strides named (default: every unflagged stride); 422 naming a missing one."""
    if indices is None:
        chosen = [record for record in records if not record.get("flags")] or list(records)
    else:
        by_index = {int(record["index"]): record for record in records}
        for position, index in enumerate(indices):
            if index not in by_index:
                raise invalid_request(f"{field}[{position}]", f"the trial has no stride {index} (it has strides "
                                      f"{min(by_index, default=0)}..{max(by_index, default=-1)})", "unknown_stride")
        chosen = [by_index[index] for index in indices]
    if not chosen:
        raise invalid_request(field, "the trial has no complete stride to replay", "no_strides")
    return chosen


def _motion(columns: Mapping[str, npt.ArrayLike], records: Sequence[Mapping[str, Any]],
            device: DeviceProfile) -> leg_scene.StrideMotion:
    if len(records) == 1:
        return leg_scene.recorded_stride_motion(columns, records[0], device.drive)
    return leg_scene.average_stride_motion(columns, records, device.drive)


@dataclass(frozen=True)
class PredictedSwing:
    """A stride's swing predicted under other parameters: its index, times [s] and knee angle [rad]."""

    index: int
    t_s: Sequence[float]
    knee_angle_rad: Sequence[float]


def build_replay(columns: Mapping[str, npt.ArrayLike], records: Sequence[Mapping[str, Any]], device: DeviceProfile,
                 strides: Sequence[int] | None, comparison_strides: Sequence[int] | None,
                 predicted: PredictedSwing | None = None) -> Replay:
    """One stride named (recorded), several (their average) or none (the average of the unflagged
    strides), with the comparison strides' average as a second leg when asked for.  A predicted
    swing replaces that stride's recorded swing, the recorded stride then the second leg."""
    main = _pick(records, strides if predicted is None else [predicted.index], "strides")
    dims = leg_scene.leg_dimensions(device)
    slide = leg_scene.housing_crank_slide(device, dims)
    motion = _motion(columns, main, device)
    comparison = None
    if predicted is not None:
        recorded, motion = motion, leg_scene.predicted_stride_motion(motion, main[0], predicted.t_s,
                                                                     predicted.knee_angle_rad)
        if comparison_strides is None:
            comparison = _track(leg_scene.leg_poses(recorded, dims, slide))
    if comparison_strides is not None:
        other = _motion(columns, _pick(records, comparison_strides, "comparison_strides"), device)
        comparison = _track(leg_scene.leg_poses(other, dims, slide))
    title = (f"stride {main[0]['index']}" if len(main) == 1 else f"average of {len(main)} strides")
    if predicted is not None:
        title += " predicted (translucent: as recorded)" if comparison_strides is None else " predicted"
    return Replay(title=title, leg=_track(leg_scene.leg_poses(motion, dims, slide)), comparison=comparison,
                  time_s=motion.time_s, electrical_power_w=motion.electrical_power_w, phase=motion.phase)


def build_design_replay(design: CrankSliderDesign, model: str, gait: KneeGait, simulation: Simulation,
                        fixed: CrankSliderFixed, hip_height_m: float) -> Replay:
    """A crank-slider design of the actuator page on Winter's stride, the knee as simulated under
    its u, the actuator placed by (W1)–(W2) and coloured by the capacitor's charging."""
    motion = simulated_stride_motion(gait, simulation, design.capacitance_f)
    poses = leg_scene.leg_poses(motion, leg_scene.hip_height_dimensions(hip_height_m),
                                CrankSliderMount.of(design, fixed.offset_c_m))
    gained_c = float(simulation.delta_charge_c[0])
    return Replay(title=f"crank-slider design, {model} model, {gait.cadence} cadence: Δq_C {gained_c:.4f} C per stride",
                  leg=_track(poses), comparison=None, time_s=motion.time_s,
                  electrical_power_w=motion.electrical_power_w, phase=motion.phase)
