"""A crank-slider design of the crank-slider paper on the 3D leg: its links close on (W1)–(W2) at
every frame, they are the actuator page's Fig 2 drawing turned with the thigh, and the replayed
stride is the simulated knee on Winter's hip angle with the capacitor's power."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core import leg_scene
from regenlab_core.crank_slider.design import simulate_design
from regenlab_core.crank_slider.explorer import mechanism_geometry
from regenlab_core.crank_slider.gait_input import winter_knee_gait
from regenlab_core.crank_slider.kinematics import motor_motion
from regenlab_core.crank_slider.scene import CrankSliderMount, simulated_stride_motion
from regenlab_core.reference_gait import load_fit, toe_off_fraction
from regenlab_schema.crank_slider import TABLE_IV_DESIGN, TABLE_V_DESIGN

DIMS = leg_scene.hip_height_dimensions(1.0)
DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def stride():
    gait = winter_knee_gait("fast")
    evaluation, simulation = simulate_design("basic", TABLE_IV_DESIGN, gait)
    assert simulation is not None
    return gait, evaluation, simulation


def _rotate(wxyz: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Quaternion (frames, 4) applied to a vector, written out independently of the module."""
    w, xyz = wxyz[:, :1], wxyz[:, 1:]
    t = 2.0 * np.cross(xyz, vector)
    return vector + w * t + np.cross(xyz, t)


def _ends(poses: leg_scene.LegPoses, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A box node's proximal and distal end: its centre ∓ half its length along its local −z."""
    node = next(node for node in poses.nodes if node.name == name)
    along = 0.5 * node.size_m[2] * _rotate(poses.wxyz[name], DOWN)
    return poses.position_m[name] - along, poses.position_m[name] + along


def _to_fig2(points: np.ndarray, knee: np.ndarray, thigh_rad: np.ndarray) -> np.ndarray:
    """World points as Fig 2 draws them: knee at the origin, thigh up (turned back by θ_T), (x, up)."""
    x, z = (points - knee)[:, 0], (points - knee)[:, 2]
    cos, sin = np.cos(-thigh_rad), np.sin(-thigh_rad)
    return np.stack([cos * x - sin * z, sin * x + cos * z], axis=1)


@pytest.mark.parametrize("offset_c_m", [0.0, 0.02])
def test_the_links_close_on_w1_and_w2_at_every_frame(stride, offset_c_m: float) -> None:
    gait, _, simulation = stride
    motion = simulated_stride_motion(gait, simulation, TABLE_IV_DESIGN.capacitance_f)
    mount = CrankSliderMount.of(TABLE_IV_DESIGN, offset_c_m)
    poses = leg_scene.leg_poses(motion, DIMS, mount)
    knee = poses.position_m["knee"]
    knee_to_mount, mount_end = _ends(poses, "actuator/mount")
    knee_to_pin, pin = _ends(poses, "actuator/crank")
    np.testing.assert_allclose(knee_to_mount, knee, atol=1e-12)
    np.testing.assert_allclose(knee_to_pin, knee, atol=1e-12)
    thigh_up = -_rotate(poses.wxyz["thigh"], DOWN)
    np.testing.assert_allclose(mount_end, knee + TABLE_IV_DESIGN.d_m * thigh_up, atol=1e-12)  # d up the thigh
    d_dir, a_dir = (mount_end - knee) / TABLE_IV_DESIGN.d_m, (pin - knee) / TABLE_IV_DESIGN.a_m
    theta2 = np.arccos(np.clip(np.sum(d_dir * a_dir, axis=1), -1.0, 1.0))
    np.testing.assert_allclose(theta2, np.pi - TABLE_IV_DESIGN.phi_l_rad - motion.knee_angle_rad, atol=1e-9)  # (W2)
    screw_start, screw_end = _ends(poses, "actuator/screw")
    np.testing.assert_allclose(screw_end, pin, atol=1e-12)  # the screw ends at a's end
    offset_end = mount_end
    if offset_c_m:
        start, offset_end = _ends(poses, "actuator/offset")
        np.testing.assert_allclose(start, mount_end, atol=1e-12)
        along_c, along_b = (offset_end - mount_end) / offset_c_m, (pin - offset_end) / poses.screw_length_m[:, None]
        np.testing.assert_allclose(np.sum(along_c * along_b, axis=1), math.cos(TABLE_IV_DESIGN.gamma_rad), atol=1e-9)
    motor_start, _ = _ends(poses, "actuator/motor")
    np.testing.assert_allclose(motor_start, offset_end, atol=1e-12)  # the motor sits at c's end, on the screw line
    np.testing.assert_allclose(np.linalg.norm(pin - offset_end, axis=1), poses.screw_length_m, rtol=1e-9)  # b of (W1)
    assert np.ptp(poses.screw_length_m) > 0.01  # the screw really travels over a stride


@pytest.mark.parametrize("offset_c_m", [0.0, 0.02])
def test_the_scene_is_the_actuator_pages_drawing_turned_with_the_thigh(stride, offset_c_m: float) -> None:
    gait, _, simulation = stride
    motion = simulated_stride_motion(gait, simulation, TABLE_IV_DESIGN.capacitance_f)
    poses = leg_scene.leg_poses(motion, DIMS, CrankSliderMount.of(TABLE_IV_DESIGN, offset_c_m))
    drawing = mechanism_geometry(TABLE_IV_DESIGN, offset_c_m, motion.knee_angle_rad)
    knee = poses.position_m["knee"]
    _, pin = _ends(poses, "actuator/crank")
    np.testing.assert_allclose(_to_fig2(pin, knee, motion.thigh_angle_rad), drawing.crank_end_m, atol=1e-12)
    _, mount_end = _ends(poses, "actuator/mount")
    np.testing.assert_allclose(_to_fig2(mount_end, knee, motion.thigh_angle_rad), drawing.thigh_mount_m, atol=1e-12)
    np.testing.assert_allclose(poses.screw_length_m, drawing.screw_length_m, rtol=1e-12)
    if offset_c_m:
        _, offset_end = _ends(poses, "actuator/offset")
        np.testing.assert_allclose(_to_fig2(offset_end, knee, motion.thigh_angle_rad), drawing.offset_end_m, atol=1e-12)


def test_the_ratio_is_the_motor_speed_per_knee_speed_of_w4(stride) -> None:
    gait = stride[0]
    design = TABLE_V_DESIGN
    mount = CrankSliderMount.of(design, 0.01)
    moving = np.abs(gait.knee_velocity_rad_s) > 0.2
    motion = motor_motion(gait.knee_angle_rad, gait.knee_velocity_rad_s, gait.knee_accel_rad_s2, design.a_m, design.d_m,
                          0.01, design.gamma_rad, design.phi_l_rad, mount.lead_m_per_rad)
    np.testing.assert_allclose(mount.motor_to_knee_ratio(gait.knee_angle_rad)[moving],
                               np.abs(motion.motor_velocity_rad_s / gait.knee_velocity_rad_s)[moving], rtol=1e-9)


def test_the_replayed_stride_is_the_simulated_knee_on_winters_hip(stride) -> None:
    gait, _, simulation = stride
    motion = simulated_stride_motion(gait, simulation, TABLE_IV_DESIGN.capacitance_f)
    assert motion.time_s.shape == (leg_scene.FRAMES_PER_STRIDE,)
    assert motion.time_s[-1] == pytest.approx(gait.stride_duration_s)
    np.testing.assert_allclose(motion.knee_angle_rad, np.interp(motion.time_s, simulation.t_s,
                                                                simulation.knee_angle_rad[0]), atol=1e-12)
    hip = load_fit().cadence("fast").hip_angle_rad
    np.testing.assert_allclose(motion.thigh_angle_rad, hip.evaluate(motion.time_s / gait.stride_duration_s))
    assert list(dict.fromkeys(motion.phase)) == ["stance_support", "stance_flexion", "swing_flexion", "swing_extension"]
    swing = np.array([phase.startswith("swing") for phase in motion.phase])
    toe_off = toe_off_fraction(gait.stride_duration_s)
    assert np.flatnonzero(swing)[0] / (leg_scene.FRAMES_PER_STRIDE - 1) == pytest.approx(toe_off, abs=0.011)
    assert np.max(motion.knee_angle_rad[swing]) > math.radians(55)  # the swing's flexion peak


def test_the_power_is_the_capacitors_and_integrates_to_its_energy_gain(stride) -> None:
    """−∫ P dt over the stride = ΔE_C: P is −q_C·q̇_C/C of (W6), negative while the capacitor charges."""
    gait, evaluation, simulation = stride
    fine = simulated_stride_motion(gait, simulation, TABLE_IV_DESIGN.capacitance_f, frames=4001)
    gained_j = -np.trapezoid(fine.electrical_power_w, fine.time_s)
    assert gained_j == pytest.approx(evaluation.delta_energy_j, rel=5e-3)
    assert evaluation.delta_energy_j > 10.0  # Table IV's 11.95 J: a real gain
    assert np.any(fine.electrical_power_w < 0) and np.any(fine.electrical_power_w > 0)
