"""Comparison of two 1,000-stride groups (target: the API answers in <= 200 ms).

Two generated 500 Hz trials of one controller each (baseline and optimised swing), 1,000
complete strides each at 0.8, 1.0, 1.1 and 1.2 m/s, are uploaded to a real `regenlab serve`
process (SQLite, embedded workers, its default HTTP workers) and analysed by its job system;
then `POST /api/comparisons` of the one against the other (statistics per field and speed
bin, Welch differences, trend lines, average strides of six channels) is timed on loopback,
after two warm-up calls (one per HTTP worker: the logs' cached columns are then in the page
cache).  Besides the median wall-clock latency, the CPU time the server's processes spent per
request (the HTTP worker processes', from psutil, over the timed requests): on a loaded machine the latency
measures the queue for a core as much as the work, the CPU time only the work.  The core's
`compare` alone, on the same records and signals in-process, is the last figure.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import psutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_service import signed_in_server  # noqa: E402

from regenlab_core.analysis import analyze  # noqa: E402
from regenlab_core.average_stride import StrideSignals  # noqa: E402
from regenlab_core.comparison import compare  # noqa: E402
from regenlab_core.logio import McapLayout, write_mcap  # noqa: E402
from regenlab_core.stride_groups import GroupSpec, TrialStrides  # noqa: E402
from regenlab_core.synthetic import TrialSpec, generate_trial  # noqa: E402

STRIDES = 1000
SPEEDS_M_S = (0.8, 1.0, 1.1, 1.2)
REPEATS = 15
GROUPS = {"baseline": 31, "optimized_swing": 32}  # configuration: seed


def _trials(folder: Path) -> dict[str, tuple[Path, TrialStrides]]:
    made = {}
    for configuration, seed in GROUPS.items():
        spec = TrialSpec(speeds_m_s=SPEEDS_M_S, strides_per_speed=STRIDES // len(SPEEDS_M_S),
                         configurations=(configuration,), seed=seed)
        samples = generate_trial(spec).samples
        path = folder / f"{configuration}_1000.mcap"
        write_mcap(path, samples, McapLayout(encoding="block", compression="zstd"))
        records = [stride.to_dict() for stride in analyze(samples).strides]
        if len(records) != STRIDES or any(record["flags"] for record in records):
            raise RuntimeError(f"{path.name}: {len(records)} strides, some flagged: not two 1,000-stride groups")
        numeric = {name: values for name, values in samples.signals.items() if values.dtype != object}
        made[configuration] = (path, TrialStrides(configuration, path.name, records,
                                                  StrideSignals({"t_s": samples.t_s, **numeric}, samples.device.drive)))
    return made


def _median_ms(work, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def _http_workers(server: psutil.Process, port: int) -> list[psutil.Process]:
    """The server's children listening on `port` (its HTTP workers); children that come and go
    meanwhile (the embedded cluster starts helpers) are passed over."""
    found = []
    for child in server.children():
        try:
            if any(c.status == psutil.CONN_LISTEN and c.laddr.port == port for c in child.net_connections("tcp")):
                found.append(child)
        except psutil.NoSuchProcess:
            continue
    return found


def _cpu_s(workers: list[psutil.Process]) -> dict[int, float]:
    """User + system CPU time of each HTTP worker process still running, by pid [s]."""
    out = {}
    for worker in workers:
        try:
            times = worker.cpu_times()
        except psutil.NoSuchProcess:
            continue
        out[worker.pid] = times.user + times.system
    return out


def _cpu_spent_s(before: dict[int, float], after: dict[int, float]) -> float:
    """CPU the workers running throughout spent between the two readings [s]."""
    if set(after) != set(before):
        raise RuntimeError(f"HTTP workers changed while timing: {sorted(before)} -> {sorted(after)}")
    return sum(after[pid] - before[pid] for pid in before)


def _upload_and_analyse(client: httpx.Client, path: Path) -> str:
    accepted = client.post("/api/trials", files={"file": (path.name, path.read_bytes(), "application/octet-stream")})
    accepted.raise_for_status()
    body = accepted.json()
    while True:
        state = client.get(f"/api/jobs/{body['job_id']}").json()["state"]
        if state in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.05)  # polling interval of the client, as a browser would
    if state != "succeeded":
        raise RuntimeError(f"analysis of {path.name} ended {state}")
    return body["trial_id"]


def run() -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="regenlab-bench-compare-") as folder:
        trials = _trials(Path(folder))
        a, b = trials["baseline"][1], trials["optimized_swing"][1]
        core_ms = _median_ms(lambda: compare(GroupSpec((a,)), GroupSpec((b,))))
        data_dir = Path(folder) / "data"
        with signed_in_server(data_dir, timeout_s=120) as (client, server, port):
            ids = {name: _upload_and_analyse(client, path) for name, (path, _) in trials.items()}
            body = {"a": {"trial_ids": [ids["baseline"]]}, "b": {"trial_ids": [ids["optimized_swing"]]}}

            answers: list[httpx.Response] = []

            def post() -> None:  # the whole answer received; read after the clock stops
                answers.append(client.post("/api/comparisons", json=body))

            for _ in range(2):
                post()
            workers = _http_workers(psutil.Process(server.pid), port)
            before = _cpu_s(workers)
            api_ms = _median_ms(post)
            cpu_ms = 1000.0 * _cpu_spent_s(before, _cpu_s(workers)) / REPEATS
            for response in answers:
                response.raise_for_status()
                groups = response.json()["groups"]
                if (groups["a"]["n"], groups["b"]["n"]) != (STRIDES, STRIDES):
                    raise RuntimeError(f"groups of {groups['a']['n']} and {groups['b']['n']} strides")
    return [
        {"name": "POST /api/comparisons, two 1,000-stride groups (loopback, regenlab serve)", "value": api_ms,
         "unit": "ms", "target": "<= 200 ms"},
        {"name": "POST /api/comparisons, two 1,000-stride groups: server CPU per request", "value": cpu_ms,
         "unit": "ms"},
        {"name": "core compare(), two 1,000-stride groups (in-process)", "value": core_ms, "unit": "ms"},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
