"""`regenlab optimal servo`: the documented JSON, equal to the core's solution, and errors that
name the option."""

from __future__ import annotations

import subprocess
import sys

import orjson

from regenlab_core.optimal.servo import solve_servo
from regenlab_schema.optimal import ServoProblem, ServoSolution

ARGS = ["--inertia", "2e-4", "--friction", "1e-4", "--torque-constant", "0.0105", "--resistance", "0.61",
        "--horizon", "0.5", "--velocity0", "300"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "regenlab_core.cli", "optimal", "servo", *args],
                          capture_output=True, text=True, timeout=120)


def test_the_json_is_the_cores_solution_with_the_issues_fields() -> None:
    done = _run(*ARGS, "--torque", "0.01", "--points", "41", "--json")
    assert done.returncode == 0, done.stderr
    printed = orjson.loads(done.stdout)
    problem = ServoProblem(inertia_kg_m2=2e-4, friction_nms_rad=1e-4, torque_constant_nm_per_a=0.0105,
                           resistance_ohm=0.61, horizon_s=0.5, velocity0_rad_s=300.0, torque_nm=0.01, points=41)
    assert printed == orjson.loads(orjson.dumps(solve_servo(problem)))
    assert {"t_s", "damping_nms_rad", "b_mpt", "b_eff", "energy_j", "eigenvalues"} <= set(printed)
    assert len(printed["t_s"]) == 41 and printed["energy_j"] < 0  # regenerated
    ServoSolution.model_validate(printed)


def test_the_text_says_the_behaviours_and_the_energy() -> None:
    done = _run(*ARGS)
    assert done.returncode == 0, done.stderr
    assert "B_MPT = 9.03689e-05" in done.stdout and "E = -1.3257" in done.stdout


def test_a_value_out_of_range_names_its_option() -> None:
    done = _run(*[("-2" if arg == "0.5" else arg) for arg in ARGS])
    assert done.returncode == 2
    assert "--horizon: -2.0 is outside the allowed range [0.001, 60] s" in done.stderr


def test_optimal_swing_prints_the_cores_solution() -> None:
    from regenlab_core.optimal.swing import reference_phase, solve_swing_phase

    done = subprocess.run([sys.executable, "-m", "regenlab_core.cli", "optimal", "swing", "--speed", "1.2", "--phase",
                           "swing_extension", "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    printed = orjson.loads(done.stdout)
    expected = solve_swing_phase(reference_phase(1.2, "swing_extension")).to_dict()
    assert printed == orjson.loads(orjson.dumps(expected))
    assert printed["boundary_error"] <= 1e-4 and printed["energy_j"] < 0


def test_suggest_prints_the_record_a_suggestion_job_keeps() -> None:
    """`regenlab suggest` and the service's `suggest` job are one suggestion: the fit within the
    clinical ranges, with the values the unconstrained fit put outside named."""
    from regenlab_core.optimal.suggestion import reference_cases, suggestion_record
    from regenlab_schema import ControllerParams, DeviceProfile
    from regenlab_schema.suggestion import SuggestionRecord

    def suggest(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "regenlab_core.cli", "suggest", "--speeds", "1.0", *args],
                              capture_output=True, text=True, timeout=300)

    done = suggest("--json")
    assert done.returncode == 0, done.stderr
    printed = orjson.loads(done.stdout)
    SuggestionRecord.model_validate(printed)
    expected = suggestion_record(reference_cases([1.0]), DeviceProfile(), ControllerParams())
    assert printed["parameters"] == orjson.loads(orjson.dumps(expected["parameters"]))
    assert {item["name"] for item in printed["constrained"]} == {item["name"] for item in expected["constrained"]}
    text = suggest()
    assert text.returncode == 0, text.stderr
    assert "outside its clinical range" in text.stdout and "1.00" in text.stdout
