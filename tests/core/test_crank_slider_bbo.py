"""BBO (Simon 2008) over Table II: designs at least as good as Table IV from every seed, within every
constraint, reproducible; the penalties of section IV rank violations above every feasible design.
The defaults are Table I's reading (generational, mutation per habitat) and give the runs they gave
before the schemes existed; greedy selection never lets a rank's cost rise; mutation per variable
redraws p_m of the variables."""

from __future__ import annotations

import numpy as np
import pytest

from regenlab_core.crank_slider.bbo import (
    BBO_STEP_S,
    LEAD_COLUMN,
    MUTATIONS,
    PENALTY_GEOMETRY,
    PENALTY_U_ABOVE_ONE,
    PENALTY_UNREAL_U,
    VARIABLES,
    bbo_generations,
    bbo_minimise,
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


@pytest.mark.parametrize("schemes", [{}, {"selection": "greedy", "mutation": "per_variable"}],
                         ids=["table-i-reading", "mealpy-scheme"])
def test_bbo_beats_table_iv_from_every_seed_within_the_constraints(bbo_gait, schemes) -> None:
    table_iv_gain = 0.3935
    gains = []
    for seed in range(10):
        result = optimise_design("basic", bbo_gait, BboSettings(seed=seed, **schemes))  # Table I's budget, ≤ 1 s a run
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


BOX_LOW = np.array([DESIGN_SEARCH_SPACE[v][0] for v in VARIABLES])
BOX_HIGH = np.array([DESIGN_SEARCH_SPACE[v][1] for v in VARIABLES])


def _table_i_reading(cost, settings: BboSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The generation as it was written before the schemes existed, draw for draw: the best cost after the
    start and after each generation, and the final population and its costs."""
    rng = np.random.default_rng(settings.seed)
    size, elites, columns = settings.population, min(settings.elites, settings.population - 1), len(VARIABLES)

    def random_designs(count: int) -> np.ndarray:
        x = rng.uniform(BOX_LOW, BOX_HIGH, size=(count, columns))
        x[:, LEAD_COLUMN] = rng.choice(LEAD_SET_MM_PER_REV, size=count)
        return x

    population = random_designs(size)
    costs = cost(population)
    order = np.argsort(costs, kind="stable")
    population, costs = population[order], costs[order]
    history = [costs[0]]
    emigration = (size + 1 - np.arange(1, size + 1)) / (size + 1)
    wheel = np.cumsum(emigration) / emigration.sum()
    for _ in range(settings.generations):
        kept, kept_costs = population[:elites].copy(), costs[:elites].copy()
        migrate = rng.random(population.shape) < (1.0 - emigration)[:, None]
        sources = np.minimum(np.searchsorted(wheel, rng.random(population.shape)), size - 1)
        offspring = np.where(migrate, population[sources, np.arange(columns)], population)
        mutants = np.flatnonzero(rng.random(size) < settings.mutation_probability)
        redrawn = rng.integers(0, columns, size=mutants.size)
        offspring[mutants, redrawn] = random_designs(mutants.size)[np.arange(mutants.size), redrawn]
        offspring_costs = cost(offspring)
        worst = np.argsort(offspring_costs, kind="stable")[size - elites:]
        offspring[worst], offspring_costs[worst] = kept, kept_costs
        order = np.argsort(offspring_costs, kind="stable")
        population, costs = offspring[order], offspring_costs[order]
        history.append(costs[0])
    return np.array(history), population, costs


@pytest.mark.parametrize("seed", [0, 5])
def test_default_settings_are_table_i_reading_draw_for_draw(bbo_gait, seed) -> None:
    def cost(x):
        return design_costs(BASIC, x, bbo_gait)

    history, population, costs = _table_i_reading(cost, BboSettings(seed=seed))
    default = bbo_minimise(cost, BboSettings(seed=seed))
    np.testing.assert_array_equal(default.cost_history, history)
    *_, (final, final_costs) = bbo_generations(cost, BboSettings(seed=seed, selection="generational",
                                                                  mutation="per_habitat"))
    np.testing.assert_array_equal(final, population)
    np.testing.assert_array_equal(final_costs, costs)


def _rank_costs(bbo_gait, selection: str) -> list[np.ndarray]:
    settings = BboSettings(population=60, generations=40, seed=2, selection=selection, mutation="per_variable")
    generations = []
    for population, costs in bbo_generations(lambda x: design_costs(BASIC, x, bbo_gait), settings):
        np.testing.assert_array_equal(costs, design_costs(BASIC, population, bbo_gait))  # the costs are the rows'
        generations.append(costs.copy())
    return generations


def test_greedy_selection_never_lets_a_cost_rise(bbo_gait) -> None:
    greedy = np.array(_rank_costs(bbo_gait, "greedy"))
    assert np.all(np.diff(greedy, axis=0) <= 0)  # each rank's cost: the k-th best never gets worse
    assert np.all(np.diff(greedy[:, 0]) <= 0) and greedy[-1, 0] < greedy[0, 0]
    assert greedy[-1].mean() < greedy[0].mean()
    generational = np.array(_rank_costs(bbo_gait, "generational"))
    assert np.any(np.diff(generational, axis=0) > 0)  # what greedy prevents: the generational scheme loses habitats
    assert np.all(np.diff(generational[:, 0]) <= 0)  # but keeps its elites


def _changed(mutate, probability: float, rows: int = 25_000) -> np.ndarray:
    rng = np.random.default_rng(21)
    x = np.column_stack([rng.uniform(BOX_LOW[j], BOX_HIGH[j], rows) for j in range(BOX_LOW.size)])
    x[:, LEAD_COLUMN] = rng.choice(LEAD_SET_MM_PER_REV, rows)
    mutated = mutate(np.random.default_rng(22), x.copy(), probability, BOX_LOW, BOX_HIGH)
    assert np.all((BOX_LOW <= mutated) & (mutated <= BOX_HIGH))
    assert np.isin(mutated[:, LEAD_COLUMN], LEAD_SET_MM_PER_REV).all()
    return mutated != x


def _within_binomial(count: int, trials: int, p: float) -> bool:
    return abs(count - trials * p) <= 4.0 * np.sqrt(trials * p * (1 - p))


def test_mutation_per_variable_redraws_p_m_of_the_variables() -> None:
    changed = _changed(MUTATIONS["per_variable"], 0.02)
    continuous = np.delete(changed, LEAD_COLUMN, axis=1)
    assert _within_binomial(int(continuous.sum()), continuous.size, 0.02), continuous.mean()
    # a redrawn lead equals the old one with probability 1/10 (ten leads in the set)
    assert _within_binomial(int(changed[:, LEAD_COLUMN].sum()), changed.shape[0], 0.02 * 0.9)
    assert np.sum(changed.sum(axis=1) >= 2) > 0  # independent per variable: some habitats lose two or more


def test_mutation_per_habitat_redraws_one_variable_of_p_m_of_the_habitats() -> None:
    changed = _changed(MUTATIONS["per_habitat"], 0.02)
    assert changed.sum(axis=1).max() == 1
    # the redrawn variable is the lead in 1/8 of the mutants, and then the same lead in 1/10 of those
    assert _within_binomial(int(changed.any(axis=1).sum()), changed.shape[0], 0.02 * (1 - 0.1 / len(VARIABLES)))
