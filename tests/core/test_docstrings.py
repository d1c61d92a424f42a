"""Meta-tests: public core functions are documented, and physics functions cite their equation."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import regenlab_core

#: Modules of the core that implement the physics of the dissertation or the crank-slider paper:
#: every public function names the equation, table, figure or section it implements or serves.
PHYSICS_MODULES = (
    "regenlab_core.knee_physics",
    "regenlab_core.actuator",
    "regenlab_core.analysis",
    "regenlab_core.energy",
    "regenlab_core.predict",
    "regenlab_core.simulate",
    "regenlab_core.simulate.inputs",
    "regenlab_core.simulate.kernel",
    "regenlab_core.simulate.results",
    "regenlab_core.simulate.swing",
    "regenlab_core.pwm.knee_drive",
    "regenlab_core.control",
    "regenlab_core.drive",
    "regenlab_core.gait",
    "regenlab_core.identify",
    "regenlab_core.leg",
    "regenlab_core.leg_scene",
    "regenlab_core.strides",
    "regenlab_core.synthetic",
    "regenlab_core.pwm",
    "regenlab_core.pwm.averaged",
    "regenlab_core.pwm.damping_emulation",
    "regenlab_core.pwm.emulation_linear",
    "regenlab_core.pwm.emulation_sim",
    "regenlab_core.pwm.emulation_summary",
    "regenlab_core.pwm.feedback",
    "regenlab_core.pwm.inversion",
    "regenlab_core.pwm.lookup",
    "regenlab_core.pwm.metrics",
    "regenlab_core.pwm.surfaces",
    "regenlab_core.pwm.switching",
    "regenlab_core.optimal",
    "regenlab_core.optimal.servo",
    "regenlab_core.optimal.swing",
    "regenlab_core.optimal.suggest",
    "regenlab_core.optimal.suggestion",
    "regenlab_core.crank_slider",
    "regenlab_core.crank_slider.kinematics",
    "regenlab_core.crank_slider.gait_input",
    "regenlab_core.crank_slider.models",
    "regenlab_core.crank_slider.inversion",
    "regenlab_core.crank_slider.simulation",
    "regenlab_core.crank_slider.design",
    "regenlab_core.crank_slider.bbo",
    "regenlab_core.crank_slider.cost_kernel",
    "regenlab_core.crank_slider.explorer",
    "regenlab_core.crank_slider.scene",
)
#: Modules of the core without physics, and why (a package stands for its modules too).
NOT_PHYSICS = {
    "regenlab_core._compiled_cache": "where the compiled kernels are cached, keyed by the sources' fingerprint",
    "regenlab_core.cli": "the command line: arguments in, what other modules compute out",
    "regenlab_core.errors": "exception types",
    "regenlab_core.jsonable": "non-finite floats as null, for JSON and the database",
    "regenlab_core.fidelity": "the dissertation's published figures set beside what the other modules compute "
                              "(no equation of its own; each figure names its section, figure or table)",
    "regenlab_core.fidelity_sources": "the appendices' and the crank-slider paper's published figures set beside "
                                      "what optimal and crank_slider compute (equations cited there)",
    "regenlab_core.logio": "reading and writing logs (MCAP, CSV) in the log contract",
    "regenlab_core.model_files": "parameter sets read from JSON files",
    "regenlab_core.pwm.cli": "the `drive` commands: arguments in, what the pwm modules compute out",
    "regenlab_core.crank_slider.cli": "the `actuator` commands: arguments in, what the crank_slider modules compute out",
    "regenlab_core.optimal.cli": "the `optimal` commands: arguments in, what the optimal modules compute out",
    "regenlab_core.reference_gait": "Winter's published gait data as a Fourier fit (tools/fit_reference_gait.py), "
                                    "no equation of either source",
    "regenlab_core.report": "text tables of analysis and simulation results",
    "regenlab_core.samples": "the container of a trial's samples",
    "regenlab_core.average_stride": "strides resampled to a normalised time base and their spread (Fig 5.8's method, "
                                    "no equation)",
    "regenlab_core.comparison": "two groups of stride records compared field by field (section 5.4's protocol)",
    "regenlab_core.stats": "textbook statistics (mean, SD, t-interval, Welch's test, least squares)",
    "regenlab_core.stride_groups": "which strides form a group: controller label, discard after a switch, flags",
    "regenlab_core.summary": "counts, means and spreads of stride records by controller and walking-speed bin",
}
CITATION = re.compile(r"\((?:\d\.\d+|W\d+)\)|Table \d|Figs? \d|section \d|transmission \(5\.2\)")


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


def _not_physics(module_name: str) -> bool:
    return any(module_name == name or module_name.startswith(name + ".") for name in NOT_PHYSICS)


def test_the_lists_name_core_modules_and_do_not_overlap() -> None:
    modules = set(_core_modules())
    assert set(PHYSICS_MODULES) <= modules and set(NOT_PHYSICS) <= modules
    assert len(set(PHYSICS_MODULES)) == len(PHYSICS_MODULES)
    assert not [name for name in PHYSICS_MODULES if _not_physics(name)]
    assert all(reason for reason in NOT_PHYSICS.values())


def test_every_core_module_is_physics_or_named_as_not() -> None:
    """A new module of the core is covered by the citation test unless it is named, with a reason."""
    unlisted = [name for name in _core_modules() if name not in PHYSICS_MODULES and not _not_physics(name)]
    assert not unlisted, f"core modules in neither list: {unlisted}"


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
