"""Run every RegenLab benchmark and print one line per figure.

    .venv/bin/python benchmarks/run.py            # print
    .venv/bin/python benchmarks/run.py --record   # also append a dated table to benchmarks/RESULTS.md

Each bench_*.py module exposes `run() -> list[dict]` with keys name, value, unit and,
where a peer exists, peer and ratio (ours / peer, or peer / ours when noted in the name).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import os
import platform
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
MODULES = ("bench_read", "bench_analyze", "bench_simulate", "bench_service", "bench_pwm", "bench_compare", "bench_predict",
           "bench_optimal", "bench_actuator", "bench_viewer")


def _row(figure: dict) -> str:
    ratio = f"{figure['ratio']:.2f}× vs {figure['peer']}" if figure.get("ratio") is not None else ""
    return f"| {figure['name']} | {figure['value']:.4g} {figure['unit']} | {ratio} | {figure.get('target', '')} |"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--record", action="store_true", help="append results to benchmarks/RESULTS.md")
    parser.add_argument("--only", help="comma-separated module names (default: all)")
    args = parser.parse_args()
    sys.path.insert(0, str(HERE))
    names = args.only.split(",") if args.only else MODULES
    rows = []
    for name in names:
        module = importlib.import_module(name)
        for figure in module.run():
            line = _row(figure)
            print(line, flush=True)
            rows.append(line)
    if args.record:
        stamp = dt.date.today().isoformat()
        header = (
            f"\n## {stamp} — {platform.python_implementation()} {platform.python_version()}, "
            f"{os.cpu_count()} cores, medians\n\n| figure | median | ratio to peer | target |\n|---|---|---|---|\n"
        )
        with open(HERE / "RESULTS.md", "a", encoding="utf-8") as results:
            results.write(header + "\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
