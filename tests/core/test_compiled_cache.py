"""Compiled kernels are cached per version of the sources, so an edit never runs stale code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from regenlab_core._compiled_cache import sources_fingerprint


def test_fingerprint_changes_when_any_source_file_changes(tmp_path: Path) -> None:
    (tmp_path / "pwm").mkdir()
    kernel = tmp_path / "pwm" / "averaged.py"
    kernel.write_text("x = 1\n")
    (tmp_path / "simulate.py").write_text("y = 2\n")
    before = sources_fingerprint(tmp_path)
    assert sources_fingerprint(tmp_path) == before
    kernel.write_text("x = 10\n")
    assert sources_fingerprint(tmp_path) != before


def test_numba_cache_folder_is_named_after_the_fingerprint(tmp_path: Path) -> None:
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    program = "import regenlab_core, numba.core.config as c, os; print(os.environ['NUMBA_CACHE_DIR']); print(c.CACHE_DIR)"
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, check=True, env=env)
    from_env, from_numba = done.stdout.split()
    assert from_env == from_numba == str(tmp_path / "regenlab" / "numba" / sources_fingerprint())


def test_an_explicit_cache_dir_is_respected(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "mine")}
    program = "import regenlab_core, os; print(os.environ['NUMBA_CACHE_DIR'])"
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, check=True, env=env)
    assert done.stdout.strip() == str(tmp_path / "mine")
