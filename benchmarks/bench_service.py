"""Service figures on loopback against a real `regenlab serve` process (SQLite, embedded workers,
its default number of HTTP worker processes).

- upload-to-results: POST a 10-minute 500 Hz per-sample log, follow its job to `succeeded`
  (target <= 6 s end to end); every upload does the work of a new log (see `_forget_columns`);
- GET /api/trials/{id}/strides for 1,000 strides under 20 concurrent clients: p95 latency
  (target <= 50 ms) and throughput (with 20 closed-loop clients p95 >= 20 / throughput).
"""

from __future__ import annotations

import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

from regenlab_api import crud
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory, session_scope
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import Stride, Trial
from regenlab_core.logio import McapLayout, write_mcap

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_analyze import _ten_minute_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EMAIL, PASSWORD = "bench@regenlab.local", "benchmark password"
UPLOADS = 3
CLIENTS = 20


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _prepare(data_dir: Path) -> None:
    engine = make_engine(Settings(regenlab_data_dir=data_dir, database_url=""))
    upgrade_to_head(engine)
    with session_scope(make_session_factory(engine)) as session:
        clinic = crud.create_clinic(session, name="Bench Clinic")
        crud.create_user(session, clinic=clinic, email=EMAIL, password=PASSWORD, role="clinician")
    engine.dispose()


def _start(data_dir: Path, port: int) -> subprocess.Popen[bytes]:
    env = {**os.environ, "REGENLAB_DATA_DIR": str(data_dir), "DATABASE_URL": "", "REGENLAB_DISPATCH_INTERVAL_S": "0.2"}
    process = subprocess.Popen([sys.executable, "-m", "regenlab_api.cli", "serve", "--port", str(port)], cwd=ROOT,
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200:
                return process
        except httpx.TransportError:
            pass
        time.sleep(0.1)  # poll interval while the server starts
    process.kill()
    raise RuntimeError("server did not start")


def _forget_columns(data_dir: Path) -> None:
    """The same bytes uploaded again would find the columns the previous upload decoded; drop
    them so that each upload is measured as a new log would be."""
    shutil.rmtree(data_dir / "cache" / "columns", ignore_errors=True)


def _upload_to_results(client: httpx.Client, log: Path) -> float:
    start = time.perf_counter()
    with log.open("rb") as stream:
        accepted = client.post("/api/trials", files={"file": (log.name, stream, "application/octet-stream")})
    accepted.raise_for_status()
    job_id = accepted.json()["job_id"]
    while True:
        state = client.get(f"/api/jobs/{job_id}").json()["state"]
        if state in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.02)  # polling interval of the client, as a browser would
    if state != "succeeded":
        raise RuntimeError(f"job {job_id} ended {state}")
    return time.perf_counter() - start


def _fill_strides(data_dir: Path, trial_id: str, n: int) -> None:
    engine = make_engine(Settings(regenlab_data_dir=data_dir, database_url=""))
    with session_scope(make_session_factory(engine)) as session:
        first = session.query(Stride).filter_by(trial_id=trial_id).order_by(Stride.index).first()
        existing = session.query(Stride).filter_by(trial_id=trial_id).count()
        session.add_all(Stride(trial_id=trial_id, index=i, record={**first.record, "index": i}) for i in range(existing, n))
        session.get(Trial, trial_id).n_strides = n
    engine.dispose()


WRK_REPORT = """
done = function(summary, latency, requests)
  io.write(string.format("p95_us %d\\nrequests %d\\nduration_us %d\\nerrors %d\\n", latency:percentile(95),
    summary.requests, summary.duration,
    summary.errors.status + summary.errors.connect + summary.errors.read + summary.errors.write + summary.errors.timeout))
end
"""


def _concurrent_load(base_url: str, headers: dict[str, str], url: str, folder: Path) -> tuple[float, float]:
    """(p95 latency [ms], throughput [req/s]) of `url` under CLIENTS concurrent connections, measured
    by wrk (Debian package), a load generator in its own process so the client costs nothing here."""
    script = folder / "report.lua"
    script.write_text(WRK_REPORT)
    header_args = [arg for name, value in headers.items() for arg in ("-H", f"{name}: {value}")]
    done = subprocess.run(["wrk", "-t2", f"-c{CLIENTS}", "-d10s", "--latency", "-s", str(script), *header_args,
                           base_url + url], capture_output=True, text=True, check=True, timeout=120)
    report = dict(line.split() for line in done.stdout.splitlines()
                  if line.startswith(("p95_us", "requests", "duration_us", "errors")))
    if int(report["errors"]) or int(report["requests"]) < CLIENTS:
        raise RuntimeError(f"wrk saw errors:\n{done.stdout}")
    return int(report["p95_us"]) / 1000.0, int(report["requests"]) / (int(report["duration_us"]) / 1e6)


def run() -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="regenlab-bench-") as folder:
        data_dir = Path(folder) / "data"
        _prepare(data_dir)
        log = Path(folder) / "ten_minutes.mcap"
        write_mcap(log, _ten_minute_trial(), McapLayout(encoding="per_sample", compression="zstd"))
        port = _free_port()
        server = _start(data_dir, port)
        base_url = f"http://127.0.0.1:{port}"
        try:
            token = httpx.post(f"{base_url}/api/auth/token", data={"username": EMAIL, "password": PASSWORD}).json()
            headers = {"Authorization": f"Bearer {token['access_token']}"}
            with httpx.Client(base_url=base_url, headers=headers, timeout=120) as client:
                seconds = []
                for _ in range(UPLOADS):
                    _forget_columns(data_dir)
                    seconds.append(_upload_to_results(client, log))
                trial_id = client.get("/api/trials").json()[0]["id"]
            _fill_strides(data_dir, trial_id, 1000)
            p95, per_s = _concurrent_load(base_url, {**headers, "Accept-Encoding": "gzip"},
                                          f"/api/trials/{trial_id}/strides", Path(folder))
        finally:
            server.terminate()
            server.wait(timeout=60)
    return [
        {"name": "upload-to-results, 10 min 500 Hz per-sample log", "value": statistics.median(seconds), "unit": "s",
         "target": "<= 6 s"},
        {"name": f"GET strides (1,000) p95, {CLIENTS} concurrent clients", "value": p95, "unit": "ms",
         "target": "<= 50 ms"},
        {"name": f"GET strides (1,000) throughput, {CLIENTS} concurrent clients", "value": per_s, "unit": "req/s",
         "target": ">= ~450 req/s (p95 <= 50 ms)"},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
