"""The viser server of the 3D view: lifecycle, playback clock, GUI and recordings.

viser runs its own thread and asyncio loop (HTTP client + websocket on one port); it is not
an ASGI app. The app starts one :class:`Viewer` in its lifespan, bound to 127.0.0.1, and
proxies the websocket on its own origin (``backend.api.routes.viewer``).
"""

from __future__ import annotations

import json
import logging
import re
import socket
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from backend.viewer import geometry as g
from backend.viewer import scene as sc
from backend.viewer.animation import Animation

log = logging.getLogger("axiswatch.viewer")

SPEEDS = ("0.25", "0.5", "1", "2", "4")
RECORD_FPS = 30.0
RECORD_MAX_FRAMES = 3600  # 2 min at 30 fps; longer motions are sped up to fit
_NAME = re.compile(r"^[A-Za-z0-9_.-]+\.viser$")


@dataclass
class Playback:
    """The shared playback clock (one scene for every viewer)."""

    playing: bool = False
    t: float = 0.0
    speed: float = 1.0


def port_is_free(host: str, port: int) -> bool:
    """True when nothing listens on ``host:port`` any more (checked by binding it)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class Viewer:
    """One live viser scene of the GEISS gantry plus a private one for recordings.

    Parameters
    ----------
    recordings_dir
        Where ``.viser`` recordings are written (created on start).
    host, port
        Bind address of viser's own server; port 0 lets the OS choose (the real port is
        logged and reported by :attr:`port`).
    rate_hz
        Frame rate of the live playback clock, Hz.
    """

    def __init__(
        self, recordings_dir: Path, host: str = "127.0.0.1", port: int = 0, rate_hz: float = 20.0
    ) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be > 0")
        self.recordings_dir = recordings_dir
        self.host = host
        self.requested_port = port
        self.rate_hz = rate_hz
        self.playback = Playback()
        self.animation: Animation | None = None
        self.health: dict[str, str] = {}
        self._server: Any = None
        self._handles: sc.SceneHandles | None = None
        self._gui: dict[str, Any] = {}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._port: int | None = None
        self.frames_sent = 0

    # lifecycle -------------------------------------------------------------------------
    @property
    def port(self) -> int | None:
        """The port viser really bound (None before start / after stop)."""
        return self._port

    @property
    def version(self) -> str:
        import viser

        return str(viser.__version__)

    def start(self) -> int:
        import viser

        self.recordings_dir.mkdir(parents=True, exist_ok=True)
        server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        self._server = server
        self._port = int(server.get_port())
        if self.requested_port and self._port != self.requested_port:
            log.warning("viser port %d was busy; viser took %d", self.requested_port, self._port)
        server.gui.configure_theme(
            show_share_button=False,
            control_width="small",
            brand_color=(11, 107, 203),
        )
        with server.atomic():
            self._handles = sc.build(server.scene)
        server.initial_camera.position = (3.4, -3.9, 2.9)
        server.initial_camera.look_at = (0.0, 0.0, 1.0)
        self._build_gui(server)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="viewer-playback", daemon=True)
        self._thread.start()
        log.info("3D viewer (viser %s) listening on %s:%d", self.version, self.host, self._port)
        return self._port

    def stop(self) -> None:
        """Stop the playback thread and viser; the port is free when this returns."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        if self._server is not None:
            port = self._port
            self._server.stop()
            self._server = None
            self._port = None
            if port is not None:
                deadline = time.monotonic() + 5.0
                while not port_is_free(self.host, port) and time.monotonic() < deadline:
                    time.sleep(0.05)
                log.info(
                    "3D viewer stopped, port %d %s",
                    port,
                    "freed" if port_is_free(self.host, port) else "STILL BUSY",
                )

    # state -----------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        with self._lock:
            a = self.animation
            return {
                "running": self._server is not None,
                "port": self._port,
                "viser_version": self.version,
                "nodes": list(self._handles.names) if self._handles else [],
                "gantry_nodes": list(sc.GANTRY_NODES),
                "health": {axis: self.health.get(axis, "unknown") for axis in g.LINEAR_AXES},
                "animation": None
                if a is None
                else {
                    "label": a.label,
                    "duration_s": a.duration,
                    "axes": sorted(a.axes),
                    "n": int(a.t.size),
                    "ae_hits": len(a.hits),
                },
                "playback": {
                    "playing": self.playback.playing,
                    "t_s": self.playback.t,
                    "speed": self.playback.speed,
                },
                "pose": g.home() if a is None else {**g.home(), **a.at(self.playback.t)},
                "frames_sent": self.frames_sent,
            }

    def load(self, animation: Animation, *, play: bool = True) -> None:
        """Show ``animation`` (replacing the previous one) and start it from t = 0."""
        server = self._require()
        with self._lock:
            self.animation = animation
            self.playback.t = 0.0
            self.playback.playing = play
            assert self._handles is not None
            with server.atomic():
                sc.set_hits(server.scene, self._handles, animation.hits)
                sc.apply_pose(self._handles, animation.at(0.0))
            self._sync_gui()

    def control(
        self, *, playing: bool | None = None, t_s: float | None = None, speed: float | None = None
    ) -> None:
        """Play/pause, scrub to ``t_s`` (s) and set the speed factor."""
        server = self._require()
        with self._lock:
            if speed is not None:
                if not 0.01 <= speed <= 100.0:
                    raise ValueError("speed must be between 0.01 and 100")
                self.playback.speed = speed
            if playing is not None:
                self.playback.playing = playing
            if t_s is not None:
                duration = self.animation.duration if self.animation else 0.0
                self.playback.t = min(max(t_s, 0.0), duration)
                self._apply(server)
            self._sync_gui()

    def set_health(self, classes: dict[str, str]) -> None:
        server = self._require()
        with self._lock:
            self.health.update(classes)
            assert self._handles is not None
            with server.atomic():
                sc.set_health(self._handles, self.health)

    # recordings ------------------------------------------------------------------------
    def record(self, animation: Animation, name_hint: str) -> dict[str, Any]:
        """Write ``animation`` as a ``.viser`` file (played by the client without a socket).

        A private viser server holds a scene identical to the live one; its serializer
        records one frame per ``1 / RECORD_FPS`` s.
        """
        import viser

        frames = animation.frame_times(RECORD_FPS, RECORD_MAX_FRAMES)
        dt = animation.duration / max(frames.size - 1, 1) if frames.size > 1 else 1 / RECORD_FPS
        studio = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            studio.gui.configure_theme(show_share_button=False)
            studio.initial_camera.position = (3.4, -3.9, 2.9)
            studio.initial_camera.look_at = (0.0, 0.0, 1.0)
            handles = sc.build(studio.scene)
            sc.set_health(handles, self.health)
            sc.set_hits(studio.scene, handles, animation.hits)
            serializer = studio.get_scene_serializer()
            for t in frames:
                sc.apply_pose(handles, animation.at(float(t)))
                serializer.insert_sleep(min(dt, 1.0))
            data = serializer.serialize()
        finally:
            studio.stop()
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
        slug = re.sub(r"[^A-Za-z0-9_-]+", "-", name_hint).strip("-")[:60] or "motion"
        name = f"{stamp}-{slug}.viser"
        path = self.recordings_dir / name
        path.write_bytes(data)
        meta = {
            "name": name,
            "label": animation.label,
            "duration_s": animation.duration,
            "frames": int(frames.size),
            "size_bytes": len(data),
            "created_at": datetime.now(UTC).isoformat().replace("+00:00", "Z"),
        }
        path.with_suffix(".json").write_text(json.dumps(meta))
        return meta

    def recordings(self) -> list[dict[str, Any]]:
        """Recordings on disk, newest first."""
        out = []
        for meta_path in sorted(self.recordings_dir.glob("*.json"), reverse=True):
            try:
                meta = json.loads(meta_path.read_text())
            except (OSError, ValueError):
                continue
            if (self.recordings_dir / str(meta.get("name"))).is_file():
                out.append(meta)
        return out

    def recording_path(self, name: str) -> Path | None:
        """The file of recording ``name``, or None (names are checked: no path tricks)."""
        if not _NAME.match(name):
            return None
        path = self.recordings_dir / name
        return path if path.is_file() else None

    # internals -------------------------------------------------------------------------
    def _require(self) -> Any:
        if self._server is None:
            raise RuntimeError("the 3D viewer is not running")
        return self._server

    def _apply(self, server: Any) -> None:
        if self.animation is None or self._handles is None:
            return
        with server.atomic():
            sc.apply_pose(self._handles, self.animation.at(self.playback.t))
        self.frames_sent += 1

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        last = time.monotonic()
        while not self._stop.wait(period):
            now = time.monotonic()
            dt, last = now - last, now
            with self._lock:
                server, a = self._server, self.animation
                if server is None or a is None or not self.playback.playing:
                    continue
                t = self.playback.t + dt * self.playback.speed
                self.playback.t = t % a.duration if a.duration > 0 else 0.0
                self._apply(server)
                slider = self._gui.get("time")
                if slider is not None:
                    slider.value = round(self.playback.t, 2)

    def _build_gui(self, server: Any) -> None:
        gui = server.gui
        self._gui["title"] = gui.add_markdown("**GEISS gantry** — no motion loaded")
        play = gui.add_button("Play / pause")
        time_slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
        speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
        self._gui.update(play=play, time=time_slider, speed=speed)

        @play.on_click
        def _(_: Any) -> None:
            self.control(playing=not self.playback.playing)

        @time_slider.on_update
        def _(event: Any) -> None:
            if event.client is not None:  # a person scrubbed; our own updates have no client
                self.control(t_s=float(time_slider.value), playing=False)

        @speed.on_update
        def _(event: Any) -> None:
            if event.client is not None:
                self.control(speed=float(speed.value))

    def _sync_gui(self) -> None:
        if not self._gui:
            return
        a = self.animation
        if a is not None:
            self._gui["title"].content = f"**{a.label}** — {a.duration:.2f} s"
            self._gui["time"].max = max(a.duration, 0.01)
        self._gui["time"].value = round(self.playback.t, 2)
        speed = f"{self.playback.speed:g}"
        if speed in SPEEDS:
            self._gui["speed"].value = speed
