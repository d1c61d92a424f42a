"""Service figures on loopback against a real `regenlab serve` process (SQLite, embedded workers,
its default number of HTTP worker processes).

- upload-to-results: POST a 10-minute 500 Hz per-sample log, follow its job to `succeeded`
  (target <= 6 s end to end); every upload does the work of a new log (see `_forget_columns`);
- GET /api/trials/{id}/strides for 1,000 strides under 20 concurrent clients: p95 latency
  (target <= 50 ms) and throughput (with 20 closed-loop clients p95 >= 20 / throughput);
- peak memory of the HTTP worker that validates an upload (growth of its VmHWM above its
  resident set before the upload): the largest log the default limits accept (3.6 million
  samples, every field, one hour at 1 kHz) and three bombs (`BOMBS`).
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
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import psutil

from regenlab_api import crud
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory, session_scope
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import Stride, Trial
from regenlab_core.logio import McapLayout, write_mcap
from regenlab_core.logio.limits import DEFAULT_LIMITS, DEFAULT_MAX_SAMPLES
from regenlab_core.samples import OPTIONAL_NUMERIC_FIELDS, OPTIONAL_TEXT_FIELDS, REQUIRED_FIELDS, TrialSamples

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests" / "core"))
from bench_analyze import _ten_minute_trial  # noqa: E402
from mcap_bombs import declared_bomb, lying_bomb  # noqa: E402

EMAIL, PASSWORD = "bench@regenlab.local", "benchmark password"
UPLOADS = 3
CLIENTS = 20
BOMBS = {  # name: (make, expected status)
    "zstd chunk declaring its 4 GiB of zeros": (lambda: declared_bomb("zstd", 4 << 30), 413),
    "lz4 chunk of 1 GiB of zeros declaring 1 MiB": (lambda: lying_bomb("lz4", 1 << 30, 1 << 20), 422),
    "zstd chunk of 32 MiB of zeros (decompressed, then refused)": (lambda: declared_bomb("zstd", 32 << 20), 422),
}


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


def _start(data_dir: Path, port: int, deadline_s: float = 120.0) -> subprocess.Popen[bytes]:
    env = {**os.environ, "REGENLAB_DATA_DIR": str(data_dir), "DATABASE_URL": "", "REGENLAB_DISPATCH_INTERVAL_S": "0.2"}
    process = subprocess.Popen([sys.executable, "-m", "regenlab_api.cli", "serve", "--port", str(port)], cwd=ROOT,
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200:
                return process
        except httpx.TransportError:
            pass
        time.sleep(0.1)  # poll interval while the server starts
    process.kill()
    raise RuntimeError("server did not start")


@contextmanager
def signed_in_server(data_dir: Path, timeout_s: float) -> Iterator[tuple[httpx.Client, subprocess.Popen[bytes], int]]:
    """A fresh `regenlab serve` on `data_dir` (prepared here), an HTTP client signed in as the demo
    user, the server's process and its port; the server is stopped on the way out."""
    _prepare(data_dir)
    port = _free_port()
    server = _start(data_dir, port, deadline_s=600.0)  # a start-up on a VM others load takes a while
    base_url = f"http://127.0.0.1:{port}"
    try:
        token = httpx.post(f"{base_url}/api/auth/token", data={"username": EMAIL, "password": PASSWORD}).json()
        headers = {"Authorization": f"Bearer {token['access_token']}"}
        with httpx.Client(base_url=base_url, headers=headers, timeout=timeout_s) as client:
            yield client, server, port
    finally:
        server.terminate()
        server.wait(timeout=60)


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


def _largest_accepted_log(path: Path) -> None:
    """`DEFAULT_MAX_SAMPLES` samples at 1 kHz with every field, block-encoded (zstd)."""
    t_s = np.arange(DEFAULT_MAX_SAMPLES) / 1000.0
    signals: dict[str, np.ndarray] = {name: np.sin(t_s + k) for k, name in
                                      enumerate(REQUIRED_FIELDS + OPTIONAL_NUMERIC_FIELDS)}
    signals.update({name: np.full(t_s.shape[0], "baseline", dtype=object) for name in OPTIONAL_TEXT_FIELDS})
    write_mcap(path, TrialSamples(t_s=t_s, signals=signals), McapLayout(encoding="block", compression="zstd"))


def _http_workers(server: subprocess.Popen[bytes], port: int) -> list[psutil.Process]:
    return [child for child in psutil.Process(server.pid).children()
            if any(c.status == psutil.CONN_LISTEN and c.laddr.port == port for c in child.net_connections("tcp"))]


def _status_kib(pid: int, key: str) -> int:
    line = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith(f"{key}:"))
    return int(line.split()[1])


def _validation_peak_mib(client: httpx.Client, workers: list[psutil.Process], name: str, content: bytes | Path,
                         expected_status: int) -> float:
    """The largest rise of any HTTP worker's peak resident set (VmHWM, reset by clear_refs)
    above its resident set before the upload, while the upload is received and validated [MiB]."""
    before = {}
    for worker in workers:
        Path(f"/proc/{worker.pid}/clear_refs").write_text("5")
        before[worker.pid] = _status_kib(worker.pid, "VmRSS")
    if isinstance(content, Path):
        with content.open("rb") as stream:
            response = client.post("/api/trials", files={"file": (name, stream, "application/octet-stream")})
    else:
        response = client.post("/api/trials", files={"file": (name, content, "application/octet-stream")})
    if response.status_code != expected_status:
        raise RuntimeError(f"{name}: {response.status_code} {response.text[:300]}")
    return max(_status_kib(pid, "VmHWM") - kib for pid, kib in before.items()) / 1024


def _memory_figures(client: httpx.Client, workers: list[psutil.Process], folder: Path) -> list[dict]:
    figures = []
    for name, (make, status) in BOMBS.items():
        bomb = make()
        figures.append({"name": f"HTTP worker peak memory growth, bomb: {name}, {len(bomb) / 1024:,.0f} KiB upload",
                        "value": _validation_peak_mib(client, workers, "bomb.mcap", bomb, status), "unit": "MiB",
                        "target": f"<= {DEFAULT_LIMITS.peak_bytes(0) / 2**20:.0f} MiB (README)"})
    largest = folder / "largest_accepted.mcap"
    _largest_accepted_log(largest)
    figures.append(
        {"name": f"HTTP worker peak memory growth, the largest accepted log ({DEFAULT_MAX_SAMPLES:,} samples, every "
                 f"field, block, {largest.stat().st_size / 2**20:.0f} MiB upload)",
         "value": _validation_peak_mib(client, workers, largest.name, largest, 202), "unit": "MiB",
         "target": f"<= {DEFAULT_LIMITS.peak_bytes(DEFAULT_MAX_SAMPLES) / 2**20:.0f} MiB (README)"})
    return figures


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
            with httpx.Client(base_url=base_url, headers=headers, timeout=600) as client:
                memory = _memory_figures(client, _http_workers(server, port), Path(folder))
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
        *memory,
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
