"""Issue 14, hardening: requests for a Host the server is not configured for are refused.

A DNS-rebinding page (its own name re-pointed at 127.0.0.1) could read a ``--local-viewer``
server: same-origin for the browser, and every request comes from loopback. Its requests
carry its own name in ``Host``; that is what the server now refuses.
"""

from __future__ import annotations

import base64
import os
import socket
from collections.abc import Iterator

import httpx
import pytest
import viser

from backend.api.hosts import allowed, host_name
from backend.settings import Settings
from tests.conftest import Server, start_server


@pytest.fixture(scope="module")
def local_viewer(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(
        tmp_path_factory.mktemp("hosts") / "data",
        env={
            "AXISWATCH_LOCAL_VIEWER": "1",
            "AXISWATCH_ALLOWED_HOSTS": "axiswatch.plant.example, *.lab.example",
        },
    )
    yield srv
    srv.stop()


def get(server: Server, host: str, path: str = "/api/v1/machines") -> httpx.Response:
    return httpx.get(server.url + path, headers={"Host": host}, timeout=30)


def test_a_rebinding_page_cannot_read_a_local_viewer_server(local_viewer: Server) -> None:
    port = local_viewer.url.rsplit(":", 1)[1]
    refused = get(local_viewer, f"rebind.attacker.example:{port}")
    assert refused.status_code == 400, refused.text
    body = refused.json()
    assert f"'rebind.attacker.example:{port}'" in body["detail"]
    assert "AXISWATCH_ALLOWED_HOSTS" in body["detail"] and body["field"] is None
    assert "GEISS" not in refused.text
    for page in ("/", "/api/v1/health", "/viser/"):  # the dashboard and the 3D view too
        assert get(local_viewer, f"rebind.attacker.example:{port}", page).status_code == 400
    assert get(local_viewer, "lab.example").status_code == 400  # "*.lab.example": subdomains


@pytest.mark.parametrize(
    "host", ["127.0.0.1:{port}", "localhost:{port}", "[::1]:{port}", "axiswatch.plant.example",
             "AXISWATCH.plant.example:443", "x.lab.example"],
)  # fmt: skip
def test_configured_and_loopback_hosts_are_served(local_viewer: Server, host: str) -> None:
    port = local_viewer.url.rsplit(":", 1)[1]
    response = get(local_viewer, host.format(port=port))
    assert response.status_code == 200, response.text
    assert any(m["name"] == "GEISS" for m in response.json())


def websocket_status(server: Server, host: str) -> str:
    """The status line answering a /viser websocket handshake sent with ``Host: host``."""
    address, port = server.url.removeprefix("http://").split(":")
    key = base64.b64encode(os.urandom(16)).decode()
    with socket.create_connection((address, int(port)), timeout=30) as s:
        s.sendall(
            (
                f"GET /viser HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                f"Sec-WebSocket-Protocol: viser-v{viser.__version__}\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        return s.recv(4096).decode(errors="replace").splitlines()[0]


def test_the_viewer_websocket_refuses_a_foreign_host(local_viewer: Server) -> None:
    port = local_viewer.url.rsplit(":", 1)[1]
    assert " 403 " in websocket_status(local_viewer, f"rebind.attacker.example:{port}")
    assert " 101 " in websocket_status(local_viewer, f"127.0.0.1:{port}")  # the local viewer


def test_the_default_is_the_bind_address_and_loopback() -> None:
    assert Settings(host="192.168.7.20").allowed_host_list == [
        "192.168.7.20",
        "localhost",
        "127.0.0.1",
        "::1",
    ]
    # A configured list replaces the bind address; loopback names stay (healthchecks).
    configured = Settings(host="0.0.0.0", allowed_hosts="AxisWatch, *.plant.example")
    assert configured.allowed_host_list == [
        "axiswatch",
        "*.plant.example",
        "localhost",
        "127.0.0.1",
        "::1",
    ]


@pytest.mark.parametrize(
    ("header", "name"),
    [
        ("example.org", "example.org"),
        ("Example.ORG:8000", "example.org"),
        ("[::1]:8000", "::1"),
        ("[::1]", "::1"),
        ("127.0.0.1:8000", "127.0.0.1"),
        ("example.org:x", "example.org:x"),  # not a port: kept whole, so matches nothing
    ],
)
def test_host_name_drops_the_port(header: str, name: str) -> None:
    assert host_name(header) == name


def test_wildcards_match_subdomains_only() -> None:
    assert allowed("a.plant.example", ["*.plant.example"])
    assert allowed("a.b.plant.example", ["*.plant.example"])
    assert not allowed("plant.example", ["*.plant.example"])
    assert not allowed("evilplant.example", ["*.plant.example"])
    assert allowed("anything", ["*"])
