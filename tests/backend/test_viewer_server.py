"""The viser server's lifecycle: it binds 127.0.0.1, records, and frees its port on stop."""

from __future__ import annotations

import socket
from pathlib import Path

import httpx
import numpy as np

from backend.viewer import Viewer, from_columns, port_is_free
from tests.conftest import start_server


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_viewer_plays_records_and_frees_its_port(tmp_path: Path) -> None:
    viewer = Viewer(tmp_path / "rec", rate_hz=50)
    port = viewer.start()
    try:
        assert _listening(port)
        t = np.linspace(0, 2, 201)
        motion = from_columns("sine", t, {"X": 1.0 + 0.5 * np.sin(t)})
        viewer.load(motion)
        viewer.control(speed=4.0)
        meta = viewer.record(motion, "sine / test")
        assert meta["frames"] == 61 and meta["size_bytes"] > 1000
        assert viewer.recording_path(meta["name"]) is not None
        assert viewer.recording_path("../x.viser") is None
        assert [r["name"] for r in viewer.recordings()] == [meta["name"]]
        viewer.control(t_s=1.5, playing=False)
        assert abs(viewer.state()["pose"]["X"] - (1.0 + 0.5 * np.sin(1.5))) < 1e-9
    finally:
        viewer.stop()
    assert viewer.port is None
    assert port_is_free("127.0.0.1", port)


def test_stopping_the_app_frees_the_viser_port(tmp_path: Path) -> None:
    server = start_server(tmp_path / "data", demo=False)
    try:
        # Logged in where the server has logins (tests.conftest's Server.client), else plain.
        client = server.client() if hasattr(server, "client") else httpx.Client(base_url=server.url)
        with client:
            state = client.get("/api/v1/viewer", timeout=30).json()
        port = state["port"]
        assert _listening(port)
        assert f"listening on 127.0.0.1:{port}" in server.log()
    finally:
        server.stop()
    # uvicorn shuts down gracefully on SIGTERM, then re-raises the signal (exit -15).
    assert "Application shutdown complete" in server.log(), server.log()
    assert port_is_free("127.0.0.1", port)
    assert f"port {port} freed" in server.log()
