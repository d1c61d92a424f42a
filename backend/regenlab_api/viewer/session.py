"""One viewer session: a `ViserServer` on loopback replaying one `Replay`.

It binds 127.0.0.1 on a port the system picks (viser's own default host is every interface);
its share button is hidden and its share request handlers are removed, since a share request
would open a public tunnel to the scene.  The browser never reaches this port: the backend
proxies it (`viewer.proxy`).  Playback runs on a thread of its own at `FRAME_RATE_HZ`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import viser
from viser import _messages as viser_messages

from .replay import LegTrack, Replay

LOOPBACK = "127.0.0.1"
FRAME_RATE_HZ = 45.0  #: playback ticks; a tick the loaded machine runs late is skipped, so keep headroom over 30
SPEEDS = (0.1, 2.0)  #: playback speed range [×]
REGENERATING_RGB, CONSUMING_RGB = (40, 170, 90), (225, 115, 40)
COMPARISON_RGB, COMPARISON_OPACITY = (150, 150, 160), 0.3
_ACTUATOR_PREFIX = "actuator/"


def _add_node(server: viser.ViserServer, name: str, node, color: tuple[int, int, int],
              opacity: float | None) -> object:
    if node.shape == "sphere":
        return server.scene.add_icosphere(name, radius=node.size_m[0], color=color, opacity=opacity)
    return server.scene.add_box(name, color=color, dimensions=node.size_m, opacity=opacity)


def _refuse_sharing(server: viser.ViserServer) -> None:
    """No share button and no handler for a client's share request (a public tunnel)."""
    server.gui.configure_theme(show_share_button=False, show_logo=False)
    for message in (viser_messages.ShareUrlRequest, viser_messages.ShareUrlDisconnect):
        server._websock_server.unregister_handler(message)  # noqa: SLF001 (viser registers them unconditionally)


class ViewerSession:
    """A replay on its own ViserServer; `on_clients(count)` hears every connect and disconnect."""

    def __init__(self, replay: Replay, on_clients: Callable[[int], None]) -> None:
        self.replay = replay
        self._on_clients = on_clients
        self._clients = 0
        self._lock = threading.Lock()
        self.server = viser.ViserServer(host=LOOPBACK, port=0, label="RegenLab", verbose=False)
        _refuse_sharing(self.server)
        self.port = int(self.server.get_port())
        self.cursor_s = 0.0
        self.playing = False
        self.speed = 1.0
        self.frame = -1
        self.frames_sent = 0
        self._build_scene()
        self._build_gui()
        self.server.on_client_connect(lambda _client: self._count(+1))
        self.server.on_client_disconnect(lambda _client: self._count(-1))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viewer-playback", daemon=True)
        self.show_frame(0)
        self._thread.start()

    # --- scene -----------------------------------------------------------------------------

    def _build_scene(self) -> None:
        scene, replay = self.server.scene, self.replay
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=3.0, height=3.0, cell_size=0.1, position=(0.0, 0.0, 0.0))
        self.server.initial_camera.position = (0.2, -2.2, 0.75)
        self.server.initial_camera.look_at = (0.1, 0.0, 0.55)
        scene.add_frame("/leg", show_axes=False)
        scene.add_frame("/leg/actuator", show_axes=False)
        self._leg = [_add_node(self.server, f"/leg/{node.name}", node, node.color_rgb, None) for node in replay.leg.nodes]
        self._actuator = [handle for handle, node in zip(self._leg, replay.leg.nodes)
                          if node.name.startswith(_ACTUATOR_PREFIX)]
        self._actuator_rgb: tuple[int, int, int] | None = None
        self._comparison: list[object] = []
        if replay.comparison is not None:
            scene.add_frame("/comparison", show_axes=False)
            scene.add_frame("/comparison/actuator", show_axes=False)
            self._comparison = [_add_node(self.server, f"/comparison/{node.name}", node, COMPARISON_RGB,
                                          COMPARISON_OPACITY) for node in replay.comparison.nodes]
        top = float(np.max(replay.leg.position_m[..., 2])) + 0.15
        self._label = scene.add_label("/phase", replay.phase[0], position=(0.0, 0.0, top))

    def _build_gui(self) -> None:
        gui, replay = self.server.gui, self.replay
        gui.add_markdown(f"**{replay.title}** · {replay.time_s[-1]:.2f} s")
        self._play = gui.add_button("Play")
        self._play.on_click(lambda _event: self.set_playing(not self.playing))
        self._slider = gui.add_slider("Stride [%]", min=0.0, max=100.0, step=0.1, initial_value=0.0)
        self._slider.on_update(self._slider_moved)
        self._speed = gui.add_slider("Speed [×]", min=SPEEDS[0], max=SPEEDS[1], step=0.1, initial_value=1.0)
        self._speed.on_update(lambda event: self.set_speed(float(event.target.value)) if event.client else None)
        self._phase = gui.add_text("Gait phase", initial_value=replay.phase[0], disabled=True)

    def _slider_moved(self, event) -> None:
        if event.client is None:  # the playback moved it: no echo
            return
        self.seek(float(event.target.value) / 100.0 * self.duration_s)

    # --- playback --------------------------------------------------------------------------

    @property
    def duration_s(self) -> float:
        return float(self.replay.time_s[-1])

    def set_playing(self, playing: bool) -> None:
        self.playing = playing
        self._play.label = "Pause" if playing else "Play"

    def set_speed(self, speed: float) -> None:
        self.speed = float(np.clip(speed, *SPEEDS))

    def seek(self, time_s: float) -> None:
        """Move the cursor to `time_s` into the stride [s] and show that frame."""
        self.cursor_s = float(np.clip(time_s, 0.0, self.duration_s))
        self.show_frame(self._frame_at(self.cursor_s))

    def _frame_at(self, time_s: float) -> int:
        return int(np.clip(np.searchsorted(self.replay.time_s, time_s), 0, self.replay.frames - 1))

    def show_frame(self, frame: int) -> None:
        """Pose every node at `frame`, colour the actuator by the sign of P_E (5.3), label the phase."""
        replay = self.replay
        with self.server.atomic():
            _pose(self._leg, replay.leg, frame)
            if replay.comparison is not None:
                _pose(self._comparison, replay.comparison, frame)
            power = replay.electrical_power_w[frame]
            rgb = REGENERATING_RGB if power < 0 else CONSUMING_RGB if power >= 0 else None
            if rgb is not None and rgb != self._actuator_rgb:
                for handle in self._actuator:
                    handle.color = rgb
                self._actuator_rgb = rgb
            if frame != self.frame and replay.phase[frame] != self._label.text:
                self._label.text = replay.phase[frame]
                self._phase.value = replay.phase[frame]
            self._slider.value = round(100.0 * self.cursor_s / self.duration_s, 1)
        self.frame = frame
        self.frames_sent += 1

    def _run(self) -> None:
        """Advance the cursor by the elapsed time × speed at every tick of a fixed schedule (a late
        tick does not push the later ones back)."""
        period_s = 1.0 / FRAME_RATE_HZ
        last = next_tick = time.monotonic()
        while not self._stop.wait(max(0.0, next_tick - time.monotonic())):
            now = time.monotonic()
            next_tick = max(next_tick + period_s, now - period_s)
            if self.playing:
                self.cursor_s = (self.cursor_s + (now - last) * self.speed) % self.duration_s
                self.show_frame(self._frame_at(self.cursor_s))
            last = now

    # --- lifecycle -------------------------------------------------------------------------

    @property
    def clients(self) -> int:
        return self._clients

    def _count(self, change: int) -> None:
        with self._lock:
            self._clients += change
            count = self._clients
        self._on_clients(count)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.server.stop()


def _pose(handles: list[object], track: LegTrack, frame: int) -> None:
    for k, handle in enumerate(handles):
        handle.position = track.position_m[frame, k]
        handle.wxyz = track.wxyz[frame, k]
