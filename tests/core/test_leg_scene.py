"""The 3D leg scene: the crank slide fitted to (5.2), the actuator geometry closing at every
frame, and joint transforms that follow the recorded angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core import leg_scene as scene
from regenlab_core.analysis import analyze
from regenlab_core.drive import transmission_ratio
from regenlab_core.predict import predict_trial
from regenlab_core.samples import TrialSamples
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import ControllerParams, DeviceProfile, DriveParams

DEVICE = DeviceProfile()


@pytest.fixture(scope="module")
def trial():
    synthetic = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=4, switch_every=4, seed=3))
    records = [record.to_dict() for record in analyze(synthetic.samples).strides]
    columns = {"t_s": synthetic.samples.t_s, **synthetic.samples.signals}
    return columns, records


def _poses(motion: scene.StrideMotion) -> tuple[scene.LegDimensions, scene.CrankSlide, scene.LegPoses]:
    dims = scene.leg_dimensions(DEVICE)
    slide = scene.housing_crank_slide(DEVICE, dims)
    return dims, slide, scene.leg_poses(motion, dims, slide)


def _rotate(wxyz: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Quaternion (frames, 4) applied to a vector, written out independently of the module."""
    w, xyz = wxyz[:, :1], wxyz[:, 1:]
    t = 2.0 * np.cross(xyz, vector)
    return vector + w * t + np.cross(xyz, t)


def test_the_crank_slide_reproduces_the_parabola_of_5_2() -> None:
    slide = scene.ect_crank_slide(DriveParams(), base_m=0.2)
    knee = np.linspace(0.0, math.radians(90.0), 46)
    parabola = transmission_ratio(knee, DriveParams())
    assert np.max(np.abs(scene.crank_slide_ratio(slide, knee) / parabola - 1.0)) < 0.03
    assert slide.max_ratio_error < 1.0
    assert slide.base_m == 0.2 and 5.0 < slide.base_m / slide.crank_m < 20.0


def test_the_ratio_is_the_screw_travel_per_knee_radian_through_the_gear_stage() -> None:
    """n = N_LG·|db/dθ_K| / l: (W3) against a finite difference of (W1)."""
    slide = scene.ect_crank_slide(DriveParams(), base_m=0.2)
    knee, step = np.linspace(0.05, 1.5, 30), 1e-6
    travel = (scene.screw_length_m(slide, knee + step) - scene.screw_length_m(slide, knee - step)) / (2 * step)
    np.testing.assert_allclose(slide.low_gear_stage_ratio * np.abs(travel) / slide.lead_m_per_rad,
                               scene.crank_slide_ratio(slide, knee), rtol=1e-6)


def test_the_actuator_geometry_closes_at_every_frame(trial) -> None:
    columns, records = trial
    motion = scene.recorded_stride_motion(columns, records[1], DEVICE.drive)
    dims, slide, poses = _poses(motion)
    knee = poses.position_m["knee"]
    crank_dir = _rotate(poses.wxyz["actuator/crank"], np.array([0.0, 0.0, -1.0]))
    pin = poses.position_m["actuator/crank"] + 0.5 * slide.crank_m * crank_dir
    np.testing.assert_allclose(np.linalg.norm(pin - knee, axis=1), slide.crank_m, rtol=1e-9)
    screw_dir = _rotate(poses.wxyz["actuator/screw"], np.array([0.0, 0.0, -1.0]))
    screw_node = next(node for node in poses.nodes if node.name == "actuator/screw")
    motor_node = next(node for node in poses.nodes if node.name == "actuator/motor")
    np.testing.assert_allclose(poses.position_m["actuator/screw"] + 0.5 * screw_node.size_m[2] * screw_dir, pin,
                               atol=1e-12)  # the screw's end is the crank pin
    pivot = poses.position_m["actuator/motor"] - 0.5 * motor_node.size_m[2] * screw_dir
    shank_dir = _rotate(poses.wxyz["shank"], np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(pivot, knee + slide.base_m * shank_dir, atol=1e-12)  # the pivot rides in the shank
    np.testing.assert_allclose(np.linalg.norm(pin - pivot, axis=1), poses.screw_length_m, rtol=1e-9)
    theta2 = np.arccos(np.sum(crank_dir * shank_dir, axis=1))
    np.testing.assert_allclose(theta2, np.pi - slide.phi_l_rad - motion.knee_angle_rad, atol=1e-9)  # (W2)
    assert np.ptp(poses.screw_length_m) > 0.005  # the screw really travels over a stride


def test_joint_transforms_follow_the_angles(trial) -> None:
    columns, records = trial
    motion = scene.recorded_stride_motion(columns, records[1], DEVICE.drive)
    dims, _, poses = _poses(motion)
    down = np.array([0.0, 0.0, -1.0])
    thigh_dir = _rotate(poses.wxyz["thigh"], down)
    shank_dir = _rotate(poses.wxyz["shank"], down)
    np.testing.assert_allclose(thigh_dir[:, 0], np.sin(motion.thigh_angle_rad), atol=1e-12)
    np.testing.assert_allclose(thigh_dir[:, 2], -np.cos(motion.thigh_angle_rad), atol=1e-12)
    signed_knee = np.arctan2(thigh_dir[:, 0], -thigh_dir[:, 2]) - np.arctan2(shank_dir[:, 0], -shank_dir[:, 2])
    np.testing.assert_allclose(signed_knee, motion.knee_angle_rad, atol=1e-9)  # θ_K = θ_T − θ_S (5.4)
    hip = np.array([0.0, 0.0, dims.hip_height_m])
    np.testing.assert_allclose(poses.position_m["knee"], hip + dims.thigh_length_m * thigh_dir, atol=1e-12)
    np.testing.assert_allclose(poses.wxyz["foot"], poses.wxyz["shank"])  # the foot is rigid with the shank
    assert np.ptp(motion.knee_angle_rad) > math.radians(40)  # a real stride: the knee swings


def test_a_recorded_stride_keeps_its_samples_and_phases(trial) -> None:
    columns, records = trial
    record = records[2]
    motion = scene.recorded_stride_motion(columns, record, DEVICE.drive)
    t = np.asarray(columns["t_s"])
    first = int(np.searchsorted(t, record["t_start_s"]))
    assert motion.knee_angle_rad[0] == pytest.approx(columns["knee_angle_rad"][first], abs=1e-9)
    assert motion.time_s[-1] == pytest.approx(record["duration_s"])
    assert motion.phase[0] == "stance_support" and motion.phase[-1] == "swing_extension"
    assert list(dict.fromkeys(motion.phase)) == ["stance_support", "stance_flexion", "swing_flexion", "swing_extension"]
    swing = np.array([phase.startswith("swing") for phase in motion.phase])
    assert np.max(motion.knee_angle_rad[swing]) > np.max(motion.knee_angle_rad[~swing])
    assert np.all(np.isfinite(motion.electrical_power_w))


def test_the_average_of_one_stride_is_that_stride_and_of_several_their_mean(trial) -> None:
    columns, records = trial
    one = scene.average_stride_motion(columns, records[1:2], DEVICE.drive)
    alone = scene.recorded_stride_motion(columns, records[1], DEVICE.drive)
    np.testing.assert_allclose(one.knee_angle_rad, alone.knee_angle_rad)
    several = scene.average_stride_motion(columns, records, DEVICE.drive)
    each = [scene.recorded_stride_motion(columns, record, DEVICE.drive) for record in records]
    np.testing.assert_allclose(several.thigh_angle_rad, np.mean([m.thigh_angle_rad for m in each], axis=0))
    assert several.time_s[-1] == pytest.approx(np.mean([r["duration_s"] for r in records]))
    with pytest.raises(ValueError, match="at least one stride"):
        scene.average_stride_motion(columns, [], DEVICE.drive)


def test_segment_sizes_scale_with_the_device_leg_length() -> None:
    short = scene.leg_dimensions(DeviceProfile(walking_speed_scale_m_per_rad=0.8))
    tall = scene.leg_dimensions(DeviceProfile(walking_speed_scale_m_per_rad=1.0))
    assert tall.hip_height_m == pytest.approx(1.0) and short.hip_height_m == pytest.approx(0.8)
    assert short.shank_length_m / tall.shank_length_m == pytest.approx(0.8)
    assert tall.thigh_length_m == pytest.approx(0.245 / 0.53)  # Winter's Table 4.1


def test_a_predicted_stride_changes_the_swing_only_and_keeps_the_thigh(trial) -> None:
    columns, records = trial
    samples = TrialSamples(t_s=np.asarray(columns["t_s"]), signals={k: v for k, v in columns.items() if k != "t_s"})
    stiffer = ControllerParams(flexion_gamma0_nms_rad=2.0 * ControllerParams().flexion_gamma0_nms_rad)
    predicted = predict_trial(samples, stiffer)["strides"]
    record = records[1]
    swing = next(stride for stride in predicted if stride["index"] == record["index"])
    recorded = scene.recorded_stride_motion(columns, record, DEVICE.drive)
    motion = scene.predicted_stride_motion(recorded, record, swing["t_s"], swing["knee_angle_rad"])
    at = record["t_start_s"] + recorded.time_s
    inside = (at >= swing["t_s"][0]) & (at <= swing["t_s"][-1])
    assert inside.sum() > 20 and not inside[0]  # the swing, after the stance
    np.testing.assert_array_equal(motion.thigh_angle_rad, recorded.thigh_angle_rad)
    np.testing.assert_array_equal(motion.knee_angle_rad[~inside], recorded.knee_angle_rad[~inside])
    np.testing.assert_allclose(motion.knee_angle_rad[inside], np.interp(at[inside], swing["t_s"], swing["knee_angle_rad"]))
    assert np.max(np.abs(motion.knee_angle_rad - recorded.knee_angle_rad)) > math.radians(1)
    assert np.all(np.isnan(motion.electrical_power_w[inside])) and np.all(np.isfinite(motion.electrical_power_w[~inside]))
