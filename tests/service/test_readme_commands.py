"""The README's commands, run as a user runs them: the installed `regenlab` script in a shell-free
subprocess, judged by exit status and output.

The command-line block is read from the README itself, so a command added there is run here;
the service commands (admin, serve, worker) are named in prose and run explicitly.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
from pathlib import Path

import pytest

from regenlab_api.admin import DEMO_EMAIL, DEMO_PASSWORD, DEMO_TRIALS
from regenlab_api.config import Settings
from regenlab_schema import DeviceProfile
from serve_support import REGENLAB, running_service, service_env

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PROMPT = ".venv/bin/regenlab "


def readme_commands() -> list[list[str]]:
    """Every `.venv/bin/regenlab ...` line of the README's code blocks, comments removed."""
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    lines = [line.split("  #", 1)[0].strip() for block in blocks for line in block.splitlines()]
    return [shlex.split(line.removeprefix(PROMPT)) for line in lines if line.startswith(PROMPT)]


def run(args: list[str], cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([REGENLAB, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def _exit_status_promised(args: list[str], done: subprocess.CompletedProcess[str]) -> bool:
    """0, except `fidelity`, which exits 1 when a figure is outside its tolerance (checked against
    its report in `_check_output`)."""
    return done.returncode in ((0, 1) if args[0] == "fidelity" else (0,))


def _check_output(args: list[str], done: subprocess.CompletedProcess[str], cwd: Path) -> None:
    """What each kind of command promises in the README."""
    command = args[:2] if args[0] == "drive" else args[:1]
    if "--json" in args:
        report = json.loads(done.stdout)
        expected = {("analyze",): {"strides", "summary", "warnings"}, ("simulate",): {"simulations"},
                    ("drive", "damping"): {"damping_nms_rad", "regime", "avg_current_a", "regenerated_power_w"},
                    ("drive", "invert"): {"u", "achievable", "iterations"},
                    ("compare",): {"groups", "differences", "average_strides"},
                    ("predict",): {"strides", "summary", "warnings"},
                    ("fidelity",): {"figures", "passed", "failed", "profile", "params"},
                    ("identify",): {"drive", "ci95", "r2", "rms_residual_nm", "strides_used"}}[tuple(command)]
        assert expected <= set(report), (args, sorted(report))
        if command == ["fidelity"]:
            assert done.returncode == (0 if report["passed"] else 1), (done.returncode, report["failed"])
            assert report["failed"] == [figure["id"] for figure in report["figures"] if not figure["ok"]]
    elif command == ["generate-trial"]:
        out = cwd / args[args.index("--out") + 1]
        assert out.is_file() and out.with_name(out.stem + ".truth.json").is_file()
        assert "full strides" in done.stdout
    elif command == ["drive", "table"]:
        assert (cwd / args[args.index("--out") + 1]).read_text().count("{") > 10
    else:
        assert done.stdout.strip(), args


def test_the_readme_lists_the_command_line_it_promises() -> None:
    names = {tuple(args[:2]) if args[0] == "drive" else (args[0],) for args in readme_commands()}
    assert {("generate-trial",), ("analyze",), ("simulate",), ("drive", "damping"), ("drive", "invert"),
            ("drive", "table"), ("compare",), ("fidelity",), ("predict",), ("identify",)} <= names


def test_every_readme_command_line_runs(tmp_path: Path) -> None:
    # What the README's lines assume is at hand besides what earlier lines make.
    (tmp_path / "device.json").write_text(DeviceProfile().model_dump_json())
    (tmp_path / "gamma1.json").write_text('{"flexion_gamma1_nms_rad_per_m_s": 1.17}')
    made_csv = run(["generate-trial", "--out", "trial.csv", "--speeds", "1.0", "--strides", "3", "--seed", "2"],
                   tmp_path)
    assert made_csv.returncode == 0, made_csv.stderr
    commands = readme_commands()
    assert len(commands) >= 9
    for args in commands:
        done = run(args, tmp_path)
        assert _exit_status_promised(args, done), (args, done.returncode, done.stderr)
        assert "Traceback" not in done.stderr, (args, done.stderr)
        _check_output(args, done, tmp_path)


def test_admin_create_user_creates_once_and_says_so(settings: Settings, tmp_path: Path) -> None:
    env = service_env(settings)
    args = ["admin", "create-user", "--email", "Ana@Clinic.example", "--password", "a long password",
            "--clinic", "  Ana's Clinic ", "--role", "clinician"]
    first = run(args, tmp_path, env)
    assert first.returncode == 0, first.stderr
    assert first.stdout.strip() == "created clinician ana@clinic.example in new clinic \"Ana's Clinic\""
    again = run(args, tmp_path, env)
    assert again.returncode == 2 and again.stdout == ""
    assert again.stderr.strip() == "regenlab admin create-user: error: a user with email 'ana@clinic.example' " \
                                   "already exists"
    short = run([*args[:4], "--password", "short", *args[6:]], tmp_path, env)
    assert short.returncode == 2 and "at least 8 characters" in short.stderr and "Traceback" not in short.stderr
    unknown = run([*args[:-1], "owner"], tmp_path, env)
    assert unknown.returncode == 2 and "invalid choice: 'owner'" in unknown.stderr


def test_admin_seed_demo_is_idempotent(settings: Settings, tmp_path: Path) -> None:
    env = service_env(settings)
    outputs = [run(["admin", "seed-demo"], tmp_path, env) for _ in range(2)]
    for done in outputs:
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(f"demo clinic ready: {len(DEMO_TRIALS)} demo trials from ")
    assert sorted(path.name for path in (settings.regenlab_data_dir / "demo").glob("*.mcap")) == \
        sorted(name for name, _spec in DEMO_TRIALS)


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_serve_demo_serves_the_demo_login(settings: Settings, tmp_path: Path) -> None:
    with running_service(settings, tmp_path, workers=2, args=("--demo",)) as service, service.client() as http:
        login = http.post("/api/auth/login", json={"email": DEMO_EMAIL, "password": DEMO_PASSWORD})
        assert login.status_code == 200, login.text
        trials = http.get("/api/trials").json()
        assert sorted(trial["filename"] for trial in trials) == sorted(name for name, _spec in DEMO_TRIALS)
    log = service.log_path.read_text()
    assert f"(demo login {DEMO_EMAIL} / {DEMO_PASSWORD})" in log


def test_worker_without_a_scheduler_says_what_to_set(tmp_path: Path, settings: Settings) -> None:
    env = {**service_env(settings), "REGENLAB_SCHEDULER_ADDRESS": ""}
    done = run(["worker"], tmp_path, env)
    assert done.returncode != 0 and "REGENLAB_SCHEDULER_ADDRESS" in done.stderr
