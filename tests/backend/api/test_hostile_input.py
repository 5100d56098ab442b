"""Hostile and malformed requests: each a 4xx with a message, never a 5xx or a hang, and
nothing half-stored. Also back-pressure (503 + Retry-After) and slow clients (408)."""

from __future__ import annotations

import io
import socket
import time
import zlib
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
import scipy.io

from tests.backend.api.test_uploads import db_counts, npy_bytes
from tests.conftest import Server, start_server


def mat_bomb() -> bytes:
    """A MATLAB v5 file whose one compressed element inflates to ~800 MB of zeros."""
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"tpd": np.zeros(16)}, do_compression=True)
    header = buf.getvalue()[:128]
    # miCOMPRESSED (15) element holding a miMATRIX that claims a 1e8-element double array.
    inner = io.BytesIO()
    raw = np.zeros(100_000_000 // 8, dtype=np.float64).tobytes()  # 100 MB of zeros
    inner.write(raw)
    payload = zlib.compress(inner.getvalue(), 9)
    return header + np.array([15, len(payload)], dtype="<u4").tobytes() + payload


def post(
    client: httpx.Client, content: bytes, filename: str = "f.bin", **fields: str
) -> httpx.Response:
    return client.post(
        "/api/v1/uploads", data={"machine": "GEISS", **fields}, files={"file": (filename, content)}
    )


@pytest.mark.parametrize(
    ("name", "make", "filename"),
    [
        ("compressed .mat bomb", mat_bomb, "bomb.mat"),
        ("path traversal name", lambda: b"TDSm" + b"\x00" * 40, "../../etc/passwd"),
        ("truncated .npy", lambda: npy_bytes(42)[:200], "t.npy"),
        (
            "XML bomb (entities)",
            lambda: (
                b'<?xml version="1.0"?><!DOCTYPE t [<!ENTITY a "aaaa">'
                b'<!ENTITY b "&a;&a;&a;&a;">]>'
                b'<traceSession version="01.00.03.02">&b;</traceSession>'
            ),
            "bomb.xml",
        ),
        ("binary noise as .csv", lambda: bytes(range(256)) * 100, "x.csv"),
    ],
)
def test_hostile_files_are_4xx_and_store_nothing(
    client: httpx.Client, server: Server, name: str, make, filename: str
) -> None:
    before = db_counts(server)
    response = post(client, make(), filename, sample_rate_hz="1000000")
    assert 400 <= response.status_code < 500, (name, response.status_code, response.text)
    assert response.json()["detail"], name
    assert db_counts(server) == before, name
    assert list(server.spool_dir.glob("*.part")) == []


def test_nul_in_the_file_name_is_refused(client: httpx.Client, server: Server) -> None:
    """Sent raw: httpx would percent-encode the NUL in the Content-Disposition header."""
    before = db_counts(server)
    body = (
        b'--b\r\nContent-Disposition: form-data; name="machine"\r\n\r\nGEISS\r\n'
        b'--b\r\nContent-Disposition: form-data; name="sample_rate_hz"\r\n\r\n1e6\r\n'
        b'--b\r\nContent-Disposition: form-data; name="file"; filename="a\x00b.npy"\r\n'
        b"\r\n" + npy_bytes(41) + b"\r\n--b--\r\n"
    )
    response = client.post(
        "/api/v1/uploads", content=body, headers={"Content-Type": "multipart/form-data; boundary=b"}
    )
    assert response.status_code == 422, response.text
    assert "control characters" in response.json()["detail"]
    assert db_counts(server) == before


def test_ten_thousand_parts_are_refused(client: httpx.Client, server: Server) -> None:
    before = db_counts(server)
    fields = [(f"f{i}", "x") for i in range(10_000)]
    response = client.post(
        "/api/v1/uploads", data=dict(fields), files={"file": ("a.npy", npy_bytes(43))}
    )
    assert response.status_code == 422
    assert "too many form fields" in response.json()["detail"]
    assert db_counts(server) == before


def test_huge_headers_are_refused(server: Server) -> None:
    """uvicorn's HTTP parser drops a request whose headers pass its 16 KiB limit: a 4xx or
    a closed connection, never a 5xx or a hang."""
    with server.client() as c:
        try:
            status = c.get(
                "/api/v1/machines", headers={"X-Junk": "a" * 200_000}, timeout=10
            ).status_code
        except httpx.TransportError:  # connection closed by the server
            status = None
        assert status is None or 400 <= status < 500
        assert c.get("/api/v1/machines").status_code == 200  # and the server carries on


def test_form_field_too_long(client: httpx.Client) -> None:
    response = post(client, npy_bytes(44), "a.npy", label="x" * 10_000)
    assert response.status_code == 422 and "label" in response.json()["detail"]


@pytest.fixture(scope="module")
def tight_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(
        tmp_path_factory.mktemp("tight") / "data",
        demo=False,
        env={
            "AXISWATCH_MAX_CONCURRENT_UPLOADS": "1",
            "AXISWATCH_UPLOAD_IDLE_TIMEOUT_S": "2",
            "AXISWATCH_UPLOAD_SLOT_WAIT_S": "0",  # refuse at once, do not queue
        },
    )
    yield srv
    srv.stop()


def _raw_upload_start(server: Server) -> socket.socket:
    """Open an upload whose body never arrives (a stalled shop-floor link)."""
    host, port = server.url.removeprefix("http://").split(":")
    with server.client("engineer") as c:
        cookie = "; ".join(f"{k}={v}" for k, v in c.cookies.items())
        csrf = c.headers["X-CSRF-Token"]
    s = socket.create_connection((host, int(port)))
    s.sendall(
        (
            f"POST /api/v1/uploads HTTP/1.1\r\nHost: {host}:{port}\r\n"
            f"Cookie: {cookie}\r\nX-CSRF-Token: {csrf}\r\n"
            "Content-Type: multipart/form-data; boundary=b\r\nContent-Length: 100000\r\n\r\n"
            "--b\r\n"
        ).encode()
    )
    return s


def test_back_pressure_and_slow_clients(tight_server: Server) -> None:
    stalled = _raw_upload_start(tight_server)
    try:
        time.sleep(0.5)
        with tight_server.client("engineer") as c:
            busy = post(c, npy_bytes(45), "a.npy", sample_rate_hz="1e6")
        assert busy.status_code == 503
        assert busy.headers["retry-after"] == "5"
        stalled.settimeout(10)
        reply = stalled.recv(4096).decode(errors="replace")
        assert " 408 " in reply.splitlines()[0], reply[:200]  # cut off after 2 s of silence
    finally:
        stalled.close()
    with tight_server.client("engineer") as c:
        assert post(
            c, npy_bytes(46), "a.npy", machine="GEISS", sample_rate_hz="1e6"
        ).status_code in (201, 422)  # admitted again
