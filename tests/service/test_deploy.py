"""deploy/ stays true to the code: every variable its files set is one RegenLab reads, every
command line parses, the scheduler configuration loads, and make-tls.sh makes files that a real
TLS cluster accepts (and refuses a party from another CA)."""

from __future__ import annotations

import logging
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from distributed import Client, LocalCluster
from distributed.security import Security

from regenlab_api.cli import register_service_commands
from regenlab_api.config import Settings
from regenlab_core.cli import build_parser
from regenlab_worker.__main__ import _parser as worker_parser

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy"
OTHER_VARIABLES = {"DASK_CONFIG", "PYTHONPATH"}  # read by Dask and Python themselves


def _env_files() -> list[Path]:
    return sorted(DEPLOY.rglob("*.env"))


def _assignments(path: Path) -> dict[str, str]:
    lines = [line.strip() for line in path.read_text().splitlines()]
    return dict(line.split("=", 1) for line in lines if line and not line.startswith("#"))


def test_every_variable_the_deploy_files_set_is_read_by_regenlab() -> None:
    known = {name.upper() for name in Settings.model_fields} | OTHER_VARIABLES
    assert len(_env_files()) >= 3
    for path in _env_files():
        assigned = _assignments(path)
        assert assigned, path
        assert set(assigned) <= known, (path.name, set(assigned) - known)
    units = "\n".join(path.read_text() for path in DEPLOY.rglob("*.service"))
    for name in re.findall(r"Environment=([A-Z_]+)=", units):
        assert name in known, name


def _exec_starts() -> list[tuple[Path, list[str]]]:
    found = []
    for path in sorted(DEPLOY.rglob("*.service")):
        for line in path.read_text().splitlines():
            if line.startswith("ExecStart="):
                found.append((path, shlex.split(line.removeprefix("ExecStart="))))
    return found


def test_every_command_line_of_the_units_parses() -> None:
    regenlab = build_parser((register_service_commands,))
    kinds = set()
    for path, argv in _exec_starts():
        program = Path(argv[0]).name
        if program == "regenlab":
            assert regenlab.parse_args(argv[1:]).command == "serve", path
            kinds.add("regenlab")
        elif argv[1:3] == ["-m", "regenlab_worker"]:
            worker_parser().parse_args(argv[3:])
            kinds.add("worker")
        elif program == "dask":
            help_text = subprocess.run([str(Path(sys.executable).with_name("dask")), *argv[1:2], "--help"],
                                       capture_output=True, text=True, timeout=120, check=True).stdout
            for option in (arg.split("=")[0] for arg in argv[2:] if arg.startswith("--")):
                assert option in help_text, (path, option)
            kinds.add("dask")
        else:
            raise AssertionError(f"{path.name}: unknown program {argv[0]}")
    assert kinds == {"regenlab", "worker", "dask"}


def test_the_scheduler_configuration_forbids_silent_retries_and_plain_connections() -> None:
    config = yaml.safe_load((DEPLOY / "multi-machine" / "scheduler.yaml").read_text())["distributed"]
    assert config["scheduler"]["allowed-failures"] == 0
    assert config["comm"]["require-encryption"] is True
    assert config["comm"]["tls"]["ca-file"].endswith("ca.pem")


def _make_tls(directory: Path) -> Path:
    done = subprocess.run([str(DEPLOY / "multi-machine" / "make-tls.sh"), str(directory)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return directory


def _party(directory: Path, name: str) -> Security:
    ca, cert, key = (str(directory / file) for file in ("ca.pem", f"{name}.pem", f"{name}.key"))
    return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, tls_scheduler_cert=cert,
                    tls_scheduler_key=key, tls_worker_cert=cert, tls_worker_key=key, require_encryption=True)


def test_make_tls_makes_credentials_a_real_cluster_accepts(tmp_path: Path) -> None:
    ours, theirs = _make_tls(tmp_path / "ours"), _make_tls(tmp_path / "theirs")
    for name in ("ca", "scheduler", "api", "worker"):
        assert (ours / f"{name}.pem").is_file() and (ours / f"{name}.key").stat().st_mode & 0o077 == 0
    with LocalCluster(n_workers=1, processes=True, dashboard_address=None, host="127.0.0.1",
                      security=_party(ours, "scheduler"), silence_logs=logging.ERROR) as cluster:
        with Client(cluster.scheduler_address, security=_party(ours, "api"), set_as_default=False) as client:
            assert client.submit(sum, [40, 2]).result(timeout=60) == 42
        with pytest.raises(Exception) as refused:
            with Client(cluster.scheduler_address, security=_party(theirs, "api"), timeout=5, set_as_default=False):
                pass
        assert "TLS" in str(refused.value) or "closed" in str(refused.value).lower()
