"""`regenlab actuator evaluate|optimize`: the JSON contract of issue item 7, infeasible designs
(feasible: false with the reason, exit 0), input errors naming the option (exit 2), one real process."""

from __future__ import annotations

import subprocess
import sys

import orjson
import pytest

from regenlab_core.cli import EXIT_INPUT_ERROR, main
from regenlab_schema import DESIGN_SEARCH_SPACE, LEAD_SET_MM_PER_REV

TABLE_IV = ["--capacitance-f", "221.54", "--spring-nm-rad", "47.64", "--a-m", "0.055", "--d-m", "0.25",
            "--gamma-rad", "1.32", "--phi-l-rad", "1.17", "--lead-mm", "5.08", "--charge0-c", "6726"]
CONTRACT = {"feasible", "delta_charge_c", "delta_energy_j", "human_energy_j", "rms_tracking_rad",
            "peak_axial_force_n", "u_max"}


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main(list(argv)) == 0
    return orjson.loads(capsys.readouterr().out)


def _with(option: str, value: str) -> list[str]:
    argv = list(TABLE_IV)
    argv[argv.index(option) + 1] = value
    return argv


def test_evaluate_json_contract_on_table_iv(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, "actuator", "evaluate", "--model", "basic", *TABLE_IV, "--json")
    assert CONTRACT <= set(out)
    assert out["feasible"] is True and out["body_mass_kg"] == 75.0 and out["cadence"] == "fast"
    assert out["delta_charge_c"] == pytest.approx(0.3932, rel=0.05)
    assert out["delta_energy_j"] == pytest.approx(11.94, rel=0.05)
    assert out["rms_tracking_rad"] < 1e-4 and 0 < out["u_max"] <= 1
    energy = out["energy_j"]
    assert energy["human_j"] == pytest.approx(out["human_energy_j"])
    assert abs(energy["balance_residual_j"]) < 1e-4 * out["human_energy_j"]


def test_evaluate_body_mass_and_cadence_change_the_input(capsys: pytest.CaptureFixture[str]) -> None:
    heavy = _json(capsys, "actuator", "evaluate", "--model", "basic", *TABLE_IV, "--body-mass-kg", "90", "--json")
    default = _json(capsys, "actuator", "evaluate", "--model", "basic", *TABLE_IV, "--json")
    # the human input is ∫M_k ϕ̇_k with M_k = mass × Winter's moment: proportional to the mass
    assert heavy["human_energy_j"] == pytest.approx(default["human_energy_j"] * 90 / 75, rel=1e-9)
    slow = _json(capsys, "actuator", "evaluate", "--model", "basic", *TABLE_IV, "--cadence", "slow", "--json")
    assert slow["human_energy_j"] < 0.6 * default["human_energy_j"]  # Winter: the knee absorbs less when slow


def test_coulomb_evaluation_reports_its_preload(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, "actuator", "evaluate", "--model", "coulomb", *TABLE_IV, "--preload-n", "142.1", "--json")
    basic = _json(capsys, "actuator", "evaluate", "--model", "basic", *TABLE_IV, "--json")
    assert out["preload_n"] == 142.1 and out["energy_j"]["friction_j"] > 1.0
    assert out["delta_energy_j"] < basic["delta_energy_j"] - out["energy_j"]["friction_j"] + 0.5


@pytest.mark.parametrize(("option", "value", "reason"), [
    ("--charge0-c", "100", "|u| exceeds 1"),
    ("--phi-l-rad", "2.84", "dead centre"),
])
def test_infeasible_design_prints_feasible_false_and_why(capsys, option, value, reason) -> None:
    out = _json(capsys, "actuator", "evaluate", "--model", "basic", *_with(option, value), "--json")
    assert out["feasible"] is False and reason in out["reason"]
    assert out["delta_charge_c"] is None


@pytest.mark.parametrize(("argv", "named"), [
    (_with("--a-m", "-1"), "--a-m"),
    (_with("--capacitance-f", "0"), "--capacitance-f"),
    ([*TABLE_IV, "--body-mass-kg", "5"], "--body-mass-kg"),
    ([*TABLE_IV, "--preload-n", "-3"], "--preload-n"),
])
def test_bad_values_are_input_errors_naming_the_option(capsys, argv, named) -> None:
    assert main(["actuator", "evaluate", "--model", "basic", *argv]) == EXIT_INPUT_ERROR
    assert named in capsys.readouterr().err


def test_optimize_json_reports_best_design_and_history(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, "actuator", "optimize", "--model", "basic", "--population", "40", "--generations", "10",
                "--seed", "4", "--json")
    history = out["cost_history_c"]
    assert len(history) == 11 and all(b <= a for a, b in zip(history, history[1:], strict=False))  # elitism: never worse
    best = out["best_design"]
    for name, (low, high) in DESIGN_SEARCH_SPACE.items():
        assert low <= best[name] <= high
    assert best["lead_mm_per_rev"] in LEAD_SET_MM_PER_REV
    assert out["evaluation"]["feasible"] is True
    assert out["evaluation"]["delta_charge_c"] == pytest.approx(-out["best_cost_c"], rel=1e-3)
    assert main(["actuator", "optimize", "--model", "basic", "--population", "2"]) == EXIT_INPUT_ERROR
    assert "--population" in capsys.readouterr().err


def test_optimize_takes_the_selection_and_mutation_schemes(capsys: pytest.CaptureFixture[str]) -> None:
    from regenlab_core.crank_slider.bbo import BBO_STEP_S, optimise_design
    from regenlab_core.crank_slider.gait_input import winter_knee_gait
    from regenlab_schema import BboSettings

    out = _json(capsys, "actuator", "optimize", "--model", "basic", "--population", "30", "--generations", "6",
                "--seed", "4", "--selection", "greedy", "--mutation", "per_variable", "--mutation-probability", "0.05",
                "--json")
    settings = BboSettings(population=30, generations=6, seed=4, selection="greedy", mutation="per_variable",
                           mutation_probability=0.05)
    assert out["settings"] == settings.model_dump()
    expected = optimise_design("basic", winter_knee_gait("fast", step_s=BBO_STEP_S), settings)
    assert out["cost_history_c"] == expected.cost_history.tolist()
    assert main(["actuator", "optimize", "--model", "basic", "--mutation-probability", "1.5"]) == EXIT_INPUT_ERROR
    assert "--mutation-probability" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:
        main(["actuator", "optimize", "--model", "basic", "--selection", "elitist"])
    assert refused.value.code == EXIT_INPUT_ERROR and "--selection" in capsys.readouterr().err


def test_evaluate_runs_as_a_process() -> None:
    done = subprocess.run([sys.executable, "-m", "regenlab_core.cli", "actuator", "evaluate", "--model", "efficiency",
                           *TABLE_IV, "--json"], capture_output=True, check=True, timeout=120)
    out = orjson.loads(done.stdout)
    assert CONTRACT <= set(out) and out["feasible"] is True
