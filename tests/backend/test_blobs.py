"""The blob store beside SQLite: keys, durable moves, orphan sweep, and what uploads use."""

from __future__ import annotations

import hashlib
import sqlite3
import time
from pathlib import Path

import pytest

from backend.storage.blobs import BlobStore, blob_store
from tests.backend.agent_support import npy_bytes
from tests.backend.stored import content_path
from tests.conftest import start_server


def test_only_a_sqlite_file_has_a_store(tmp_path: Path) -> None:
    store = blob_store(f"sqlite:///{tmp_path}/axiswatch.db")
    assert store is not None and store.root == tmp_path.resolve() / "blobs"
    assert blob_store("sqlite://") is None  # in memory
    assert blob_store("postgresql+psycopg://u@127.0.0.1/db") is None


@pytest.mark.parametrize(
    "key", ["../etc/passwd", "content/ab/../../x", "/abs", "content/zz/" + "0" * 64, ""]
)
def test_a_key_that_is_not_the_stores_own_is_refused(tmp_path: Path, key: str) -> None:
    with pytest.raises(ValueError, match="not a blob key"):
        BlobStore(tmp_path).path(key)


def test_put_moves_the_file_and_sweep_keeps_only_named_ones(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "blobs")
    src = tmp_path / "upload.part"
    src.write_bytes(b"abc")
    key = store.put(src, store.content_key(hashlib.sha256(b"abc").hexdigest()))
    assert not src.exists() and store.path(key).read_bytes() == b"abc"
    orphan = tmp_path / "samples.part"
    orphan.write_bytes(b"\0" * 8)
    orphan_key = store.put(orphan, store.new_samples_key())
    assert sorted(store.keys()) == sorted([key, orphan_key])
    assert store.sweep([key]) == 1
    assert list(store.keys()) == [key]


def test_uploads_are_files_and_a_restart_sweeps_unnamed_ones(tmp_path: Path) -> None:
    server = start_server(tmp_path / "data", demo=True)
    try:
        content = npy_bytes(3, 50_000)
        client = server.client("engineer")
        r = client.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
            files={"file": ("capture.npy", content)},
        )
        assert r.status_code == 201, r.text
        upload_id = r.json()["id"]
    finally:
        server.stop()
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    try:
        path = content_path(con, upload_id)
        chunks = con.execute("SELECT count(*) FROM upload_chunks WHERE upload_id = ?", (upload_id,))
        samples_key, offset, n = con.execute(
            "SELECT samples_key, samples_offset, n FROM ae_records WHERE upload_id = ?",
            (upload_id,),
        ).fetchone()
        assert chunks.fetchone()[0] == 0  # not in the database
    finally:
        con.close()
    assert path is not None and path.read_bytes() == content
    samples = server.db_path.parent / "blobs" / samples_key
    assert samples.stat().st_size >= 4 * (offset + n)
    # a crash between rename and commit leaves a file no row names: swept at the next start
    store = BlobStore(server.db_path.parent / "blobs")
    stray = tmp_path / "stray.part"
    stray.write_bytes(b"x" * 16)
    stray_key = store.put(stray, store.new_samples_key())
    server = start_server(tmp_path / "data", demo=True)
    try:
        assert "removed 1 unacknowledged blob file" in server.log()
    finally:
        server.stop()
    assert not store.path(stray_key).exists()
    assert path.exists() and samples.exists()


def test_float32_npy_samples_are_the_content_file_itself(tmp_path: Path) -> None:
    import io

    import numpy as np

    x32 = np.random.default_rng(5).normal(0, 0.01, 40_000).astype("<f4")
    files = {}
    for name, arr in (("f32", x32), ("f64", x32.astype("<f8"))):
        buf = io.BytesIO()
        np.save(buf, arr)
        files[name] = buf.getvalue()
    server = start_server(tmp_path / "data", demo=True)
    ids = {}
    try:
        client = server.client("engineer")
        for name, content in files.items():
            r = client.post(
                "/api/v1/uploads",
                data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
                files={"file": (f"{name}.npy", content)},
            )
            assert r.status_code == 201, r.text
            ids[name] = r.json()["id"]
        # the features of both are the same numbers (same float32 samples)
        rms = {}
        for name, upload_id in ids.items():
            for _ in range(120):
                r = client.get(f"/api/v1/uploads/{upload_id}/features")
                if r.status_code == 200:
                    break
                time.sleep(0.5)
            assert r.status_code == 200, r.text
            rms[name] = r.json()["records"][0]["rms"]
        assert rms["f32"] == rms["f64"]
    finally:
        server.stop()
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    try:
        for name, upload_id in ids.items():
            (content_key,) = con.execute(
                "SELECT content_key FROM uploads WHERE id = ?", (upload_id,)
            ).fetchone()
            key, offset, n = con.execute(
                "SELECT samples_key, samples_offset, n FROM ae_records WHERE upload_id = ?",
                (upload_id,),
            ).fetchone()
            if name == "f32":  # no copy: the record points into the upload's own file
                assert key == content_key
                assert 4 * offset == len(files["f32"]) - x32.nbytes  # just after the header
            else:
                assert key != content_key and key.startswith("samples/")
            data = (server.db_path.parent / "blobs" / key).read_bytes()
            got = np.frombuffer(data[4 * offset : 4 * (offset + n)], dtype="<f4")
            np.testing.assert_array_equal(got, x32)
    finally:
        con.close()


def test_sweep_also_removes_half_copied_temporary_files(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "blobs")
    key = store.content_key("ab" * 32)
    half = store.path(key).with_name(store.path(key).name + ".tmp123")
    half.parent.mkdir(parents=True)
    half.write_bytes(b"partial")
    assert store.sweep([]) == 1 and not half.exists()
