"""Leg model (5.4): signs, equivalence of pivot acceleration and gravity, energy conservation."""

from __future__ import annotations

import numpy as np
import pytest

from regenlab_core import leg
from regenlab_core.simulate import SwingInputs, simulate_swing
from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams

LEG = LegParams()
G = leg.STANDARD_GRAVITY_M_S2


def test_gravity_restores_and_flexion_torque_swings_the_shank_back() -> None:
    assert leg.shank_acceleration(0.3, 0.0, 0.0, 0.0, LEG) < 0.0
    assert leg.shank_acceleration(-0.3, 0.0, 0.0, 0.0, LEG) > 0.0
    # a positive (flexion) knee torque of 1 N·m adds -1/I to the shank acceleration
    delta = leg.shank_acceleration(0.2, 1.0, 0.0, 0.0, LEG) - leg.shank_acceleration(0.2, 0.0, 0.0, 0.0, LEG)
    assert delta == pytest.approx(-1.0 / LEG.inertia_about_knee_kg_m2, rel=1e-12)
    # a forward-accelerating knee leaves the hanging shank behind
    assert leg.shank_acceleration(0.0, 0.0, 5.0, 0.0, LEG) == pytest.approx(
        -LEG.shank_foot_mass_kg * LEG.com_distance_m * 5.0 / LEG.inertia_about_knee_kg_m2, rel=1e-12
    )


def test_upward_pivot_acceleration_is_equivalent_to_stronger_gravity() -> None:
    theta = np.linspace(-1.0, 1.0, 9)
    np.testing.assert_allclose(
        leg.shank_acceleration(theta, 0.0, 0.0, 3.0, LEG), leg.shank_acceleration(theta, 0.0, 0.0, 0.0, LEG, G + 3.0), rtol=1e-14
    )


def test_small_angle_frequency_is_that_of_a_physical_pendulum() -> None:
    theta = 1e-6
    omega_sq = -leg.shank_acceleration(theta, 0.0, 0.0, 0.0, LEG) / theta
    assert omega_sq == pytest.approx(LEG.shank_foot_mass_kg * G * LEG.com_distance_m / LEG.inertia_about_knee_kg_m2, rel=1e-9)


def _free_pendulum_swing() -> tuple[object, DeviceProfile]:
    frictionless = DriveParams(coulomb_friction_nm=0.0, viscous_friction_nms_rad=0.0, friction_current_sensitivity_nm_per_a=0.0)
    device = DeviceProfile(drive=frictionless)
    no_damping = ControllerParams(
        flexion_gamma0_nms_rad=0.0,
        flexion_gamma1_nms_rad_per_m_s=0.0,
        extension_delta_m_nms_rad_per_m_s=0.0,
        baseline_extension_terminal_damping_nms_rad=0.0,
    )
    n = 1201
    t = np.linspace(0.0, 1.2, n)
    thigh = np.full(n, 0.4)  # fixed thigh and a fixed knee: the pivot does not move
    inputs = SwingInputs(t, thigh, np.zeros(n), np.zeros(n), np.zeros(n), 0.5, 4.0, 1.0)
    return simulate_swing(inputs, "baseline", device, no_damping), device


def test_fixed_pivot_pendulum_conserves_energy_and_regenerates_nothing() -> None:
    result, device = _free_pendulum_swing()
    free = result.phase[0] != 2  # before the extension stop
    assert result.reached_peak[0] and result.reached_stop[0]
    energy = leg.pendulum_energy(result.shank_angle_rad[0, free], result.shank_velocity_rad_s[0, free], device.leg)
    assert np.ptp(energy) < 1e-8 * energy[0]
    assert np.all(result.motor_current_a == 0.0)
    assert result.swing.electrical_j[0] == 0.0 and result.swing.motor_mech_j[0] == 0.0
    assert result.swing.joint_mech_j[0] == 0.0
