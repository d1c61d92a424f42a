"""Crank-slider actuator design (the crank-slider paper): a full BBO run of Table I (200 × 100)
on the basic model, one core, and the batch cost evaluation against evaluating the same
population one design at a time.

Run: python benchmarks/bench_actuator.py  (one line per figure; `run()` returns them as dicts with
the keys of benchmarks/run.py).  Target (issue 13): a full basic-model BBO run <= 2 s on one core.

The peer is mealpy's `OriginalBBO` (Simon's BBO) on the same objective (`design_costs`, one design
per call: mealpy evaluates one solution at a time), the same budget (200 habitats × 100
generations, 2 elites, mutation 0.02) and the same search space (Table II's box, the lead as an
index into its set).  mealpy 3.0.3 declares numpy <= 1.26.0 but runs on numpy 2, so it is a
benchmark-only peer installed without its declared dependencies (benchmarks/requirements-peers.txt);
without it the peer's figures are skipped with the reason printed.

Two of ours beside it, over PEER_SEEDS, interleaved seed by seed (ours, mealpy, ours) so that load
drift on the shared machine hits all three: like for like, our BBO with mealpy's schemes
(selection "greedy", mutation "per_variable", the same p_m 0.02 per variable); and the app's default,
Table I's reading (generational, mutation per habitat).  Each prints the median time, the ratio
mealpy / ours, the median final cost and the cost of every seed.  What still differs from mealpy:
it replaces habitats one by one within a generation (ours migrate from the old population as one
batch), does not sort its first population before ranking it, and redraws a mutated lead index
uniformly on [0, 9] then rounds it (ours draws from the set).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from statistics import median  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "worker"), str(ROOT / "schema")]

from regenlab_core.crank_slider.bbo import (  # noqa: E402
    BBO_STEP_S,
    LEAD_COLUMN,
    VARIABLES,
    design_costs,
    optimise_design,
)
from regenlab_core.crank_slider.gait_input import winter_knee_gait  # noqa: E402
from regenlab_core.crank_slider.models import ActuatorModel  # noqa: E402
from regenlab_schema import (  # noqa: E402
    DESIGN_SEARCH_SPACE,
    LEAD_SET_MM_PER_REV,
    BallscrewFriction,
    BboSettings,
    CrankSliderFixed,
)

REPEATS = 3
SEEDS = (0, 1, 2)
PEER_SEEDS = tuple(range(9))
#: our schemes beside mealpy: its own (like for like), and the app's default (Table I's reading)
OURS_BESIDE_PEER = {"mealpy_scheme": BboSettings(selection="greedy", mutation="per_variable"),
                    "table_i_reading": BboSettings()}
PEER_INSTALL = ".venv/bin/pip install -r benchmarks/requirements-peers.txt && .venv/bin/pip install --no-deps mealpy==3.0.3"


def _median_s(work: Callable[[], object], repeats: int = REPEATS) -> float:
    work()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return median(times)


def run() -> list[dict[str, object]]:
    gait = winter_knee_gait("fast", step_s=BBO_STEP_S)
    results = {}

    def full_run(name: str, seed: int) -> None:
        results[(name, seed)] = optimise_design(name, gait, BboSettings(seed=seed)).best_cost

    basic_s = median(_median_s(lambda s=seed: full_run("basic", s), repeats=1) for seed in SEEDS)
    efficiency_s = _median_s(lambda: full_run("efficiency", 0), repeats=1)
    model = ActuatorModel("basic", CrankSliderFixed(), BallscrewFriction())
    rng = np.random.default_rng(3)
    population = np.column_stack([rng.uniform(0, 500, 200), rng.uniform(0, 100, 200), rng.uniform(0.01, 0.15, 200),
                                  rng.uniform(0.05, 0.3, 200), rng.uniform(0, np.pi, 200), rng.uniform(0, np.pi, 200),
                                  rng.choice([2.0, 5.08, 6.35], 200), rng.uniform(100, 8000, 200)])
    batch_s = _median_s(lambda: design_costs(model, population, gait), repeats=5)
    loop_s = _median_s(lambda: [design_costs(model, population[i : i + 1], gait) for i in range(200)], repeats=3)
    costs = [results[("basic", s)] for s in SEEDS]
    return _peer_figures(gait) + [_dask_fan_out(model, population, gait, batch_s)] + [
        {"name": "actuator_bbo_basic_200x100", "value": basic_s, "unit": "s", "target": "<= 2 s on one core",
         "note": f"Table I BBO on the basic model, fast cadence, 2 ms grid, one core, median over seeds {SEEDS}; "
                 f"best costs {np.round(costs, 4).tolist()} C (Table IV: -0.3935 C)"},
        {"name": "actuator_bbo_efficiency_200x100", "value": efficiency_s, "unit": "s",
         "note": f"the same on the efficiency model (cost from the inversion), seed 0, best {results[('efficiency', 0)]:.4f} C"},
        {"name": "actuator_cost_batch_200", "value": 200 / batch_s, "unit": "designs/s", "peer": "one design at a time",
         "ratio": loop_s / batch_s, "note": "design_costs on 200 random Table II designs as one batch vs 200 calls"},
    ]


def _dask_fan_out(model: ActuatorModel, population: np.ndarray, gait: object, in_process_s: float) -> dict[str, object]:
    """One generation's 200 designs costed as two 100-design tasks on a 2-worker Dask cluster (gait
    and model scattered once), against the whole batch in one process: why BBO does not fan out."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        shared_gait, shared_model = client.scatter([gait, model], broadcast=True)

        def generation() -> None:
            halves = (population[:100], population[100:])
            client.gather([client.submit(design_costs, shared_model, half, shared_gait, pure=False) for half in halves])

        fan_out_s = _median_s(generation, repeats=20)
    return {"name": "actuator_bbo_generation_dask_2_workers", "value": fan_out_s * 1e3, "unit": "ms",
            "peer": "the whole batch in one process", "ratio": fan_out_s / in_process_s,
            "note": f"one generation (200 designs) over two Dask worker processes vs {in_process_s * 1e3:.2f} ms in one "
                    "process; ratio > 1: the round trip costs more than the work it spreads"}


def _mealpy_bbo(gait: object, seed: int) -> float:
    """mealpy's OriginalBBO on the basic model's cost (W18), Table I's budget; its best cost [C]."""
    from mealpy import BBO, FloatVar, IntegerVar

    model = ActuatorModel("basic", CrankSliderFixed(), BallscrewFriction())
    continuous = [v for v in VARIABLES if v != "lead_mm_per_rev"]
    leads = np.array(LEAD_SET_MM_PER_REV)

    def cost(solution: np.ndarray) -> float:
        row = np.insert(np.asarray(solution[:-1], dtype=np.float64), LEAD_COLUMN, leads[int(round(solution[-1]))])
        return float(design_costs(model, row[None, :], gait)[0])  # type: ignore[arg-type]

    bounds = [FloatVar(lb=[DESIGN_SEARCH_SPACE[v][0] for v in continuous], ub=[DESIGN_SEARCH_SPACE[v][1] for v in continuous]),
              IntegerVar(lb=0, ub=leads.size - 1)]
    settings = BboSettings()
    optimiser = BBO.OriginalBBO(epoch=settings.generations, pop_size=settings.population,
                                p_m=settings.mutation_probability, n_elites=settings.elites)
    best = optimiser.solve({"obj_func": cost, "bounds": bounds, "minmax": "min", "log_to": None}, seed=seed)
    return float(best.target.fitness)


def _timed(work: Callable[[], float]) -> tuple[float, float]:
    """(seconds, the work's final cost)."""
    start = time.perf_counter()
    cost = work()
    return time.perf_counter() - start, cost


def _peer_figures(gait: object) -> list[dict[str, object]]:
    """mealpy's BBO beside ours with its schemes and with Table I's reading, interleaved over PEER_SEEDS;
    or nothing, with the reason printed."""
    try:
        import mealpy  # noqa: F401
    except ImportError as error:
        print(f"actuator: mealpy peer skipped ({error}); install it with: {PEER_INSTALL}")
        return []
    runs: dict[str, list[tuple[float, float]]] = {name: [] for name in (*OURS_BESIDE_PEER, "mealpy")}

    def ours(name: str, seed: int) -> float:
        settings = OURS_BESIDE_PEER[name].model_copy(update={"seed": seed})
        return optimise_design("basic", gait, settings).best_cost  # type: ignore[arg-type]

    ours("mealpy_scheme", 0)  # the compiled kernel warmed before the first timing
    for seed in PEER_SEEDS:
        runs["mealpy_scheme"].append(_timed(lambda: ours("mealpy_scheme", seed)))
        runs["mealpy"].append(_timed(lambda: _mealpy_bbo(gait, seed)))
        runs["table_i_reading"].append(_timed(lambda: ours("table_i_reading", seed)))
        print(f"actuator: seed {seed}: final cost [C] ours (mealpy's schemes) {runs['mealpy_scheme'][-1][1]:.4f}, "
              f"mealpy {runs['mealpy'][-1][1]:.4f}, ours (Table I's reading) {runs['table_i_reading'][-1][1]:.4f}")
    peer_s = median(t for t, _ in runs["mealpy"])
    peer_costs = [c for _, c in runs["mealpy"]]
    figures = []
    for name, settings in OURS_BESIDE_PEER.items():
        ours_s = median(t for t, _ in runs[name])
        costs = [c for _, c in runs[name]]
        better_or_equal = sum(c <= p for c, p in zip(costs, peer_costs, strict=True))
        figures.append({
            "name": f"actuator_bbo_basic_200x100_{name}_vs_mealpy", "value": ours_s, "unit": "s",
            "peer": "mealpy 3.0.3 OriginalBBO", "ratio": peer_s / ours_s, "target": ">= 20x, equal or better cost",
            "note": f"selection {settings.selection}, mutation {settings.mutation}; medians over seeds "
                    f"{list(PEER_SEEDS)}: mealpy {peer_s:.2f} s; final cost ours {median(costs):.4f} C, mealpy "
                    f"{median(peer_costs):.4f} C; ours equal or better on {better_or_equal} of {len(costs)} seeds; "
                    f"per seed ours {np.round(costs, 4).tolist()} C, mealpy {np.round(peer_costs, 4).tolist()} C"})
    return figures


if __name__ == "__main__":
    for figure in run():
        print(figure)
