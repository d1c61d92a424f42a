"""Meta-tests: public core functions are documented, and physics functions cite their equation."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import regenlab_core

PHYSICS_MODULES = (
    "regenlab_core.knee_physics",
    "regenlab_core.drive",
    "regenlab_core.leg",
    "regenlab_core.control",
    "regenlab_core.pwm.averaged",
    "regenlab_core.pwm.damping_emulation",
    "regenlab_core.pwm.emulation_linear",
    "regenlab_core.pwm.emulation_sim",
    "regenlab_core.pwm.inversion",
    "regenlab_core.pwm.metrics",
    "regenlab_core.pwm.switching",
)
CITATION = re.compile(r"\((?:\d\.\d+|W\d+)\)|Table \d|section \d|transmission \(5\.2\)")


def _public_functions(module_name: str):
    """Public functions defined in the module, compiled (numba) ones by their Python source."""
    module = importlib.import_module(module_name)
    for name, value in vars(module).items():
        value = getattr(value, "py_func", value)
        if name.startswith("_") or not inspect.isfunction(value) or value.__module__ != module_name:
            continue
        yield name, value


def _core_modules() -> list[str]:
    return [info.name for info in pkgutil.walk_packages(regenlab_core.__path__, "regenlab_core.")]


@pytest.mark.parametrize("module_name", _core_modules())
def test_every_public_function_has_a_docstring(module_name: str) -> None:
    missing = [name for name, function in _public_functions(module_name) if not inspect.getdoc(function)]
    assert not missing, f"{module_name}: undocumented public functions {missing}"


@pytest.mark.parametrize("module_name", PHYSICS_MODULES)
def test_physics_functions_cite_their_source(module_name: str) -> None:
    uncited = [
        name
        for name, function in _public_functions(module_name)
        if not CITATION.search(inspect.getdoc(function) or "")
    ]
    assert not uncited, f"{module_name}: functions without an equation/table/section citation {uncited}"
