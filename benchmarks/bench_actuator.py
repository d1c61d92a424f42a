"""Crank-slider actuator design (the crank-slider paper): a full BBO run of Table I (200 × 100)
on the basic model, one core, and the batch cost evaluation against evaluating the same
population one design at a time.

Run: python benchmarks/bench_actuator.py  (one line per figure; `run()` returns them as dicts with
the keys of benchmarks/run.py).  Target (issue 13): a full basic-model BBO run <= 2 s on one core.
The issue's peer, mealpy's BBO, is not run: mealpy 3.0.3 (PyPI) requires numpy <= 1.26.0 and
RegenLab requires numpy >= 2.0, so it cannot be installed beside RegenLab.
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

from regenlab_core.crank_slider.bbo import BBO_STEP_S, design_costs, optimise_design  # noqa: E402
from regenlab_core.crank_slider.gait_input import winter_knee_gait  # noqa: E402
from regenlab_core.crank_slider.models import ActuatorModel  # noqa: E402
from regenlab_schema import BallscrewFriction, BboSettings, CrankSliderFixed  # noqa: E402

REPEATS = 3
SEEDS = (0, 1, 2)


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
    return [
        {"name": "actuator_bbo_basic_200x100", "value": basic_s, "unit": "s", "target": "<= 2 s on one core",
         "note": f"Table I BBO on the basic model, fast cadence, 2 ms grid, one core, median over seeds {SEEDS}; "
                 f"best costs {np.round(costs, 4).tolist()} C (Table IV: -0.3935 C)"},
        {"name": "actuator_bbo_efficiency_200x100", "value": efficiency_s, "unit": "s",
         "note": f"the same on the efficiency model (cost from the inversion), seed 0, best {results[('efficiency', 0)]:.4f} C"},
        {"name": "actuator_cost_batch_200", "value": 200 / batch_s, "unit": "designs/s", "peer": "one design at a time",
         "ratio": loop_s / batch_s, "note": "design_costs on 200 random Table II designs as one batch vs 200 calls"},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
