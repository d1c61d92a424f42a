"""The viewer process of `regenlab serve`, and how API workers reach it.

A `ViserServer` lives in one process while requests reach any of several API workers, so the
sessions live in one process beside them (`ViewerProcess`, started by the supervisor), and the
workers ask it by session id over a Unix socket in a private directory, each call
authenticated with a key made at every start (`RemoteViewer`).  The single-process app
(`create_app` without it, the tests) keeps a `ViewerHub` of its own: the same sessions, in
process.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import secrets
import shutil
import signal
import sys
import tempfile
import threading
from multiprocessing.connection import Client, Connection, Listener
from pathlib import Path
from typing import Any

import rich

from .hub import SessionInfo, ViewerHub
from .replay import Replay

_CALLS = ("open", "lookup", "command", "close", "session_ids")
_START_TIMEOUT_S = 60.0
_STOP_TIMEOUT_S = 10.0
_PR_SET_PDEATHSIG = 1


class ViewerUnavailable(RuntimeError):
    """The viewer process cannot be reached."""


class RemoteViewer:
    """The viewer process's hub as seen from an API worker: the `ViewerHub` calls, one connection each."""

    def __init__(self, address: str, authkey: bytes) -> None:
        self.address, self._authkey = address, authkey

    def _call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        try:
            with Client(self.address, family="AF_UNIX", authkey=self._authkey) as connection:
                connection.send((name, args, kwargs))
                status, value = connection.recv()
        except (OSError, EOFError, multiprocessing.AuthenticationError) as error:
            raise ViewerUnavailable(f"the viewer process does not answer ({type(error).__name__}: {error})") from None
        if status != "ok":
            raise ViewerUnavailable(f"the viewer process failed: {value}")
        return value

    def open(self, replay: Replay, *, user_id: str, clinic_id: str) -> SessionInfo:
        return self._call("open", replay, user_id=user_id, clinic_id=clinic_id)

    def lookup(self, session_id: str) -> SessionInfo | None:
        return self._call("lookup", session_id)

    def command(self, session_id: str, action: str, value: float | None = None) -> dict[str, float | bool] | None:
        return self._call("command", session_id, action, value)

    def close(self, session_id: str) -> bool:
        return self._call("close", session_id)

    def session_ids(self) -> list[str]:
        return self._call("session_ids")


def _answer(hub: ViewerHub, connection: Connection) -> None:
    with connection:
        try:
            name, args, kwargs = connection.recv()
            if name not in _CALLS:
                raise ValueError(f"no call {name!r}")
            connection.send(("ok", getattr(hub, name)(*args, **kwargs)))
        except (EOFError, OSError):
            return
        except Exception as error:  # noqa: BLE001 - reported to the caller, the process goes on
            connection.send(("error", f"{type(error).__name__}: {error}"))


def _end_with_parent(parent_pid: int) -> None:
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
    if os.getppid() != parent_pid:
        raise SystemExit("regenlab viewer: the supervising process is gone")


def run_viewer_process(address: str, authkey: bytes, parent_pid: int, ready: Connection) -> None:
    """The viewer process: a hub, and a listener answering the API workers until SIGTERM."""
    _end_with_parent(parent_pid)
    rich.reconfigure(quiet=True)  # viser prints a banner per server and per stop; the log is the service's
    hub = ViewerHub()
    listener = Listener(address, family="AF_UNIX", authkey=authkey)
    stopping = threading.Event()

    def stop(_signum: int, _frame: object) -> None:
        stopping.set()
        # A blocked accept() does not return on close(): wake it with one last connection.
        threading.Thread(target=_poke, args=(address,), daemon=True).start()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the supervisor stops this process, with its own SIGINT
    ready.send(os.getpid())
    ready.close()
    try:
        while not stopping.is_set():
            try:
                connection = listener.accept()
            except (OSError, EOFError, multiprocessing.AuthenticationError):
                continue
            threading.Thread(target=_answer, args=(hub, connection), daemon=True).start()
    finally:
        listener.close()
        hub.stop()


def _poke(address: str) -> None:
    try:
        Client(address, family="AF_UNIX", authkey=b"-").close()
    except (OSError, EOFError, multiprocessing.AuthenticationError):
        pass


class ViewerProcess:
    """The supervisor's handle on the viewer process: start, the workers' client, stop."""

    def __init__(self) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="regenlab-viewer-"))  # mode 0700: this user only
        self.address = str(self._dir / "control.sock")
        self.authkey = secrets.token_bytes(32)
        self._process: multiprocessing.process.BaseProcess | None = None

    def start(self) -> None:
        context = multiprocessing.get_context("spawn")
        receive, send = context.Pipe(duplex=False)
        self._process = context.Process(target=run_viewer_process, name="regenlab-viewer",
                                        args=(self.address, self.authkey, os.getpid(), send))
        self._process.start()
        send.close()
        if not receive.poll(_START_TIMEOUT_S):
            self.stop()
            raise ViewerUnavailable("the viewer process did not start")
        receive.recv()

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process else None

    def client(self) -> RemoteViewer:
        return RemoteViewer(self.address, self.authkey)

    def stop(self) -> None:
        process = self._process
        if process is not None and process.is_alive():
            process.terminate()
            process.join(_STOP_TIMEOUT_S)
            if process.is_alive():
                process.kill()
                process.join(_STOP_TIMEOUT_S)
        shutil.rmtree(self._dir, ignore_errors=True)
