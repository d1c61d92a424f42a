"""The 3D replay through a real `regenlab serve`: its viewer process, viser's handshake and scene
over the backend's websocket proxy, the login cookie, the Origin and the session's owner checked
on every connection, two users' replays kept apart, and viewers listening on loopback only."""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import msgspec
import psutil
import pytest
import viser
import websockets
import zstandard

from jobs_support import bearer_for, generated_log, wait_for
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.serve import GRACEFUL_SHUTDOWN_S
from serve_support import RunningService, running_service, stop
from service_support import run_coroutine

SUBPROTOCOL = f"viser-v{viser.__version__}"
ANALYSIS_TIMEOUT_S = 180.0
LEG_NODES = ("/leg/thigh", "/leg/shank", "/leg/foot", "/leg/actuator")


@dataclass(frozen=True)
class Caller:
    headers: dict[str, str]

    @property
    def token(self) -> str:
        return self.headers["Authorization"].removeprefix("Bearer ")


@dataclass(frozen=True)
class Site:
    service: RunningService
    north: Caller
    north_colleague: Caller
    south: Caller
    north_trial: str
    south_trial: str


def _analysed_trial(http: httpx.Client, caller: Caller, seed: int) -> str:
    trial_id = http.post("/api/trials", files={"file": (f"walk{seed}.mcap", generated_log(seed=seed, strides=5))},
                         headers=caller.headers).json()["trial_id"]
    wait_for(lambda: http.get(f"/api/trials/{trial_id}", headers=caller.headers).json()["status"] == "analyzed",
             ANALYSIS_TIMEOUT_S, "the trial's analysis")
    return trial_id


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    root = tmp_path_factory.mktemp("viewer")
    settings = Settings(regenlab_data_dir=root / "data", database_url=f"sqlite:///{root / 'regenlab.db'}")
    engine = make_engine(settings)
    upgrade_to_head(engine)
    factory = make_session_factory(engine)
    north, colleague, south = (Caller(bearer_for(factory, clinic, email)) for clinic, email in
                               (("North", "n@north.example"), ("North", "m@north.example"), ("South", "s@south.example")))
    engine.dispose()
    with running_service(settings, root, workers=2) as service, service.client() as http:
        yield Site(service, north, colleague, south, _analysed_trial(http, north, 31), _analysed_trial(http, south, 32))


def _open(site: Site, caller: Caller, trial_id: str, body: dict | None = None) -> httpx.Response:
    with site.service.client(headers=caller.headers) as http:
        return http.post(f"/api/trials/{trial_id}/viewer", json=body)


def _socket_url(site: Site, viewer_url: str) -> str:
    return site.service.base_url.replace("http://", "ws://") + viewer_url.rstrip("/")


def _decode(raw: bytes) -> list[dict]:
    """One viser window: [uncompressed size][compressed size][zstd msgpack][binary buffers]."""
    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


async def _messages(url: str, token: str | None, origin: str | None, count: int) -> list[dict]:
    """The first `count` windows' messages of a connection (or the close it got)."""
    headers = {"Cookie": f"regenlab_session={token}"} if token else {}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], origin=origin, additional_headers=headers,
                                  open_timeout=30) as socket:
        assert socket.subprotocol == SUBPROTOCOL
        found: list[dict] = []
        for _ in range(count):
            found += _decode(await asyncio.wait_for(socket.recv(), 30))
        return found


async def _close_code(url: str, token: str | None, origin: str | None) -> int:
    headers = {"Cookie": f"regenlab_session={token}"} if token else {}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], origin=origin, additional_headers=headers,
                                  open_timeout=30) as socket:
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await asyncio.wait_for(socket.recv(), 30)
    return closed.value.rcvd.code


def _poses(messages: list[dict], name: str) -> list[tuple[float, ...]]:
    return [tuple(m["wxyz"]) for m in messages if m["type"] == "SetOrientationMessage" and m["name"] == name]


def test_a_replay_sends_the_leg_and_moves_it_as_playback_advances(site: Site) -> None:
    opened = _open(site, site.north, site.north_trial)
    assert opened.status_code == 201, opened.text
    body = opened.json()
    assert body["viewer_url"] == f"/viewer/{body['session_id']}/" and body["frames"] == 101
    origin = site.service.base_url
    url = _socket_url(site, body["viewer_url"])
    first = run_coroutine(_messages(url, site.north.token, origin, 1))
    names = {m.get("name") for m in first}
    assert set(LEG_NODES) <= names and "/leg/actuator/screw" in names and "/leg/knee" in names
    assert not {m["type"] for m in first} & {"GlbMessage", "ShareUrlUpdated"}  # primitives only, nothing shared
    with site.service.client(headers=site.north.headers) as http:
        cursor = f"/api/viewer-sessions/{body['session_id']}/cursor"
        assert http.post(cursor, json={"action": "play"}).json()["playing"] is True
        playing = run_coroutine(_messages(url, site.north.token, origin, 8))
        assert http.post(cursor, json={"action": "pause"}).status_code == 200
        moved = http.post(cursor, json={"action": "seek", "time_s": 0.5}).json()
    thigh = _poses(playing, "/leg/thigh")
    assert len(set(thigh)) >= 3, "the thigh did not move while playing"
    assert len(set(_poses(playing, "/leg/shank"))) >= 3
    assert moved["cursor_s"] == pytest.approx(0.5) and moved["playing"] is False


def test_the_page_is_served_by_the_backend_only_to_its_owner(site: Site) -> None:
    body = _open(site, site.north, site.north_trial).json()
    with site.service.client(cookies={"regenlab_session": site.north.token}) as http:
        page = http.get(body["viewer_url"])
        assert page.status_code == 200 and b"<div id=\"root\">" in page.content
        policy = page.headers["content-security-policy"]
        assert "'wasm-unsafe-eval'" in policy and "worker-src 'self' blob:" in policy
        assert "frame-ancestors 'self'" in policy and page.headers["x-frame-options"] == "SAMEORIGIN"
        assert "'unsafe-inline'" not in http.get("/").headers["content-security-policy"].split("script-src")[1].split(";")[0]
        assert http.get("/viewer/no-such-session/").status_code == 404
    for cookies in ({}, {"regenlab_session": site.south.token}, {"regenlab_session": site.north_colleague.token}):
        with site.service.client(cookies=cookies) as http:
            assert http.get(body["viewer_url"]).status_code == 404


def test_connections_without_login_from_another_clinic_or_origin_are_refused(site: Site) -> None:
    url = _socket_url(site, _open(site, site.north, site.north_trial).json()["viewer_url"])
    origin = site.service.base_url
    for token, from_origin in ((None, origin), (site.south.token, origin), (site.north_colleague.token, origin),
                               (site.north.token, "http://evil.example"), (site.north.token, None)):
        assert run_coroutine(_close_code(url, token, from_origin)) == 1008, (token, from_origin)
    assert run_coroutine(_messages(url, site.north.token, origin, 1))  # the owner still gets in


def test_two_users_replaying_different_trials_never_receive_each_others_scene(site: Site) -> None:
    north = _open(site, site.north, site.north_trial, {"strides": [1]}).json()
    south = _open(site, site.south, site.south_trial).json()
    assert _open(site, site.south, site.north_trial).status_code == 404  # not even the trial
    origin = site.service.base_url

    async def both() -> tuple[list[dict], list[dict]]:
        return await asyncio.gather(_messages(_socket_url(site, north["viewer_url"]), site.north.token, origin, 1),
                                    _messages(_socket_url(site, south["viewer_url"]), site.south.token, origin, 1))

    seen_north, seen_south = run_coroutine(both())
    labels = lambda messages: {m["props"].get("_markdown") for m in messages if m["type"] == "GuiMarkdownMessage"}
    assert any("stride 1" in (text or "") for text in labels(seen_north))
    assert not any("average of" in (text or "") for text in labels(seen_north))
    assert any("average of" in (text or "") for text in labels(seen_south))
    assert not any("stride 1" in (text or "") for text in labels(seen_south))
    thigh = lambda messages: [m for m in messages if m.get("name") == "/leg/thigh" and m["type"] == "BoxMessage"]
    assert thigh(seen_north)[0]["props"] != thigh(seen_south)[0]["props"] or \
        _poses(seen_north, "/leg/thigh") != _poses(seen_south, "/leg/thigh")
    assert run_coroutine(_close_code(_socket_url(site, north["viewer_url"]), site.south.token, origin)) == 1008


def test_bad_requests_are_4xx_naming_the_field(site: Site) -> None:
    missing = _open(site, site.north, site.north_trial, {"strides": [0, 999]})
    assert missing.status_code == 422 and "strides[1]" in missing.json()["detail"]
    assert _open(site, site.north, site.north_trial, {"strides": []}).status_code == 422
    with site.service.client(headers=site.north.headers) as http:
        assert http.get("/api/viewer-sessions/nope/cursor").status_code == 404
    session_id = _open(site, site.north, site.north_trial).json()["session_id"]
    with site.service.client(headers=site.north.headers) as http:
        speed = http.post(f"/api/viewer-sessions/{session_id}/cursor", json={"action": "speed", "speed": 5})
        assert speed.status_code == 422 and "speed" in speed.json()["detail"]
        unsaid = http.post(f"/api/viewer-sessions/{session_id}/cursor", json={"action": "seek"})
        assert unsaid.status_code == 422 and unsaid.json()["field"] == "time_s"
        assert http.post(f"/api/viewer-sessions/{session_id}/cursor",
                         json={"action": "speed", "speed": 0.5}).json()["speed"] == 0.5
    with site.service.client(headers=site.south.headers) as http:
        assert http.get(f"/api/viewer-sessions/{session_id}/cursor").status_code == 404


def test_the_owner_ends_a_session_and_its_connection_closes(site: Site) -> None:
    session_id = _open(site, site.north, site.north_trial).json()["session_id"]
    url, origin = _socket_url(site, f"/viewer/{session_id}/"), site.service.base_url
    for other in (site.south, site.north_colleague):
        with site.service.client(headers=other.headers) as http:
            assert http.delete(f"/api/viewer-sessions/{session_id}").status_code == 404
    with site.service.client(headers=site.north.headers) as http:
        assert http.get(f"/api/viewer-sessions/{session_id}/cursor").status_code == 200  # still there

    async def end_while_connected() -> int:
        async with websockets.connect(url, subprotocols=[SUBPROTOCOL], origin=origin, open_timeout=30,
                                      additional_headers={"Cookie": f"regenlab_session={site.north.token}"}) as socket:
            await asyncio.wait_for(socket.recv(), 30)
            with site.service.client(headers=site.north.headers) as http:
                assert http.delete(f"/api/viewer-sessions/{session_id}").status_code == 204
            with pytest.raises(websockets.ConnectionClosed):
                while True:
                    await asyncio.wait_for(socket.recv(), 30)
        return 0

    assert run_coroutine(end_while_connected()) == 0
    with site.service.client(headers=site.north.headers) as http:
        assert http.get(f"/api/viewer-sessions/{session_id}/cursor").status_code == 404
        assert http.delete(f"/api/viewer-sessions/{session_id}").status_code == 404
    with site.service.client(cookies={"regenlab_session": site.north.token}) as http:
        assert http.get(f"/viewer/{session_id}/").status_code == 404


def _listening(process: psutil.Process) -> list[tuple[str, int]]:
    try:
        return [(c.laddr.ip, c.laddr.port) for c in process.net_connections("inet") if c.status == psutil.CONN_LISTEN]
    except psutil.NoSuchProcess:
        return []


def test_no_process_of_the_service_listens_beyond_loopback(site: Site) -> None:
    _open(site, site.north, site.north_trial)
    tree = [site.service.supervisor, *site.service.supervisor.children(recursive=True)]
    listening = [address for process in tree for address in _listening(process)]
    assert {port for _, port in listening} - {site.service.port}, "no viewer session listens"
    assert listening and all(ip in ("127.0.0.1", "::1") for ip, _ in listening), listening


def test_stopping_the_service_does_not_wait_on_open_viewer_connections(tmp_path: Path) -> None:
    settings = Settings(regenlab_data_dir=tmp_path / "data", database_url=f"sqlite:///{tmp_path / 'regenlab.db'}")
    engine = make_engine(settings)
    upgrade_to_head(engine)
    caller = Caller(bearer_for(make_session_factory(engine), "North", "n@north.example"))
    engine.dispose()
    closed: list[int] = []
    with running_service(settings, tmp_path, workers=2) as service:
        with service.client() as http:
            trial_id = _analysed_trial(http, caller, 33)
            viewer_url = http.post(f"/api/trials/{trial_id}/viewer", headers=caller.headers).json()["viewer_url"]
        url = service.base_url.replace("http://", "ws://") + viewer_url.rstrip("/")
        connected = threading.Event()

        async def hold() -> None:
            async with websockets.connect(url, subprotocols=[SUBPROTOCOL], origin=service.base_url,
                                          additional_headers={"Cookie": f"regenlab_session={caller.token}"}) as socket:
                await socket.recv()
                connected.set()
                with contextlib.suppress(websockets.ConnectionClosed):
                    while True:
                        await socket.recv()
                closed.append(socket.close_code or 0)

        holder = threading.Thread(target=asyncio.run, args=(hold(),), daemon=True)
        holder.start()
        assert connected.wait(60), "the viewer connection did not open"
        started = time.monotonic()
        stop(service.process)
        stopped_s = time.monotonic() - started
    holder.join(30)
    assert service.process.returncode == 0
    assert stopped_s < GRACEFUL_SHUTDOWN_S + 5, f"the service took {stopped_s:.1f} s to stop"
    assert closed, "the open viewer connection was not closed"


def test_a_predicted_swing_replays_beside_the_recorded_stride(site: Site) -> None:
    prediction = {"parameters": {"flexion_gamma0_nms_rad": 0.4}}
    opened = _open(site, site.north, site.north_trial, {"strides": [2], "prediction": prediction})
    assert opened.status_code == 201, opened.text
    seen = run_coroutine(_messages(_socket_url(site, opened.json()["viewer_url"]), site.north.token,
                                 site.service.base_url, 1))
    titles = [m["props"]["_markdown"] for m in seen if m["type"] == "GuiMarkdownMessage"]
    assert any("stride 2 predicted (translucent: as recorded)" in title for title in titles)
    translucent = [m for m in seen if m.get("name") == "/comparison/thigh"]
    assert translucent and translucent[0]["props"]["opacity"] == pytest.approx(0.3)
    missing = _open(site, site.north, site.north_trial, {"strides": [999], "prediction": prediction})
    assert missing.status_code == 422 and "strides[0]" in missing.json()["detail"]
    bad = _open(site, site.north, site.north_trial, {"prediction": {"parameters": {"flexion_gamma0_nms_rad": 1000}}})
    assert bad.status_code == 422 and "flexion_gamma0_nms_rad" in bad.text


def test_a_crank_slider_design_replays_on_the_leg_for_its_owner_only(site: Site) -> None:
    design = {"fixed": {"offset_c_m": 0.02}}
    with site.service.client(headers=site.north.headers) as http:
        evaluated = http.post("/api/actuator/evaluate", json=design).json()["evaluation"]
        opened = http.post("/api/actuator/viewer", json=design)
        assert opened.status_code == 201, opened.text
        body = opened.json()
        infeasible = http.post("/api/actuator/viewer", json={"design": {"phi_l_rad": 3.0}})
        out_of_range = http.post("/api/actuator/viewer", json={"hip_height_m": 3.0})
    assert body["frames"] == 101 and body["duration_s"] == pytest.approx(0.987, abs=0.01)  # Winter's fast stride
    url, origin = _socket_url(site, body["viewer_url"]), site.service.base_url
    seen = run_coroutine(_messages(url, site.north.token, origin, 1))
    names = {m.get("name") for m in seen}
    assert {f"/leg/actuator/{part}" for part in ("mount", "crank", "offset", "motor", "screw")} <= names
    assert set(LEG_NODES) <= names
    titles = " ".join(m["props"]["_markdown"] for m in seen if m["type"] == "GuiMarkdownMessage")
    assert f"Δq_C {evaluated['delta_charge_c']:.4f} C per stride" in titles and "crank-slider design" in titles
    assert infeasible.status_code == 422 and infeasible.json()["field"] == "design"
    assert "dead centre" in infeasible.json()["detail"]
    assert out_of_range.status_code == 422 and "hip_height_m" in out_of_range.text
    for token in (site.south.token, site.north_colleague.token):
        assert run_coroutine(_close_code(url, token, origin)) == 1008
