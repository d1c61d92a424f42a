"""`regenlab compare` as a real process on generated logs: its JSON is the core's comparison of
the logs' analyses, its table lists the differences, and bad input exits 2 naming the problem."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from regenlab_core.analysis import analyze
from regenlab_core.average_stride import StrideSignals
from regenlab_core.comparison import compare, compared_fields
from regenlab_core.logio import read_trial
from regenlab_core.stride_groups import GroupSpec, TrialStrides
from regenlab_schema.comparison import ComparisonRecord


def regenlab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "regenlab_core.cli", *args], capture_output=True, text=True,
                          timeout=300, check=False)


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("compare")
    made = []
    for name, speeds, seed in (("slow.mcap", "0.8,1.0", "21"), ("fast.mcap", "1.2", "22")):
        out = folder / name
        done = regenlab("generate-trial", "--out", str(out), "--speeds", speeds, "--strides", "30", "--switch-every",
                        "10", "--seed", seed)
        assert done.returncode == 0, done.stderr
        made.append(out)
    return made


def _in_process(paths: list[Path], a: str, b: str) -> dict:
    trials = []
    for path in paths:
        samples = read_trial(path, name=str(path))
        numeric = {name: values for name, values in samples.signals.items() if values.dtype != object}
        trials.append(TrialStrides(str(path), path.name, [stride.to_dict() for stride in analyze(samples).strides],
                                   StrideSignals({"t_s": samples.t_s, **numeric}, samples.device.drive)))
    return compare(GroupSpec(tuple(trials), a), GroupSpec(tuple(trials), b))


def test_compare_json_is_the_cores_comparison_of_the_logs(logs: list[Path]) -> None:
    done = regenlab("compare", *map(str, logs), "--a", "baseline", "--b", "optimized_stance_swing", "--json")
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert ComparisonRecord.model_validate(printed, strict=True).model_dump() == printed
    assert printed == json.loads(json.dumps(_in_process(logs, "baseline", "optimized_stance_swing")))
    a, b = printed["groups"]["a"], printed["groups"]["b"]
    assert [trial["name"] for trial in a["definition"]["trials"]] == ["slow.mcap", "fast.mcap"]
    # slow (2 × 30 strides, switches every 10): baseline 0-9 and 30-39, the second after a switch; fast: 0-9
    assert (a["n_selected"], a["n_discarded_after_switch"], a["n"]) == (30, 3, 27)
    # optimized_stance_swing: slow 20-29 and 50-59, fast 20-29, each after a switch
    assert (b["n_selected"], b["n_discarded_after_switch"], b["n"]) == (30, 9, 21)
    electrical = next(row for row in printed["differences"] if row["field"] == "electrical_j")
    assert electrical["speed_bin_m_s"] is None and electrical["mean_diff"] < 0 and electrical["welch_p"] < 0.05


def test_compare_table_names_the_groups_and_every_field(logs: list[Path]) -> None:
    done = regenlab("compare", *map(str, logs), "--a", "baseline", "--b", "optimized_swing", "--discard-after-switch",
                    "0", "--speed-bin", "0.2")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("group a: baseline in slow.mcap, fast.mcap: 30 strides compared of 30 ")
    assert "discard after switch: 0 strides; speed bins 0.2 m/s wide" in lines[2]
    rows = [line for line in lines if line.strip().startswith("all ")]
    assert [row.split()[1] for row in rows] == list(compared_fields())


@pytest.mark.parametrize(("args", "message"), [
    (["--a", "baseline", "--b", "fast_swing"], "b.controller: no stride of these trials has the controller "
                                               "'fast_swing'"),
    (["--a", "baseline", "--b", "optimized_swing", "--speed-bin", "0"], "speed_bin_m_s: 0.0 is outside the "
                                                                         "allowed range"),
    (["--a", "baseline", "--b", "optimized_swing", "--discard-after-switch", "-2"], "discard_after_switch"),
])
def test_bad_input_exits_2_naming_it(logs: list[Path], args: list[str], message: str) -> None:
    done = regenlab("compare", str(logs[0]), *args)
    assert done.returncode == 2 and message in done.stderr, done.stderr


def test_a_log_given_twice_is_refused(logs: list[Path]) -> None:
    done = regenlab("compare", str(logs[0]), str(logs[0]), "--a", "baseline", "--b", "optimized_swing")
    assert done.returncode == 2 and "logs: listed twice" in done.stderr
