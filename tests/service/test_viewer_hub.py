"""Viewer sessions' lifecycle in one hub: reaped a grace after the last connection closes, or
after the idle limit when nobody connects; a user's oldest ended beyond the limit; each server on
loopback, refusing share requests; the viewer process answering API workers by session id."""

from __future__ import annotations

import asyncio

import pytest
import viser
import websockets

from jobs_support import wait_for
from regenlab_api.viewer.hub import SESSIONS_PER_USER, ViewerHub
from regenlab_api.viewer.process import RemoteViewer, ViewerProcess, ViewerUnavailable
from service_support import run_coroutine, small_replay

SUBPROTOCOL = f"viser-v{viser.__version__}"


async def _visit(port: int) -> None:
    async with websockets.connect(f"ws://127.0.0.1:{port}/", subprotocols=[SUBPROTOCOL]) as socket:
        await socket.recv()


@pytest.fixture
def hub():
    hub = ViewerHub(grace_s=0.3, idle_s=1.0)
    yield hub
    hub.stop()


def test_a_session_ends_a_grace_after_its_last_connection_closes(hub: ViewerHub) -> None:
    info = hub.open(small_replay(), user_id="u1", clinic_id="c1")
    run_coroutine(_visit(info.port))
    wait_for(lambda: hub.lookup(info.session_id) is None, 30, "the session to be reaped after its connection closed")
    with pytest.raises(OSError):
        run_coroutine(_visit(info.port))  # its server is gone


def test_a_session_nobody_connects_to_ends_at_the_idle_limit(hub: ViewerHub) -> None:
    info = hub.open(small_replay(), user_id="u1", clinic_id="c1")
    assert hub.lookup(info.session_id) == info
    wait_for(lambda: hub.lookup(info.session_id) is None, 30, "the idle session to be reaped")


def test_a_users_oldest_session_ends_beyond_the_limit() -> None:
    hub = ViewerHub(grace_s=0.3, idle_s=600.0)  # none reaped as idle while five servers start on a loaded machine
    try:
        replay = small_replay()
        mine = [hub.open(replay, user_id="u1", clinic_id="c1") for _ in range(SESSIONS_PER_USER + 1)]
        theirs = hub.open(replay, user_id="u2", clinic_id="c1")
        assert hub.lookup(mine[0].session_id) is None
        assert all(hub.lookup(info.session_id) == info for info in [*mine[1:], theirs])
    finally:
        hub.stop()


def test_a_session_listens_on_loopback_and_refuses_to_share(hub: ViewerHub) -> None:
    info = hub.open(small_replay(), user_id="u1", clinic_id="c1")
    session = hub._entries[info.session_id].session  # noqa: SLF001 - the server itself is what is checked
    assert session.server.get_host() == "127.0.0.1" and info.port == session.server.get_port() != 8080
    handlers = session.server._websock_server._incoming_handlers  # noqa: SLF001
    assert viser._messages.ShareUrlRequest not in handlers and viser._messages.ShareUrlDisconnect not in handlers


def test_the_viewer_process_answers_by_session_id_and_stops() -> None:
    process = ViewerProcess()
    process.start()
    try:
        client = process.client()
        info = client.open(small_replay(), user_id="u1", clinic_id="c1")
        assert client.lookup(info.session_id) == info and client.lookup("nope") is None
        assert client.command(info.session_id, "seek", 0.4)["cursor_s"] == pytest.approx(0.4, abs=0.02)
        run_coroutine(_visit(info.port))
        with pytest.raises(ViewerUnavailable):
            RemoteViewer(process.address, b"the wrong key").lookup(info.session_id)
    finally:
        process.stop()
    with pytest.raises(ViewerUnavailable):
        process.client().lookup(info.session_id)
