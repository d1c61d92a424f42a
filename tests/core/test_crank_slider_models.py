"""The crank-slider paper's identities and figures: energy balance, u-inversion tracking, (W16)
against the ODE, and Table IV's design under the Coulomb model and Table V's under the efficiency model."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from regenlab_core.crank_slider.design import actuator_model, evaluate_design, peak_axial_force_n
from regenlab_core.crank_slider.gait_input import winter_knee_gait
from regenlab_core.crank_slider.inversion import invert
from regenlab_core.crank_slider.models import DesignBatch, coulomb_friction_torques_nm, screw_efficiency
from regenlab_core.crank_slider.simulation import simulate
from regenlab_schema import TABLE_IV_DESIGN, TABLE_V_DESIGN, BallscrewFriction, CrankSliderFixed

#: the ballscrew the paper selects for Table IV (section V-B): 5.08 mm/rev, preload 142.1 N
SELECTED_BALLSCREW = BallscrewFriction(preload_n=142.1)
CASES = [("basic", TABLE_IV_DESIGN), ("coulomb", TABLE_IV_DESIGN), ("efficiency", TABLE_V_DESIGN)]


@pytest.fixture(scope="module")
def fast_gait():
    return winter_knee_gait("fast")


def _run(name, design, gait, ballscrew=SELECTED_BALLSCREW):
    model = actuator_model(name, design, gait, ballscrew=ballscrew)
    batch = DesignBatch.of([design])
    inversion = invert(model, batch, gait)
    return model, batch, inversion, simulate(model, batch, gait, inversion)


@pytest.mark.parametrize(("name", "design"), CASES)
def test_energy_balance_of_every_model_closes_to_1e4_of_the_human_input(name, design, fast_gait) -> None:
    *_, simulation = _run(name, design, fast_gait)
    energy = simulation.energy
    assert energy.human_j[0] > 10.0
    assert abs(energy.balance_residual_j[0]) < 1e-4 * energy.human_j[0]
    if name == "basic":
        assert energy.friction_j[0] == 0.0
    else:
        assert energy.friction_j[0] > 0.5  # the friction element takes energy in both friction models


@pytest.mark.parametrize("cadence", ["slow", "natural", "fast"])
def test_u_inversion_then_simulation_tracks_the_basic_model(cadence) -> None:
    gait = winter_knee_gait(cadence)
    *_, inversion, simulation = _run("basic", TABLE_IV_DESIGN, gait)
    assert bool(inversion.feasible[0])
    assert simulation.rms_tracking_rad[0] < 1e-4  # (W19), summed over the RK4 steps
    np.testing.assert_allclose(simulation.delta_charge_c, inversion.delta_charge_c, rtol=1e-4)


#: Simpson's rule on the RK4 steps; u jumps where the Coulomb friction (W7) flips sign, which costs it accuracy
W16_TOLERANCE = {"basic": 1e-4, "coulomb": 5e-4, "efficiency": 1e-4}


@pytest.mark.parametrize(("name", "design"), CASES)
def test_w16_with_the_simulated_charge_agrees_with_the_ode(name, design, fast_gait) -> None:
    model, _, _, simulation = _run(name, design, fast_gait)
    fixed = model.fixed
    alpha, res = fixed.motor_constant_nm_per_a, fixed.armature_resistance_ohm
    rc = res * design.capacitance_f
    u_q = simulation.u[0] * simulation.charge_c[0]
    t = simulation.t_s
    x3_squared = 2 * (-simpson(u_q**2, x=t) / rc + alpha / res * simpson(u_q * simulation.motor_velocity_rad_s[0], x=t))
    x3 = np.sqrt(x3_squared + design.charge0_c**2)
    delta = simulation.delta_charge_c[0]
    assert x3 - design.charge0_c == pytest.approx(delta, rel=W16_TOLERANCE[name])


def test_w8_friction_and_w11_efficiency_switch() -> None:
    ballscrew = BallscrewFriction(preload_n=100.0)
    lead = 5.08e-3 / (2 * np.pi)
    extension, retraction = coulomb_friction_torques_nm(lead, ballscrew, 100.0)
    # raising the preload against the lead costs more than lowering it; both scale with F_P
    assert extension > retraction > 0
    double = coulomb_friction_torques_nm(lead, ballscrew, 200.0)
    assert double[0] == pytest.approx(2 * extension) and double[1] == pytest.approx(2 * retraction)
    # with μ = 0 both reduce to F_P·l/(2π), l in m/rad as (W8) is written with the l of (W4)
    ideal = coulomb_friction_torques_nm(lead, BallscrewFriction(friction_coefficient=0.0), 100.0)
    assert ideal[0] == pytest.approx(100.0 * lead / (2 * np.pi)) and ideal[1] == pytest.approx(ideal[0])
    eta = screw_efficiency(np.array([5.0, -5.0, 0.0]), 0.9)
    np.testing.assert_allclose(eta, [0.9, 1 / 0.9, 1 / 0.9])


def test_coulomb_model_with_the_selected_ballscrew_gives_section_v_b_figures(fast_gait) -> None:
    """Section V-B: capacitor ≈ 7.95 J, human ≈ 26.58 J, peak axial force (W20) ≈ 1421 N, each within 15 %."""
    result = evaluate_design("coulomb", TABLE_IV_DESIGN, fast_gait, ballscrew=SELECTED_BALLSCREW)
    peak = peak_axial_force_n(DesignBatch.of([TABLE_IV_DESIGN]), fast_gait, CrankSliderFixed())[0]
    assert result.feasible
    assert result.delta_energy_j == pytest.approx(7.95, rel=0.15)
    assert result.human_energy_j == pytest.approx(26.58, rel=0.15)
    assert peak == pytest.approx(1421.0, rel=0.15)
    # the paper's ordering: motor resistance losses two to three times (here 3.5×) the friction losses
    assert 2.0 < result.energy_j["resistance_j"] / result.energy_j["friction_j"] < 4.0


def test_default_preload_is_a_tenth_of_the_peak_axial_force(fast_gait) -> None:
    peak = peak_axial_force_n(DesignBatch.of([TABLE_IV_DESIGN]), fast_gait, CrankSliderFixed())[0]
    result = evaluate_design("coulomb", TABLE_IV_DESIGN, fast_gait)
    assert result.preload_n == pytest.approx(0.1 * peak)


@pytest.mark.xfail(strict=True, reason=(
    "Table V under the efficiency model gives 6.01 J to the capacitor (0.181 C), not the paper's 1.85 J "
    "(0.056 C): with η switching 0.9 ↔ 1/0.9 on the screw's power flow (W11) the friction takes 6.31 J of "
    "24.01 J from the human, the paper reports 9.67 J; the residual is not from the body mass (the human input "
    "scales with it, the friction share stays ~26 %) nor the input handling (see the README's sensitivity table)"))
def test_efficiency_model_gives_table_v_capacitor_energy(fast_gait) -> None:
    result = evaluate_design("efficiency", TABLE_V_DESIGN, fast_gait)
    assert result.delta_energy_j == pytest.approx(1.85, rel=0.15)


@pytest.mark.xfail(strict=True, reason=(
    "The efficiency model's online simulation tracks Table V to 1.3e-7 rad by (W19), not the paper's 0.0011 rad: "
    "here η is re-evaluated from the simulated state and switches where the inversion's does, so the tracking "
    "stays at the integrator's error; the paper's larger error comes from its switching timing, which it does not give"))
def test_efficiency_model_gives_table_v_tracking(fast_gait) -> None:
    result = evaluate_design("efficiency", TABLE_V_DESIGN, fast_gait)
    assert result.rms_tracking_rad == pytest.approx(0.0011, rel=0.15)
