"""BBO (Simon 2008) over Table II: designs at least as good as Table IV from every seed, within every
constraint, reproducible; the penalties of section IV rank violations above every feasible design."""

from __future__ import annotations

import numpy as np
import pytest

from regenlab_core.crank_slider.bbo import (
    BBO_STEP_S,
    PENALTY_GEOMETRY,
    PENALTY_U_ABOVE_ONE,
    PENALTY_UNREAL_U,
    VARIABLES,
    design_costs,
    optimise_design,
)
from regenlab_core.crank_slider.design import evaluate_design
from regenlab_core.crank_slider.gait_input import winter_knee_gait
from regenlab_core.crank_slider.inversion import invert
from regenlab_core.crank_slider.models import ActuatorModel, DesignBatch
from regenlab_schema import (
    DESIGN_SEARCH_SPACE,
    LEAD_SET_MM_PER_REV,
    TABLE_IV_DESIGN,
    BallscrewFriction,
    BboSettings,
    CrankSliderFixed,
)

BASIC = ActuatorModel("basic", CrankSliderFixed(), BallscrewFriction())


@pytest.fixture(scope="module")
def bbo_gait():
    return winter_knee_gait("fast", step_s=BBO_STEP_S)


def _row(design) -> np.ndarray:
    return np.array([[getattr(design, v) for v in VARIABLES]])


def test_cost_is_w18_and_penalties_rank_violations(bbo_gait) -> None:
    table_iv = design_costs(BASIC, _row(TABLE_IV_DESIGN), bbo_gait)[0]
    assert table_iv == pytest.approx(-0.3935, abs=5e-4)  # −Δq_C (W18), the 2 ms grid agrees with the 0.5 ms one
    bad_u = design_costs(BASIC, _row(TABLE_IV_DESIGN.model_copy(update={"charge0_c": 100.0})), bbo_gait)[0]
    dead = design_costs(BASIC, _row(TABLE_IV_DESIGN.model_copy(update={"phi_l_rad": 2.84})), bbo_gait)[0]
    empty = design_costs(BASIC, _row(TABLE_IV_DESIGN.model_copy(update={"charge0_c": 0.0})), bbo_gait)[0]
    assert PENALTY_U_ABOVE_ONE < bad_u < PENALTY_UNREAL_U
    assert dead == PENALTY_GEOMETRY
    assert empty >= PENALTY_U_ABOVE_ONE  # q_C0 = 0: u = u·x_3/x_3 is not defined
    zero_links = _row(TABLE_IV_DESIGN)
    zero_links[0, VARIABLES.index("a_m")] = 0.0  # Table II's lower bound: G of (W3) is not finite
    assert design_costs(BASIC, zero_links, bbo_gait)[0] >= PENALTY_U_ABOVE_ONE


@pytest.mark.parametrize("name", ["basic", "coulomb", "efficiency"])
def test_compiled_costs_equal_the_numpy_inversion(name, bbo_gait) -> None:
    rng = np.random.default_rng(11)
    x = np.column_stack([rng.uniform(*DESIGN_SEARCH_SPACE[v], 600) for v in VARIABLES])
    x[:, VARIABLES.index("lead_mm_per_rev")] = rng.choice(LEAD_SET_MM_PER_REV, 600)
    model = ActuatorModel(name, CrankSliderFixed(), BallscrewFriction(preload_n=142.1), 142.1 if name == "coulomb" else 0.0)
    costs = design_costs(model, x, bbo_gait)
    inversion = invert(model, DesignBatch.from_matrix(x), bbo_gait)
    feasible = inversion.feasible
    assert 50 < feasible.sum() < 550  # both kinds are exercised
    np.testing.assert_allclose(costs[feasible], -inversion.delta_charge_c[feasible], rtol=1e-9, atol=1e-9)
    assert np.all(costs[~feasible] >= PENALTY_U_ABOVE_ONE)
    geometry = ~inversion.motion.feasible
    assert np.all(costs[geometry] == PENALTY_GEOMETRY)
    above_one = ~feasible & ~geometry & (costs < PENALTY_UNREAL_U)
    np.testing.assert_allclose(costs[above_one], PENALTY_U_ABOVE_ONE + 0.9 * (PENALTY_UNREAL_U - PENALTY_U_ABOVE_ONE)
                               * (1 - 1 / inversion.u_max[above_one]), rtol=1e-9)


def test_bbo_beats_table_iv_from_every_seed_within_the_constraints(bbo_gait) -> None:
    table_iv_gain = 0.3935
    gains = []
    for seed in range(10):
        result = optimise_design("basic", bbo_gait, BboSettings(seed=seed))  # Table I's full budget, ~0.7 s a run
        best = result.best_design
        for name, (low, high) in DESIGN_SEARCH_SPACE.items():
            assert low <= getattr(best, name) <= high, name
        assert best.lead_mm_per_rev in LEAD_SET_MM_PER_REV
        assert np.all(np.diff(result.cost_history) <= 0)
        gains.append(-result.best_cost)
        if seed < 2:  # re-checked by the full evaluation: feasible, |u| ≤ 1, the same charge on the fine grid
            evaluation = evaluate_design("basic", best, winter_knee_gait("fast"))
            assert evaluation.feasible and evaluation.u_max <= 1.0
            assert evaluation.delta_charge_c == pytest.approx(-result.best_cost, rel=1e-3)
    assert min(gains) >= table_iv_gain, f"gains over 10 seeds: {np.round(gains, 4)}"


def test_bbo_is_reproducible_per_seed(bbo_gait) -> None:
    settings = BboSettings(population=30, generations=5, seed=7)
    first, second = (optimise_design("basic", bbo_gait, settings) for _ in range(2))
    assert first.best_design == second.best_design
    np.testing.assert_array_equal(first.cost_history, second.cost_history)
    other = optimise_design("basic", bbo_gait, settings.model_copy(update={"seed": 8}))
    assert other.best_design != first.best_design


def test_bbo_optimises_the_friction_models_too(bbo_gait) -> None:
    for name in ("efficiency", "coulomb"):
        result = optimise_design(name, bbo_gait, BboSettings(population=40, generations=5, seed=1))
        assert result.best_cost < 0  # a design that gains charge, found within the constraints
