"""3D replay figures against a real `regenlab serve` (SQLite, its default HTTP workers, its viewer
process), every viewer connection through the backend's authenticated websocket proxy:

- session start-up: POST /api/trials/{id}/viewer, and from it to the first scene window; POST
  /api/actuator/viewer (a crank-slider design simulated on Winter's stride, then its session);
- frame updates per second each of `REPLAYS` playing sessions delivers through the proxy
  (goal >= 30: the playback rate), counted as thigh poses received;
- GET /api/health p95 while those replays play (goal < 50 ms) and with none (the peer);
- the viewer process's resident memory after `CYCLES` open/connect/end cycles (each ending its
  session as a page does, DELETE /api/viewer-sessions/{id}) against its resident memory after
  the first `WARM_UP` (goal: back to that baseline), its growth per cycle (least squares over a
  reading every `READ_EVERY` cycles) and its thread count before and after.
"""

from __future__ import annotations

import asyncio
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import msgspec
import numpy as np
import psutil
import viser
import websockets
import zstandard

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_service import EMAIL, PASSWORD, _free_port, _prepare, _start  # noqa: E402

from regenlab_api import crud  # noqa: E402
from regenlab_api.config import Settings  # noqa: E402
from regenlab_api.db import make_engine, make_session_factory, session_scope  # noqa: E402
from regenlab_api.models import Clinic  # noqa: E402
from regenlab_api.viewer.hub import REAP_EVERY_S  # noqa: E402
from regenlab_core.logio import write_mcap  # noqa: E402
from regenlab_core.synthetic import TrialSpec, generate_trial  # noqa: E402

SUBPROTOCOL = f"viser-v{viser.__version__}"
REPLAYS = 5
PLAY_S = 10.0
HEALTH_REQUESTS = 300
STARTS = 10
CYCLES, WARM_UP, READ_EVERY = 50, 5, 5


def _decode(raw: bytes) -> list[dict]:
    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    return msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(raw[16:16 + compressed],
                                                                         max_output_size=size))["messages"]


class Bench:
    def __init__(self, base_url: str, token: str) -> None:
        self.base_url, self.token = base_url, token
        self.http = httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}, timeout=60)

    def open(self, trial_id: str) -> dict:
        response = self.http.post(f"/api/trials/{trial_id}/viewer")
        response.raise_for_status()
        return response.json()

    def end(self, session_id: str) -> None:
        self.http.delete(f"/api/viewer-sessions/{session_id}").raise_for_status()

    def connect(self, viewer_url: str):
        return websockets.connect(self.base_url.replace("http://", "ws://") + viewer_url.rstrip("/"),
                                  subprotocols=[SUBPROTOCOL], origin=self.base_url, max_size=None,
                                  additional_headers={"Cookie": f"regenlab_session={self.token}"})


def _analysed_trial(bench: Bench, folder: Path) -> str:
    log = folder / "walk.mcap"
    write_mcap(log, generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=10, switch_every=5, seed=41)).samples)
    trial_id = bench.http.post("/api/trials", files={"file": (log.name, log.read_bytes())}).json()["trial_id"]
    deadline = time.monotonic() + 300
    while bench.http.get(f"/api/trials/{trial_id}").json()["status"] != "analyzed":
        if time.monotonic() > deadline:
            raise RuntimeError("the trial was not analysed in time")
        time.sleep(0.2)  # poll interval while the analysis job runs
    return trial_id


async def _first_window(bench: Bench, viewer_url: str) -> None:
    async with bench.connect(viewer_url) as socket:
        await socket.recv()


def _start_up(bench: Bench, trial_id: str) -> tuple[float, float]:
    opens, firsts = [], []
    for _ in range(STARTS):
        started = time.perf_counter()
        session = bench.open(trial_id)
        opened = time.perf_counter()
        asyncio.run(_first_window(bench, session["viewer_url"]))
        opens.append(opened - started)
        firsts.append(time.perf_counter() - started)
        bench.end(session["session_id"])
    return statistics.median(opens), statistics.median(firsts)


def _design_start_up(bench: Bench) -> tuple[float, float]:
    """POST /api/actuator/viewer with Table IV (the design's simulation and its session) and, its
    peer, POST /api/actuator/evaluate (the same simulation with the explorer's series), interleaved."""
    opens, evaluations = [], []
    for _ in range(STARTS):
        started = time.perf_counter()
        response = bench.http.post("/api/actuator/viewer", json={})
        response.raise_for_status()
        opens.append(time.perf_counter() - started)
        bench.end(response.json()["session_id"])
        started = time.perf_counter()
        bench.http.post("/api/actuator/evaluate", json={}).raise_for_status()
        evaluations.append(time.perf_counter() - started)
    return statistics.median(opens), statistics.median(evaluations)


async def _count_frames(bench: Bench, viewer_url: str, seconds: float) -> float:
    async with bench.connect(viewer_url) as socket:
        await socket.recv()  # the scene
        poses, deadline = 0, time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                window = await asyncio.wait_for(socket.recv(), left)
            except asyncio.TimeoutError:
                break
            poses += sum(1 for m in _decode(window) if m["type"] == "SetOrientationMessage" and m["name"] == "/leg/thigh")
        return poses / seconds


def _health_p95(bench: Bench) -> float:
    times = []
    with httpx.Client(base_url=bench.base_url, timeout=30) as http:
        for _ in range(HEALTH_REQUESTS):
            started = time.perf_counter()
            http.get("/api/health").raise_for_status()
            times.append(time.perf_counter() - started)
    return statistics.quantiles(times, n=20)[-1]


def _replay_users(data_dir: Path, count: int) -> list[str]:
    """Tokens of `count` more accounts of the bench clinic: one replay each."""
    engine = make_engine(Settings(regenlab_data_dir=data_dir, database_url=""))
    with session_scope(make_session_factory(engine)) as session:
        clinic = session.query(Clinic).one()
        tokens = [crud.issue_token(session, user=crud.create_user(session, clinic=clinic, email=f"replay{k}@bench.local",
                                                                  password=PASSWORD, role="researcher"), ttl_s=3600)
                  for k in range(count)]
    engine.dispose()
    return tokens


def _replays(base_url: str, tokens: list[str], trial_id: str) -> tuple[list[float], float]:
    """Frame rates of one playing replay per token, and GET /api/health p95 meanwhile."""
    users = [Bench(base_url, token) for token in tokens]
    sessions = [user.open(trial_id) for user in users]
    for user, session in zip(users, sessions):
        user.http.post(f"/api/viewer-sessions/{session['session_id']}/cursor", json={"action": "play"})

    async def all_rates() -> list[float]:
        return list(await asyncio.gather(*(_count_frames(user, session["viewer_url"], PLAY_S)
                                           for user, session in zip(users, sessions))))

    rates: list[float] = []
    counter = threading.Thread(target=lambda: rates.extend(asyncio.run(all_rates())))
    counter.start()
    health = _health_p95(users[0])
    counter.join()
    for user, session in zip(users, sessions):
        user.end(session["session_id"])
    return rates, health


def _viewer_process(serve: psutil.Process) -> psutil.Process:
    for child in serve.children(recursive=True):
        try:
            if any(str(c.laddr).endswith("control.sock") for c in child.net_connections("unix")):
                return child
        except psutil.NoSuchProcess:
            continue
    raise RuntimeError("no viewer process")


async def _connect_once(bench: Bench, viewer_url: str) -> None:
    async with bench.connect(viewer_url) as socket:
        await socket.recv()


def _cycle(bench: Bench, trial_id: str) -> None:
    """Open a session, take its scene through the proxy, disconnect and end it (as a page does)."""
    session = bench.open(trial_id)
    asyncio.run(_connect_once(bench, session["viewer_url"]))
    bench.end(session["session_id"])


@dataclass(frozen=True)
class Memory:
    baseline_mib: float
    after_mib: float
    growth_kib_per_cycle: float
    threads_before: int
    threads_after: int


def _memory(bench: Bench, trial_id: str, viewer: psutil.Process) -> Memory:
    def settled_rss() -> int:
        time.sleep(2 * REAP_EVERY_S)  # the reaper trims the heap of ended sessions at its next tick
        return viewer.memory_info().rss

    for _ in range(WARM_UP):
        _cycle(bench, trial_id)
    baseline, threads = settled_rss(), viewer.num_threads()
    cycles, readings = [0], [baseline]
    for k in range(1, CYCLES + 1):
        _cycle(bench, trial_id)
        if k % READ_EVERY == 0:
            cycles.append(k)
            readings.append(settled_rss())
    slope_bytes = float(np.polyfit(cycles, readings, 1)[0])
    return Memory(baseline / 2**20, readings[-1] / 2**20, slope_bytes / 2**10, threads, viewer.num_threads())


def run() -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="regenlab-bench-viewer-") as folder:
        data_dir = Path(folder) / "data"
        _prepare(data_dir)
        port = _free_port()
        process = _start(data_dir, port)
        try:
            base_url = f"http://127.0.0.1:{port}"
            token = httpx.post(f"{base_url}/api/auth/token", data={"username": EMAIL, "password": PASSWORD}).json()[
                "access_token"]
            bench = Bench(base_url, token)
            trial_id = _analysed_trial(bench, Path(folder))
            open_s, first_s = _start_up(bench, trial_id)
            design_s, evaluate_s = _design_start_up(bench)
            idle_health = _health_p95(bench)
            rates, health = _replays(base_url, _replay_users(data_dir, REPLAYS), trial_id)
            viewer = _viewer_process(psutil.Process(process.pid))
            memory = _memory(bench, trial_id, viewer)
        finally:
            process.terminate()
            process.wait(60)
    return [
        {"name": "viewer session start-up (POST /viewer)", "value": open_s * 1e3, "unit": "ms"},
        {"name": "viewer session start-up to first scene window via proxy", "value": first_s * 1e3, "unit": "ms"},
        {"name": "viewer session start-up, a crank-slider design (POST /api/actuator/viewer, Table IV, simulated)",
         "value": design_s * 1e3, "unit": "ms", "peer": "POST /api/actuator/evaluate", "ratio": design_s / evaluate_s},
        {"name": f"frame updates/s per replay via proxy, {REPLAYS} playing (median)", "value": statistics.median(rates),
         "unit": "frames/s", "target": ">= 30"},
        {"name": f"frame updates/s, slowest of {REPLAYS} replays", "value": min(rates), "unit": "frames/s"},
        {"name": f"GET /api/health p95, {REPLAYS} replays playing", "value": health * 1e3, "unit": "ms",
         "peer": "no replay", "ratio": health / idle_health, "target": "< 50 ms"},
        {"name": "GET /api/health p95, no replay", "value": idle_health * 1e3, "unit": "ms"},
        {"name": f"viewer process RSS after {WARM_UP} open/end cycles", "value": memory.baseline_mib, "unit": "MiB"},
        {"name": f"viewer process RSS after {CYCLES} more", "value": memory.after_mib, "unit": "MiB",
         "peer": f"after {WARM_UP}", "ratio": memory.after_mib / memory.baseline_mib, "target": "back to baseline"},
        {"name": f"viewer process RSS growth per cycle (fit over {CYCLES})", "value": memory.growth_kib_per_cycle,
         "unit": "KiB/cycle"},
        {"name": f"viewer process threads after {WARM_UP} cycles", "value": memory.threads_before, "unit": ""},
        {"name": f"viewer process threads after {CYCLES} more", "value": memory.threads_after, "unit": ""},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
