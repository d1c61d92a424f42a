"""The frontend's own unit tests (vitest, pure helpers), run as part of the one test command."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_vitest_suite_passes(frontend_dist: Path) -> None:
    result = subprocess.run([str(ROOT / "frontend" / "node_modules" / ".bin" / "vitest"), "run"],
                            cwd=ROOT / "frontend", capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert " passed" in result.stdout


def test_typescript_compiles(frontend_dist: Path) -> None:
    result = subprocess.run([str(ROOT / "frontend" / "node_modules" / ".bin" / "tsc"), "--noEmit", "-p", "."],
                            cwd=ROOT / "frontend", capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-4000:]
