"""Print the identification's accuracy and 95 % interval coverage over seeded synthetic trials (README).

Usage:  python tools/identification_coverage.py [SEEDS] [FRAME]   (default: 30 lead_screw)

Each seed draws a device as tests/core/test_identify.py does (friction within ±50 % of Table 5.2;
in the lead-screw frame also m, I and l within ±50 % of the default leg, I ≥ m·l²), generates
20 strides at 0.9 and 1.1 m/s with the generator's sensor noise, and identifies b, τ_C and β from a
log whose device record holds Table 5.2's friction.  Per parameter: how often the interval covers
the truth, how often the estimate is within 10 %, and the error in half-widths of the interval
(z: mean near 0 means no bias; a standard deviation near 1/1.96 = 0.51 means honest intervals).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "worker"), str(REPO / "schema"), str(REPO / "tests" / "core")]

from regenlab_core.identify import FRICTION_FIELDS, identify  # noqa: E402
from regenlab_core.synthetic import generate_trial  # noqa: E402
from test_identify import SPEC, _drawn_device, _nominal  # noqa: E402


def main(seeds: int, frame: str) -> None:
    z = {name: [] for name in FRICTION_FIELDS}
    error = {name: [] for name in FRICTION_FIELDS}
    for seed in range(seeds):
        print(f"\ridentifying ({frame}) {seed + 1}/{seeds}", end="", file=sys.stderr, flush=True)
        truth = _drawn_device(seed, frame)
        trial = generate_trial(dataclasses.replace(SPEC, seed=seed), device=truth)
        result = identify(dataclasses.replace(trial.samples, device=_nominal(truth)))
        for name in FRICTION_FIELDS:
            true_value = getattr(truth.drive, name)
            lo, hi = result.fit.ci95[name]
            z[name].append((result.fit.values[name] - true_value) / (0.5 * (hi - lo)))
            error[name].append(result.fit.values[name] / true_value - 1.0)
    print(file=sys.stderr)
    print(f"{seeds} seeds, friction frame {frame}")
    print(f"{'parameter':40s} {'covered':>8s} {'within 10%':>10s} {'mean z':>7s} {'sd z':>5s} {'mean error':>10s}")
    for name in FRICTION_FIELDS:
        zs, errors = np.array(z[name]), np.array(error[name])
        covered, within = int(np.sum(np.abs(zs) <= 1.0)), int(np.sum(np.abs(errors) <= 0.1))
        print(f"{name:40s} {covered:>4d}/{seeds:<3d} {within:>6d}/{seeds:<3d} "
              f"{zs.mean():+7.2f} {zs.std(ddof=1):5.2f} {100 * errors.mean():+9.2f}%")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30, sys.argv[2] if len(sys.argv) > 2 else "lead_screw")
