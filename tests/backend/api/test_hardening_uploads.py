"""Issue 14, hardening: slow senders cannot hold the upload slots, a lying WAV is refused.

Attacks through the real server, with the pace settings shrunk to seconds
(``AXISWATCH_UPLOAD_RATE_WINDOW_S`` 1 s, ``..._MIN_RATE_BYTES_S`` 1000, ``..._DEADLINE_S``
4 s) so each test takes seconds, not the defaults' minutes.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import struct
import threading
import time
from collections.abc import Iterator

import httpx
import pytest
from fastapi import HTTPException
from starlette.types import Message, Receive, Scope, Send

from backend.api.admission import BodyPace
from tests.backend.api.test_uploads import db_counts, npy_bytes
from tests.conftest import Server, start_server

MIN_RATE = 1000  # bytes/s
DEADLINE_S = 4.0
SLOT_WAIT_S = 10.0  # what the normal upload would wait for a slot before its 503


@pytest.fixture(scope="module")
def paced(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(
        tmp_path_factory.mktemp("paced") / "data",
        env={
            "AXISWATCH_UPLOAD_MIN_RATE_BYTES_S": str(MIN_RATE),
            "AXISWATCH_UPLOAD_RATE_WINDOW_S": "1",
            "AXISWATCH_UPLOAD_DEADLINE_S": str(DEADLINE_S),
            "AXISWATCH_UPLOAD_SLOT_WAIT_S": str(SLOT_WAIT_S),
        },
    )
    yield srv
    srv.stop()


def open_upload(server: Server, content_length: int) -> socket.socket:
    """An upload whose headers and first multipart bytes are sent; the body follows later.

    The declared length is small (under ``large_upload_bytes``), so it takes one of the 16
    general slots that every small upload needs."""
    host, port = server.url.removeprefix("http://").split(":")
    with server.client("engineer") as c:
        cookie = "; ".join(f"{k}={v}" for k, v in c.cookies.items())
        csrf = c.headers["X-CSRF-Token"]
    s = socket.create_connection((host, int(port)))
    s.sendall(
        (
            f"POST /api/v1/uploads HTTP/1.1\r\nHost: {host}:{port}\r\n"
            f"Cookie: {cookie}\r\nX-CSRF-Token: {csrf}\r\n"
            "Content-Type: multipart/form-data; boundary=b\r\n"
            f"Content-Length: {content_length}\r\n\r\n"
            '--b\r\nContent-Disposition: form-data; name="file"; filename="x.npy"\r\n\r\n'
        ).encode()
    )
    return s


def reply(s: socket.socket, timeout_s: float = 10.0) -> tuple[int, dict, bool]:
    """(status, JSON body, whether the server then closed the connection)."""
    s.settimeout(timeout_s)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = next(
        int(line.split(b":", 1)[1])
        for line in head.split(b"\r\n")
        if line.lower().startswith(b"content-length:")
    )
    while len(body) < length:
        body += s.recv(65536)
    s.settimeout(2.0)
    try:
        closed = s.recv(1) == b""
    except ConnectionResetError:  # closed while the sender still wrote: the kernel answers RST
        closed = True
    except TimeoutError:
        closed = False
    return int(head.split(b" ", 2)[1]), json.loads(body[:length]), closed


def trickle(sockets: list[socket.socket], stop: threading.Event, every_s: float, n: int) -> None:
    """Send ``n`` bytes to each socket every ``every_s`` until stopped (or it is closed)."""
    while not stop.wait(every_s):
        for s in sockets:
            with contextlib.suppress(OSError):  # cut off already
                s.sendall(b"\0" * n)


def test_slow_senders_are_cut_off_and_a_normal_upload_gets_through(paced: Server) -> None:
    """20 clients sending 1 byte/s: before, they held all 16 slots and the normal upload
    waited its whole slot wait for a 503; now each is cut off after one window below the
    minimum rate and the normal upload is stored at once."""
    before = db_counts(paced)
    slow = [open_upload(paced, 1_000_000) for _ in range(20)]
    stop = threading.Event()
    sender = threading.Thread(target=trickle, args=(slow, stop, 1.0, 1), daemon=True)
    sender.start()
    try:
        time.sleep(0.5)  # 16 receiving, 4 waiting for a slot
        started = time.monotonic()
        with paced.client("engineer", timeout=60) as c:
            normal = c.post(
                "/api/v1/uploads",
                data={"machine": "GEISS", "sample_rate_hz": "1e6"},
                files={"file": ("normal.npy", npy_bytes(1401))},
            )
        took = time.monotonic() - started
        assert normal.status_code == 201, normal.text
        assert took < SLOT_WAIT_S / 2, f"the normal upload took {took:.1f} s"
        replies = [reply(s) for s in slow]
    finally:
        stop.set()
        sender.join()
        for s in slow:
            s.close()
    for status, body, closed in replies:
        assert status == 408, body
        assert "too slow" in body["detail"] and f"{MIN_RATE} bytes/s" in body["detail"]
        assert "AXISWATCH_UPLOAD_MIN_RATE_BYTES_S" in body["detail"] and body["field"] is None
        assert closed  # the unread rest of the body is not parsed as a next request
    assert db_counts(paced)[0] == before[0] + 1  # only the normal upload
    assert list(paced.spool_dir.glob("*.part")) == []
    assert "Traceback" not in paced.log()


def test_a_sender_above_the_minimum_rate_is_cut_off_at_the_deadline(paced: Server) -> None:
    """4000 bytes/s passes the rate check, but 1 MB would hold a slot for 250 s."""
    s = open_upload(paced, 1_000_000)
    stop = threading.Event()
    sender = threading.Thread(target=trickle, args=([s], stop, 0.1, 400), daemon=True)
    started = time.monotonic()
    sender.start()
    try:
        status, body, closed = reply(s, timeout_s=3 * DEADLINE_S)
        took = time.monotonic() - started
    finally:
        stop.set()
        sender.join()
        s.close()
    assert status == 408, body
    assert f"not complete {DEADLINE_S:g} s after it started" in body["detail"]
    assert "AXISWATCH_UPLOAD_DEADLINE_S" in body["detail"] and closed
    assert DEADLINE_S - 0.5 < took < DEADLINE_S + 3
    assert list(paced.spool_dir.glob("*.part")) == []


def test_a_slow_json_body_is_cut_off_too(paced: Server) -> None:
    """The pace applies to every request body, e.g. a login trickled a byte a second."""
    host, port = paced.url.removeprefix("http://").split(":")
    s = socket.create_connection((host, int(port)))
    try:
        s.sendall(
            (
                f"POST /api/v1/auth/login HTTP/1.1\r\nHost: {host}:{port}\r\n"
                "Content-Type: application/json\r\nContent-Length: 60\r\n\r\n{"
            ).encode()
        )
        status, body, closed = reply(s)
    finally:
        s.close()
    assert status == 408 and "too slow" in body["detail"] and closed


def wav_claiming(declared: int, data: bytes) -> bytes:
    """A 16-bit mono PCM WAV whose data chunk declares ``declared`` bytes, holding ``data``."""
    fmt = struct.pack("<HHIIHH", 1, 1, 1_000_000, 2_000_000, 2, 16)
    chunks = b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", declared)
    return b"RIFF" + struct.pack("<I", 4 + len(chunks) + declared) + b"WAVE" + chunks + data


def test_a_wav_declaring_more_data_than_it_holds_is_422_and_stores_nothing(
    paced: Server,
) -> None:
    """libsndfile reads such a file without complaint (the frames that are there)."""
    before = db_counts(paced)
    with paced.client("engineer") as c:
        lying = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS"},
            files={"file": ("short.wav", wav_claiming(2_000_000, b"\x01\x00" * 500))},
        )
        honest = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS"},
            files={"file": ("whole.wav", wav_claiming(1000, b"\x01\x00" * 500))},
        )
    assert lying.status_code == 422, lying.text
    detail = lying.json()["detail"]
    assert "declares 2000000 bytes" in detail and "holds 1000" in detail, detail
    assert lying.json()["field"] == "file"
    assert honest.status_code == 201, honest.text  # the check does not refuse whole files
    assert db_counts(paced)[0] == before[0] + 1
    assert list(paced.spool_dir.glob("*.part")) == []


def test_a_normal_upload_passes_the_tight_pace(paced: Server) -> None:
    with httpx.Client(timeout=30) as plain, paced.client("engineer") as c:
        assert plain.get(paced.url + "/api/v1/health").status_code == 200
        ok = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "sample_rate_hz": "1e6"},
            files={"file": ("ok.npy", npy_bytes(1402, n=200_000))},  # 800 kB
        )
    assert ok.status_code == 201, ok.text


def paced_read(server_pause_s: float, sender_pause_s: float) -> int:
    """Read a 5-chunk body through :class:`BodyPace` (1000 bytes/s over 50 ms windows),
    pausing between reads (the server's time) or inside them (the sender's); the status."""

    async def run() -> int:
        chunks = [b"x" * 10] * 5  # 10 bytes per read: 200 bytes/s if a read took 50 ms

        async def receive() -> Message:
            await asyncio.sleep(sender_pause_s)
            return {"type": "http.request", "body": chunks.pop(), "more_body": bool(chunks)}

        async def app(scope: Scope, receive: Receive, send: Send) -> None:
            more = True
            while more:
                more = (await receive())["more_body"]
                await asyncio.sleep(server_pause_s)

        async def send_nothing(message: Message) -> None:
            raise AssertionError("nothing is sent")

        pace = BodyPace(app, min_rate_bytes_s=1000, window_s=0.05, deadline_s=10.0)
        try:
            await pace({"type": "http"}, receive, send_nothing)
        except HTTPException as exc:
            return exc.status_code
        return 200

    return asyncio.run(run())


def test_only_the_time_spent_waiting_for_the_sender_counts() -> None:
    assert paced_read(server_pause_s=0.06, sender_pause_s=0.0) == 200  # a busy server
    assert paced_read(server_pause_s=0.0, sender_pause_s=0.06) == 408  # a slow sender
