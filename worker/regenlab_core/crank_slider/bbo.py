"""Biogeography-based optimisation (Simon 2008) of a crank-slider design, section IV of the paper.

Table I: population 200, 100 generations, 2 elites, mutation probability 0.02 per individual
per generation.  Table II: the search box of C, K, a, d, γ, ϕ_l, q_C0 and the discrete lead set.
Cost (W18) = −(q_C,final − q_C,initial) from the u-inversion's (W16); designs that violate a
constraint get a penalty above every feasible cost, graded so that the search is led back:
geometry without real b or G (W1)–(W3) worst, then u not real, then |u| > 1 by how far
(10⁴ + 9·10⁴·(1 − 1/max|u|), below the unreal-u penalty); every penalty is above the worst feasible cost,
a design that empties its capacitor (−Δq_C ≤ q_C0 ≤ 8000 C).

One generation (Simon's algorithm): rank the habitats by cost; habitat k (k = 1 best) emigrates
with μ_k = (P + 1 − k)/(P + 1) and immigrates with λ_k = 1 − μ_k; each variable of each habitat
is replaced, with probability λ_k, by that variable of a habitat drawn with probability ∝ μ
(all habitats migrate from the same old population); then mutation and survivor selection, each
in one of two schemes (`BboSettings`):

- mutation "per_habitat" (Table I's "per individual"): with the mutation probability a habitat has
  one variable redrawn from its range (the lead from its set); "per_variable": every variable is
  redrawn with that probability, as mealpy's OriginalBBO does;
- selection "generational" (Table I's reading, the default): the offspring replace the population
  except that the elites of the old replace the worst of the new; "greedy" (the variant of Simon
  2008 that mealpy's OriginalBBO implements): each habitat keeps the better of itself and its
  offspring, the old elites are merged in and the worst trimmed, so no rank's cost ever rises.
  mealpy replaces habitats one by one as it goes, so later habitats may migrate from earlier
  habitats' offspring; here a generation is one batch.

The population is evaluated as one batch by a compiled kernel of the inversion (`cost_kernel`,
held equal to the vectorised `invert`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import (
    DESIGN_SEARCH_SPACE,
    LEAD_SET_MM_PER_REV,
    BallscrewFriction,
    BboSettings,
    CrankSliderDesign,
    CrankSliderFixed,
)

from .cost_kernel import BAD_GEOMETRY, FEASIBLE, MODEL_CODES, UNREAL_U, population_charge_kernel
from .design import PRELOAD_FRACTION_OF_PEAK_FORCE, peak_axial_force_n
from .gait_input import KneeGait
from .models import ActuatorModel, DesignBatch, coulomb_friction_torques_nm

FloatArray = npt.NDArray[np.float64]

VARIABLES: tuple[str, ...] = tuple(f for f in CrankSliderDesign.model_fields)
LEAD_COLUMN = VARIABLES.index("lead_mm_per_rev")
#: gait sampling step of the cost evaluations [s]: the integrals of (W16) run over one whole period of
#: a smooth periodic input, where the trapezoid rule converges spectrally (Table IV's Δq_C agrees to
#: 1e-8 C between 0.5, 1 and 2 ms)
BBO_STEP_S = 2e-3
#: the cost of a violating design: above every feasible cost (−Δq_C ≤ q_C0 ≤ 8000 C in Table II)
PENALTY_GEOMETRY = 1e6
PENALTY_UNREAL_U = 1e5
PENALTY_U_ABOVE_ONE = 1e4

CostFunction = Callable[[FloatArray], FloatArray]
#: called after the start (generation 0) and after every generation: (generation k, of N, best cost so far)
GenerationCallback = Callable[[int, int, float], None]
#: how many of the final population's best distinct designs a result keeps
TOP_DESIGNS = 5


@dataclass(frozen=True)
class BboResult:
    """The best design, its cost (W18) and the best cost after each generation (index 0: the start)."""

    best_design: CrankSliderDesign
    best_cost: float
    cost_history: FloatArray
    evaluations: int
    #: the final population's best distinct designs with their costs, best first (the best design first)
    top_designs: tuple[tuple[CrankSliderDesign, float], ...] = ()


def design_costs(model: ActuatorModel, x: FloatArray, gait: KneeGait) -> FloatArray:
    """Cost (W18) with section IV's penalties for each row of x (the order of `VARIABLES`), by the
    compiled inversion of the whole population (`cost_kernel`)."""
    lead = x[:, LEAD_COLUMN] * 1e-3 / (2.0 * np.pi)
    preload = np.asarray(model.preload_n, dtype=np.float64)
    if model.name == "coulomb" and model.ballscrew.preload_n is None:
        peak = peak_axial_force_n(DesignBatch.from_matrix(x), gait, model.fixed)
        preload = PRELOAD_FRACTION_OF_PEAK_FORCE * np.nan_to_num(peak)
    extension, retraction = coulomb_friction_torques_nm(lead, model.ballscrew, preload)  # type: ignore[arg-type]
    fixed = model.fixed
    motor = np.array([fixed.motor_constant_nm_per_a, fixed.armature_resistance_ohm, fixed.motor_inertia_kg_m2,
                      fixed.nut_mass_kg, fixed.offset_c_m])
    gain, u_max, status = population_charge_kernel(
        np.ascontiguousarray(x, dtype=np.float64), gait.knee_angle_rad, gait.knee_velocity_rad_s,
        gait.knee_accel_rad_s2, gait.knee_moment_nm, gait.step_s, motor, MODEL_CODES[model.name],
        model.ballscrew.force_driven_efficiency, np.broadcast_to(extension, gain_shape := lead.shape).copy(),
        np.broadcast_to(retraction, gain_shape).copy())
    excess = 1.0 - 1.0 / np.maximum(u_max, 1.0)  # in [0, 1), growing with max |u|
    penalty = PENALTY_U_ABOVE_ONE + 0.9 * (PENALTY_UNREAL_U - PENALTY_U_ABOVE_ONE) * excess
    return np.select([status == FEASIBLE, status == BAD_GEOMETRY, status == UNREAL_U], [-gain, PENALTY_GEOMETRY,
                     PENALTY_UNREAL_U], penalty)


def _random_designs(rng: np.random.Generator, count: int, low: FloatArray, high: FloatArray) -> FloatArray:
    x = rng.uniform(low, high, size=(count, low.size))
    x[:, LEAD_COLUMN] = rng.choice(LEAD_SET_MM_PER_REV, size=count)
    return x


def bbo_generations(cost: CostFunction, settings: BboSettings) -> Iterator[tuple[FloatArray, FloatArray]]:
    """Simon's BBO of a cost such as (W18) over Table II (the module docstring's generation), seeded by
    `settings.seed`: the population sorted by cost and its costs, after the start and after each generation."""
    rng = np.random.default_rng(settings.seed)
    low = np.array([DESIGN_SEARCH_SPACE[v][0] for v in VARIABLES])
    high = np.array([DESIGN_SEARCH_SPACE[v][1] for v in VARIABLES])
    size, elites = settings.population, min(settings.elites, settings.population - 1)
    population = _random_designs(rng, size, low, high)
    population, costs = _by_cost(population, cost(population))
    yield population, costs
    emigration = (size - np.arange(size)) / (size + 1)
    immigration = 1.0 - emigration
    wheel = np.cumsum(emigration) / emigration.sum()
    mutate, select = MUTATIONS[settings.mutation], SELECTIONS[settings.selection]
    for _ in range(settings.generations):
        migrate = rng.random(population.shape) < immigration[:, None]
        sources = np.minimum(np.searchsorted(wheel, rng.random(population.shape)), size - 1)
        offspring = np.where(migrate, population[sources, np.arange(low.size)], population)
        offspring = mutate(rng, offspring, settings.mutation_probability, low, high)
        population, costs = select(population, costs, offspring, cost(offspring), elites)
        yield population, costs


def bbo_minimise(cost: CostFunction, settings: BboSettings, on_generation: GenerationCallback | None = None) -> BboResult:
    """Simon's BBO (`bbo_generations`) of a cost such as (W18) over Table II, seeded by `settings.seed`.

    `on_generation` hears the best cost after the start and after each generation (it may raise to stop the run)."""
    report = on_generation or (lambda generation, generations, best: None)
    history: list[float] = []
    for population, costs in bbo_generations(cost, settings):
        history.append(float(costs[0]))
        report(len(history) - 1, settings.generations, history[-1])
    top = _top_designs(population, costs)
    return BboResult(top[0][0], float(costs[0]), np.array(history), settings.population * (settings.generations + 1),
                     top)


def _by_cost(population: FloatArray, costs: FloatArray) -> tuple[FloatArray, FloatArray]:
    order = np.argsort(costs, kind="stable")
    return population[order], costs[order]


def _generational_selection(population: FloatArray, costs: FloatArray, offspring: FloatArray,
                            offspring_costs: FloatArray, elites: int) -> tuple[FloatArray, FloatArray]:
    """Table I's reading: the offspring replace the (sorted) population, the old elites replace the worst offspring."""
    if elites:
        worst = np.argsort(offspring_costs, kind="stable")[offspring_costs.size - elites:]
        offspring[worst], offspring_costs[worst] = population[:elites], costs[:elites]
    return _by_cost(offspring, offspring_costs)


def _greedy_selection(population: FloatArray, costs: FloatArray, offspring: FloatArray, offspring_costs: FloatArray,
                      elites: int) -> tuple[FloatArray, FloatArray]:
    """mealpy's OriginalBBO (of Simon 2008): each habitat keeps its offspring only if strictly better, the old
    elites are merged in and the population trimmed to its size, best first."""
    better = offspring_costs < costs
    kept = np.where(better[:, None], offspring, population)
    kept_costs = np.where(better, offspring_costs, costs)
    merged, merged_costs = _by_cost(np.concatenate([kept, population[:elites]]),
                                    np.concatenate([kept_costs, costs[:elites]]))
    return merged[:costs.size], merged_costs[:costs.size]


def _top_designs(population: FloatArray, costs: FloatArray) -> tuple[tuple[CrankSliderDesign, float], ...]:
    """The first TOP_DESIGNS distinct rows of a population sorted by cost, as designs with their costs."""
    _, first = np.unique(population, axis=0, return_index=True)
    rows = np.sort(first)[:TOP_DESIGNS]
    return tuple((CrankSliderDesign(**{v: float(population[i, j]) for j, v in enumerate(VARIABLES)}), float(costs[i]))
                 for i in rows)


def _mutate_per_habitat(rng: np.random.Generator, x: FloatArray, probability: float, low: FloatArray,
                        high: FloatArray) -> FloatArray:
    """Table I: with `probability` per habitat, one variable redrawn uniformly from its range (the lead from its set)."""
    mutants = np.flatnonzero(rng.random(x.shape[0]) < probability)
    columns = rng.integers(0, low.size, size=mutants.size)
    fresh = _random_designs(rng, mutants.size, low, high)
    x[mutants, columns] = fresh[np.arange(mutants.size), columns]
    return x


def _mutate_per_variable(rng: np.random.Generator, x: FloatArray, probability: float, low: FloatArray,
                         high: FloatArray) -> FloatArray:
    """mealpy's OriginalBBO: with `probability` per variable, each redrawn uniformly from its range (the lead
    from its set)."""
    redraw = rng.random(x.shape) < probability
    return np.where(redraw, _random_designs(rng, x.shape[0], low, high), x)


Mutation = Callable[[np.random.Generator, FloatArray, float, FloatArray, FloatArray], FloatArray]
Selection = Callable[[FloatArray, FloatArray, FloatArray, FloatArray, int], tuple[FloatArray, FloatArray]]
#: `BboSettings.mutation` and `BboSettings.selection`, by name
MUTATIONS: dict[str, Mutation] = {"per_habitat": _mutate_per_habitat, "per_variable": _mutate_per_variable}
SELECTIONS: dict[str, Selection] = {"generational": _generational_selection, "greedy": _greedy_selection}


def optimise_design(name: str, gait: KneeGait, settings: BboSettings | None = None,
                    fixed: CrankSliderFixed | None = None, ballscrew: BallscrewFriction | None = None,
                    on_generation: GenerationCallback | None = None) -> BboResult:
    """BBO of the named model's design on the gait, cost (W18) with penalties (section IV, Tables I–II).

    The Coulomb model without a given preload takes 10 % of each design's own peak (W20) force."""
    ballscrew = ballscrew or BallscrewFriction()
    model = ActuatorModel(name, fixed or CrankSliderFixed(), ballscrew, ballscrew.preload_n or 0.0)
    return bbo_minimise(lambda x: design_costs(model, x, gait), settings or BboSettings(), on_generation)


def optimization_record(name: str, cadence: str, body_mass_kg: float, settings: BboSettings,
                        fixed: CrankSliderFixed | None = None, ballscrew: BallscrewFriction | None = None,
                        on_generation: GenerationCallback | None = None) -> dict[str, object]:
    """BBO (Tables I–II, cost (W18)) on Winter's cadence average at `BBO_STEP_S`, and the best
    designs re-evaluated on the finer evaluation grid (`evaluate_design`): what a run stores."""
    from .design import evaluate_design
    from .gait_input import winter_knee_gait

    result = optimise_design(name, winter_knee_gait(cadence, body_mass_kg, BBO_STEP_S), settings, fixed, ballscrew,
                             on_generation)
    gait = winter_knee_gait(cadence, body_mass_kg)
    return {
        "model": name, "cadence": cadence, "body_mass_kg": body_mass_kg, "settings": settings.model_dump(),
        "best_design": result.best_design.model_dump(), "best_cost_c": result.best_cost,
        "cost_history_c": result.cost_history.tolist(), "evaluations": result.evaluations,
        "evaluation": evaluate_design(name, result.best_design, gait, fixed, ballscrew).to_dict(),
        "top_designs": [{"design": design.model_dump(), "cost_c": cost} for design, cost in result.top_designs],
    }
