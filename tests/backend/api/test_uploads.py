"""Uploads through the real HTTP stack into the real SQLite file."""

from __future__ import annotations

import hashlib
import io
import sqlite3
import time
import wave
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.backend.stored import stored_content
from tests.conftest import Server


def npy_bytes(seed: int, n: int = 50_000) -> bytes:
    """A real .npy file (an AE-like record in volts)."""
    buf = io.BytesIO()
    np.save(buf, np.random.default_rng(seed).normal(0, 0.004, n).astype(np.float32))
    return buf.getvalue()


def wav_bytes(seed: int, n: int = 20_000) -> bytes:
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(48_000)
        w.writeframes(
            np.random.default_rng(seed).integers(-3000, 3000, n, dtype=np.int16).tobytes()
        )
    return buf.getvalue()


def db_counts(server: Server) -> tuple[int, int]:
    """(uploads rows, stored pieces of content: upload_chunks rows + blob files), read
    straight from the data directory."""
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    try:
        uploads = con.execute("SELECT count(*) FROM uploads").fetchone()[0]
        chunks = con.execute("SELECT count(*) FROM upload_chunks").fetchone()[0]
    finally:
        con.close()
    blobs = server.db_path.parent / "blobs"
    files = sum(1 for p in blobs.rglob("*") if p.is_file()) if blobs.exists() else 0
    return int(uploads), int(chunks) + files


def stored_bytes(server: Server, upload_id: int) -> bytes:
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    try:
        return stored_content(con, upload_id)
    finally:
        con.close()


def post(
    client: httpx.Client, content: bytes, filename: str = "capture.npy", **fields: str
) -> httpx.Response:
    data = {"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000", **fields}
    data = {k: v for k, v in data.items() if v is not None}
    return client.post("/api/v1/uploads", data=data, files={"file": (filename, content)})


def test_upload_is_stored_whole_and_its_sha256_matches(
    client: httpx.Client, server: Server
) -> None:
    content = npy_bytes(seed=101)
    response = post(
        client, content, direction="+", feed_mm_min="10000", recorded_at="2026-11-30T08:15:00Z"
    )
    assert response.status_code == 201, response.text
    body = response.json()
    digest = hashlib.sha256(content).hexdigest()
    assert body["sha256"] == digest
    assert body["kind"] == "npy"
    assert body["status"] == "queued"  # its AE features job
    # The bytes in the database file itself, not just what the API says.
    assert hashlib.sha256(stored_bytes(server, body["id"])).hexdigest() == digest
    assert client.get(f"/api/v1/uploads/{body['id']}/content").content == content
    listed = {u["id"]: u for u in client.get("/api/v1/uploads").json()}[body["id"]]
    assert listed["axis"] == "Y1"
    assert listed["direction"] == "+"
    assert listed["feed_mm_min"] == pytest.approx(10000)
    assert listed["recorded_at"].startswith("2026-11-30T08:15:00")
    assert listed["size_bytes"] == len(content)
    assert listed["is_demo"] is False


def test_identical_content_is_deduplicated(client: httpx.Client, server: Server) -> None:
    content = npy_bytes(seed=90817)  # processed fine (a 48 kHz WAV fails its features)
    first = post(client, content, filename="a.npy")
    assert first.status_code == 201
    before = db_counts(server)
    again = post(client, content, filename="renamed.npy")  # the name is not metadata
    assert again.status_code == 200
    assert again.json()["id"] == first.json()["id"]
    assert again.json()["kind"] == "npy"
    assert db_counts(server) == before
    # Other metadata with the same content: an offer to update the earlier upload, which
    # is kept as it was (not silently, as before, the old metadata kept for the new). A
    # failed earlier upload would be corrected instead: this one must have been processed.
    deadline = time.monotonic() + 90.0
    while (status := client.get(f"/api/v1/uploads/{first.json()['id']}").json()["status"]) in (
        "queued",
        "processing",
    ) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert status == "done", status
    other = post(client, content, filename="a.npy", axis="Y2")
    assert other.status_code == 409
    body = other.json()
    assert body["upload_id"] == first.json()["id"]
    assert body["differs"]["axis"][1] == "Y2"
    assert f"PATCH /api/v1/uploads/{body['upload_id']}" in body["detail"]
    assert db_counts(server) == before


def test_content_spanning_several_chunks_round_trips(client: httpx.Client, server: Server) -> None:
    content = npy_bytes(seed=5, n=700_000)  # 2.8 MB: three 1 MiB chunks
    response = post(client, content)
    assert response.status_code == 201
    assert stored_bytes(server, response.json()["id"]) == content


@pytest.mark.parametrize(
    ("fields", "field", "words"),
    [
        ({"machine": None}, "machine", "required"),
        ({"machine": ""}, "machine", "required"),
        ({"machine": "HERMLE"}, "machine", "unknown machine 'HERMLE'"),
        ({"axis": "Q"}, "axis", "unknown axis 'Q'"),
        ({"direction": "up"}, "direction", "'+' or '-'"),
        ({"feed_mm_min": "fast"}, "feed_mm_min", "not a number"),
        ({"feed_mm_min": "-5"}, "feed_mm_min", "must be in"),
        ({"recorded_at": "yesterday"}, "recorded_at", "ISO 8601"),
    ],
)
def test_bad_metadata_is_422_naming_the_field_and_stores_nothing(
    client: httpx.Client, server: Server, fields: dict[str, str | None], field: str, words: str
) -> None:
    before = db_counts(server)
    response = post(client, npy_bytes(seed=hash(field) % 1000 + 2000), **fields)  # type: ignore[arg-type]
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["field"] == field
    assert field in body["detail"]
    assert words in body["detail"]
    assert db_counts(server) == before
    assert list(server.spool_dir.glob("*.part")) == []


def test_missing_file_part_is_422(client: httpx.Client, server: Server) -> None:
    before = db_counts(server)
    response = client.post(
        "/api/v1/uploads", data={"machine": "GEISS"}, files={"other": ("x.npy", npy_bytes(3))}
    )
    assert response.status_code == 422
    assert response.json()["field"] == "file"
    assert db_counts(server) == before


def test_empty_file_is_422(client: httpx.Client, server: Server) -> None:
    before = db_counts(server)
    response = post(client, b"")
    assert response.status_code == 422
    assert "empty" in response.json()["detail"]
    assert db_counts(server) == before


def test_unknown_binary_is_415_listing_supported_formats(
    client: httpx.Client, server: Server
) -> None:
    before = db_counts(server)
    response = post(client, bytes(range(256)) * 64, filename="capture.csv")
    assert response.status_code == 415
    assert "not a supported format" in response.json()["detail"]
    assert "TDMS" in response.json()["detail"]
    assert db_counts(server) == before


def test_not_multipart_is_415(client: httpx.Client) -> None:
    response = client.post(
        "/api/v1/uploads", content=b"{}", headers={"content-type": "application/json"}
    )
    assert response.status_code == 415
    assert "multipart/form-data" in response.json()["detail"]


def test_client_filename_is_metadata_only(client: httpx.Client, server: Server) -> None:
    content = npy_bytes(seed=77)
    response = post(client, content, filename="../../../../tmp/evil.npy")
    assert response.status_code == 201
    upload = client.get(f"/api/v1/uploads/{response.json()['id']}").json()
    assert upload["original_filename"] == "evil.npy"
    assert not Path("/tmp/evil.npy").exists()


def test_demo_uploads_are_labelled_demo_data(client: httpx.Client) -> None:
    demo = [u for u in client.get("/api/v1/uploads").json() if u["is_demo"]]
    assert demo, "the --demo server stores demo uploads"
    assert {"sinumerik_trace", "tiepie_csv"} <= {u["kind"] for u in demo}
    for u in demo:
        assert u["label"] == "demo data"
        assert u["original_filename"].startswith("DEMO-")


def test_idempotency_key_makes_a_retry_return_the_first_upload(
    client: httpx.Client, server: Server
) -> None:
    content = npy_bytes(seed=313)
    headers = {"Idempotency-Key": "agent-7f3a9c:capture-0001"}
    first = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "sample_rate_hz": "1e6"},
        files={"file": ("a.npy", content)},
        headers=headers,
    )
    assert first.status_code == 201
    before = db_counts(server)
    retry = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "sample_rate_hz": "1e6"},
        files={"file": ("a.npy", content)},
        headers=headers,
    )
    assert retry.status_code == 200
    assert retry.json() == {**first.json(), "status": retry.json()["status"]}
    assert db_counts(server) == before
    bad = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS"},
        files={"file": ("a.npy", content)},
        headers={"Idempotency-Key": "x y"},
    )
    assert bad.status_code == 400
    assert bad.json()["field"] == "Idempotency-Key"
