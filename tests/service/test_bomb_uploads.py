"""Decompression bombs uploaded to the service: 413 (or 422 for a chunk that lies about its size)
naming the chunk and its sizes, nothing stored, and the HTTP worker's peak memory within the
README's bound while it validates them.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from jobs_support import bearer_for, generated_log
from serve_support import running_service
from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory, session_scope
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import Blob, Job, Trial
from regenlab_core.logio import McapLayout, write_mcap
from regenlab_core.logio.limits import DEFAULT_LIMITS, DEFAULT_MAX_CHUNK_BYTES, DEFAULT_MAX_DECOMPRESSED_BYTES
from regenlab_core.samples import OPTIONAL_NUMERIC_FIELDS, OPTIONAL_TEXT_FIELDS, REQUIRED_FIELDS, TrialSamples

from service_support import files_under, make_account, upload

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core"))  # the bomb builder of the core tests
from mcap_bombs import FIRST_CHUNK_BYTE, declared_bomb, lying_bomb, many_chunks_bomb  # noqa: E402

MIB = 1 << 20
# name -> (bomb at the default limits, status, code, expected `where` entries)
Bomb = tuple[Callable[[], bytes], int, str, dict[str, Any]]
FILE_CHUNKS = DEFAULT_MAX_DECOMPRESSED_BYTES // MIB + 1
BOMBS: dict[str, Bomb] = {
    "lz4_declared_1gib": (lambda: declared_bomb("lz4", 1 << 30), 413, "chunk_too_large",
                          {"declared_bytes": 1 << 30, "limit_bytes": DEFAULT_MAX_CHUNK_BYTES}),
    "zstd_declared_4gib": (lambda: declared_bomb("zstd", 4 << 30), 413, "chunk_too_large",
                           {"declared_bytes": 4 << 30, "limit_bytes": DEFAULT_MAX_CHUNK_BYTES}),
    "lz4_1gib_declared_1mib": (lambda: lying_bomb("lz4", 1 << 30, MIB), 422, "corrupt_chunk",
                               {"declared_bytes": MIB}),
    "zstd_4gib_declared_1mib": (lambda: lying_bomb("zstd", 4 << 30, MIB), 422, "corrupt_chunk",
                                {"declared_bytes": MIB}),
    "lz4_zeros_32mib": (lambda: declared_bomb("lz4", DEFAULT_MAX_CHUNK_BYTES), 422, "bad_record", {}),
    "zstd_zeros_32mib": (lambda: declared_bomb("zstd", DEFAULT_MAX_CHUNK_BYTES), 422, "bad_record", {}),
    "lz4_many_1mib_chunks": (lambda: many_chunks_bomb("lz4", MIB, FILE_CHUNKS), 413, "decompressed_too_large",
                             {"chunk": FILE_CHUNKS - 1, "limit_bytes": DEFAULT_MAX_DECOMPRESSED_BYTES}),
    "zstd_many_1mib_chunks": (lambda: many_chunks_bomb("zstd", MIB, FILE_CHUNKS), 413, "decompressed_too_large",
                              {"chunk": FILE_CHUNKS - 1, "limit_bytes": DEFAULT_MAX_DECOMPRESSED_BYTES}),
}


def _check_problem(response: httpx.Response, name: str, status: int, code: str, where: dict[str, Any]) -> None:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["code"] == code and problem["status"] == status
    assert problem["where"]["file"] == f"{name}.mcap"
    assert problem["where"]["chunk"] == where.get("chunk", 0)
    if "chunk" not in where:
        assert problem["where"]["byte"] == FIRST_CHUNK_BYTE
    for key, value in where.items():
        assert problem["where"][key] == value, key
        assert str(value) in problem["detail"], key


def _nothing_stored(data_dir: Path, factory: Any) -> None:
    assert files_under(data_dir / "blobs") == []  # the staging area is under it
    assert files_under(data_dir / "cache") == []
    with session_scope(factory) as session:
        for model in (Blob, Trial, Job):
            assert session.scalar(select(func.count()).select_from(model)) == 0, model.__name__


# --- in process, on SQLite and PostgreSQL, with small limits ---------------------------------


SMALL_CHUNK = 2 * MIB  # the mcap writer's "1 MiB" chunks close just past 1 MiB
SMALL = {"regenlab_max_chunk_bytes": SMALL_CHUNK, "regenlab_max_decompressed_bytes": 4 * SMALL_CHUNK}
SMALL_BOMBS: dict[str, Bomb] = {
    "lz4_declared": (lambda: declared_bomb("lz4", 64 * MIB), 413, "chunk_too_large",
                     {"declared_bytes": 64 * MIB, "limit_bytes": SMALL_CHUNK}),
    "zstd_declared": (lambda: declared_bomb("zstd", 64 * MIB), 413, "chunk_too_large",
                      {"declared_bytes": 64 * MIB, "limit_bytes": SMALL_CHUNK}),
    "lz4_lying": (lambda: lying_bomb("lz4", 64 * MIB, 4096), 422, "corrupt_chunk", {"declared_bytes": 4096}),
    "zstd_lying": (lambda: lying_bomb("zstd", 64 * MIB, 4096), 422, "corrupt_chunk", {"declared_bytes": 4096}),
    "lz4_many": (lambda: many_chunks_bomb("lz4", SMALL_CHUNK, 5), 413, "decompressed_too_large",
                 {"chunk": 4, "total_bytes": 5 * SMALL_CHUNK, "limit_bytes": 4 * SMALL_CHUNK}),
    "zstd_many": (lambda: many_chunks_bomb("zstd", SMALL_CHUNK, 5), 413, "decompressed_too_large",
                  {"chunk": 4, "total_bytes": 5 * SMALL_CHUNK, "limit_bytes": 4 * SMALL_CHUNK}),
}


@pytest.mark.parametrize("name", sorted(SMALL_BOMBS))
def test_a_bomb_is_refused_naming_the_chunk_and_its_sizes_and_nothing_is_stored(name: str, settings: Settings) -> None:
    small = Settings(regenlab_data_dir=settings.regenlab_data_dir, database_url=settings.database_url, **SMALL)
    make, status, code, where = SMALL_BOMBS[name]
    with TestClient(create_app(small, run_jobs=False)) as client:
        services = client.app.state.services
        alice = make_account(services, clinic="North Clinic", email="alice@north.example")
        _check_problem(upload(client, alice, make(), filename=f"{name}.mcap"), name, status, code, where)
        _nothing_stored(small.regenlab_data_dir, services.session_factory)
        assert upload(client, alice, generated_log()).status_code == 202  # a real log of 1 MiB chunks still reads


# --- a real `regenlab serve --workers 1`: the HTTP worker's peak memory ----------------------


def _status_kib(pid: int, key: str) -> int:
    """VmHWM (peak resident set) or VmRSS of a process [KiB]."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(f"{key}:"):
            return int(line.split()[1])
    raise AssertionError(f"{key} missing from /proc/{pid}/status")


def _reset_peak(pid: int) -> int:
    """Start a new peak from the present resident set (Linux clear_refs 5); returns it [bytes]."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")
    return _status_kib(pid, "VmRSS") * 1024


def _peak_growth(pid: int, action: Callable[[], None]) -> int:
    """How far the process's resident set rose above where it was while `action` ran [bytes]."""
    before = _reset_peak(pid)
    action()
    return _status_kib(pid, "VmHWM") * 1024 - before


def _heaviest_chunk_log() -> tuple[bytes, int]:
    """A real log whose one chunk (a single block message, every field) is just under the chunk
    limit: the most a valid log makes a worker hold at once.  Returns it and its sample count."""
    n = 85_000
    t_s = np.arange(n) / 1000.0
    signals: dict[str, np.ndarray] = {name: np.sin(t_s + k) for k, name in
                                      enumerate(REQUIRED_FIELDS + OPTIONAL_NUMERIC_FIELDS)}
    signals.update({name: np.full(n, "baseline", dtype=object) for name in OPTIONAL_TEXT_FIELDS})
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"regenlab-heaviest-chunk-{os.getpid()}.mcap"
    try:
        write_mcap(path, TrialSamples(t_s=t_s, signals=signals),
                   McapLayout(compression="zstd", encoding="block", block_samples=n, chunk_size_bytes=31 * MIB))
        return path.read_bytes(), n
    finally:
        path.unlink(missing_ok=True)


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, psutil.Process, Path, Any, dict[str, str]]]:
    """A real `regenlab serve --workers 1` on SQLite: base URL, its HTTP worker, data dir,
    session factory and an Authorization header."""
    data_dir = tmp_path / "data"
    settings = Settings(regenlab_data_dir=data_dir, database_url=f"sqlite:///{tmp_path / 'regenlab.db'}")
    engine = make_engine(settings)
    upgrade_to_head(engine)
    factory = make_session_factory(engine)
    headers = bearer_for(factory, "North", "n@north.example")
    try:
        with running_service(settings, tmp_path, workers=1) as service:
            [worker] = service.workers()
            yield service.base_url, worker, data_dir, factory, headers
    finally:
        engine.dispose()


def test_the_http_worker_refuses_every_bomb_within_the_memory_bound(served: Any) -> None:
    base_url, worker, data_dir, factory, headers = served
    with httpx.Client(base_url=base_url, headers=headers, timeout=120) as http:
        def post(name: str, content: bytes) -> httpx.Response:
            return http.post("/api/trials", files={"file": (f"{name}.mcap", content, "application/octet-stream")})

        assert post("warm_up", generated_log()[:-64]).status_code == 422  # every chunk decoded, then truncated
        growth: dict[str, int] = {}
        for name, (make, status, code, where) in BOMBS.items():
            content = make()
            responses: list[httpx.Response] = []
            growth[name] = _peak_growth(worker.pid, lambda: responses.append(post(name, content)))
            _check_problem(responses[0], name, status, code, where)
            _nothing_stored(data_dir, factory)
        heaviest, n_samples = _heaviest_chunk_log()
        accepted: list[httpx.Response] = []
        growth["heaviest_chunk"] = _peak_growth(worker.pid, lambda: accepted.append(post("heaviest", heaviest)))
        assert accepted[0].status_code == 202, accepted[0].text
        assert http.get("/api/health").status_code == 200
    print({name: f"{value / MIB:.1f} MiB" for name, value in growth.items()})
    bombs = {name: value for name, value in growth.items() if name != "heaviest_chunk"}
    assert max(bombs.values()) <= DEFAULT_LIMITS.peak_bytes(0), bombs  # the README's bound
    assert growth["heaviest_chunk"] <= DEFAULT_LIMITS.peak_bytes(n_samples), growth
