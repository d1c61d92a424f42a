"""Crank-slider kinematics (W1)–(W4) and the basic model against Table IV of the crank-slider paper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from regenlab_core.crank_slider import kinematics as kin
from regenlab_core.crank_slider.gait_input import DEFAULT_BODY_MASS_KG, winter_knee_gait
from regenlab_core.crank_slider.inversion import invert
from regenlab_core.crank_slider.models import ActuatorModel, DesignBatch
from regenlab_core.errors import ParameterError
from regenlab_schema import (
    TABLE_IV_DESIGN,
    BallscrewFriction,
    CrankSliderDesign,
    CrankSliderFixed,
)

GEOMETRIES = [  # a, d, c, γ
    (0.055, 0.25, 0.0, 1.32),
    (0.061, 0.30, 0.02, 0.49),
    (0.10, 0.12, 0.03, 2.5),
]


@pytest.mark.parametrize(("a", "d", "c", "gamma"), GEOMETRIES)
def test_screw_length_inverts_w1_and_g_is_its_derivative(a: float, d: float, c: float, gamma: float) -> None:
    theta2 = np.linspace(0.3, 2.8, 201)
    b = kin.screw_length_m(theta2, a, d, c, gamma)
    back = kin.crank_angle_from_screw_rad(b, a, d, c, gamma)
    # (W1)'s arccos returns θ_2 − π folded into [0, π]: cos agrees, the branch is the mirror image
    np.testing.assert_allclose(np.cos(back), np.cos(theta2), atol=1e-12)
    ratio = kin.crank_ratio_rad_per_m(b, a, d, c, gamma)
    numeric = np.gradient(theta2, b)
    np.testing.assert_allclose(ratio[5:-5], np.abs(numeric[5:-5]), rtol=1e-3)


def test_motor_motion_satisfies_w4_and_differentiates_consistently() -> None:
    gait = winter_knee_gait("fast", step_s=2e-4)
    design = TABLE_IV_DESIGN
    motion = kin.motor_motion(gait.knee_angle_rad, gait.knee_velocity_rad_s, gait.knee_accel_rad_s2, design.a_m,
                              design.d_m, 0.0, design.gamma_rad, design.phi_l_rad, design.lead_m_per_rad)
    assert bool(motion.feasible)
    # (W4): ϕ̇_k = G·l·θ̇_m, G > 0
    np.testing.assert_allclose(motion.crank_ratio_rad_per_m * design.lead_m_per_rad * motion.motor_velocity_rad_s,
                               gait.knee_velocity_rad_s, atol=1e-10)
    assert np.all(motion.crank_ratio_rad_per_m > 0)
    numeric = np.gradient(motion.motor_velocity_rad_s, gait.t_s)
    scale = np.abs(motion.motor_accel_rad_s2).max()
    assert np.abs(numeric[2:-2] - motion.motor_accel_rad_s2[2:-2]).max() < 1e-3 * scale


def test_infeasible_geometries_are_named() -> None:
    gait = winter_knee_gait("fast")
    args = (gait.knee_angle_rad, gait.knee_velocity_rad_s, gait.knee_accel_rad_s2)
    # θ_2 = π − ϕ_l − ϕ_k crosses 0 during the stride: a dead centre, G not real
    dead = kin.motor_motion(*args, 0.055, 0.25, 0.0, 1.32, math.pi - 0.3, 8e-4)
    assert not bool(dead.feasible) and "dead centre" in str(dead.reason)
    # an offset c larger than the links: D < 0, b not real
    unreal = kin.motor_motion(*args, 0.02, 0.03, 0.2, 1.57, 1.17, 8e-4)
    assert not bool(unreal.feasible) and "not real" in str(unreal.reason)


def test_gait_input_checks_its_arguments() -> None:
    with pytest.raises(ParameterError, match="cadence"):
        winter_knee_gait("brisk")
    with pytest.raises(ParameterError, match="body_mass_kg"):
        winter_knee_gait("fast", body_mass_kg=5.0)
    gait = winter_knee_gait("natural")
    assert (gait.t_s.size - 1) % 2 == 0 and gait.t_s[-1] == pytest.approx(1.14286)


def test_basic_model_reproduces_table_iv_on_the_fast_cadence() -> None:
    """Table IV: 0.3932 C and 11.94 J per stride, within 5 %, at the default body mass."""
    gait = winter_knee_gait("fast", DEFAULT_BODY_MASS_KG)
    inversion = invert(ActuatorModel("basic", CrankSliderFixed(), BallscrewFriction()),
                       DesignBatch.of([TABLE_IV_DESIGN]), gait)
    charge = inversion.charge_c[0]
    delta_energy = (charge[-1] ** 2 - charge[0] ** 2) / (2 * TABLE_IV_DESIGN.capacitance_f)
    assert bool(inversion.feasible[0])
    assert inversion.delta_charge_c[0] == pytest.approx(0.3932, rel=0.05)
    assert delta_energy == pytest.approx(11.94, rel=0.05)
    assert 0 < inversion.u_max[0] <= 1


def test_design_batch_round_trips_designs() -> None:
    designs = [TABLE_IV_DESIGN, CrankSliderDesign(capacitance_f=10.0, lead_mm_per_rev=2.0)]
    batch = DesignBatch.of(designs)
    assert [batch.design(i) for i in range(batch.size)] == designs
