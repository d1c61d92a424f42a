"""Waking a dispatcher that runs in another process.

`regenlab serve` runs the one dispatcher of the machine in its supervising process and the HTTP
API in worker processes.  When a worker queues or cancels a job it sends one datagram to the
dispatcher's loopback port, so the dispatcher looks at the queue at once rather than at its
next tick.  A datagram that is lost costs at most one dispatch interval: the database stays the
only record of the work.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable

log = logging.getLogger("regenlab.jobs")
_DATAGRAM = b"wake"
_LISTEN_TIMEOUT_S = 0.5


class WakeListener:
    """A loopback UDP port; every datagram that arrives calls `on_wake` (from its own thread)."""

    def __init__(self, on_wake: Callable[[], None], host: str = "127.0.0.1") -> None:
        self.on_wake = on_wake
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind((host, 0))
        self._socket.settimeout(_LISTEN_TIMEOUT_S)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def address(self) -> str:
        """`host:port` for `RemoteWake`."""
        host, port = self._socket.getsockname()[:2]
        return f"{host}:{port}"

    def start(self) -> None:
        """Listen from a daemon thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._listen, name="regenlab-wake", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop listening and close the port."""
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=5 * _LISTEN_TIMEOUT_S)
            self._thread = None
        self._socket.close()

    def _listen(self) -> None:
        while not self._stopping.is_set():
            try:
                self._socket.recv(64)
            except TimeoutError:
                continue
            except OSError:
                return
            self.on_wake()


class RemoteWake:
    """The `JobRunner` of an API process whose dispatcher runs elsewhere: `notify` sends a wake
    datagram to the `WakeListener` at `address`; starting and stopping are the dispatcher's."""

    def __init__(self, address: str) -> None:
        host, _, port = address.rpartition(":")
        self._target = (host, int(port))
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setblocking(False)

    def start(self) -> None:
        """Nothing to start: the dispatcher belongs to another process."""

    def stop(self) -> None:
        """Close the sending socket."""
        self._socket.close()

    def notify(self) -> None:
        """Ask the dispatcher to look at the queue now (best effort)."""
        try:
            self._socket.sendto(_DATAGRAM, self._target)
        except OSError as error:  # the next tick finds the job anyway
            log.debug("wake datagram not sent: %s", error)
