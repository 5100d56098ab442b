"""``axiswatch migrate-db``: an embedded install moves into PostgreSQL whole and verified.

The embedded install keeps upload content and AE samples in blob files beside the
database (and uploads from before revision 0006 in ``upload_chunks``); PostgreSQL keeps
both in the database, so the move writes the files' bytes into rows.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine, text

from backend.commands.migrate_db import MigrationError, _verify_uploads
from backend.db import Database
from backend.models import Base
from tests.backend.api.test_uploads import npy_bytes
from tests.conftest import PASSWORD, REPO, login, postgres_database, start_server

CHUNK = 4096  # bytes per upload_chunks row: every upload spans many


@pytest.fixture(scope="module")
def embedded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stopped embedded install: demo data, uploads whose content and AE samples are blob
    files, and one upload as stored before revision 0006 (chunks and samples BLOBs)."""
    data_dir = tmp_path_factory.mktemp("embedded") / "data"
    srv = start_server(data_dir, env={"AXISWATCH_VIEWER_ENABLED": "false"})
    try:
        with srv.client("engineer") as c:
            for seed in (1, 2, 3):
                r = c.post(
                    "/api/v1/uploads",
                    data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
                    files={"file": (f"m{seed}.npy", npy_bytes(seed=900 + seed, n=20_000))},
                )
                assert r.status_code == 201, r.text
    finally:
        srv.stop()
    con = sqlite3.connect(data_dir / "axiswatch.db")
    try:
        make_legacy(con, data_dir, con.execute("SELECT min(id) FROM uploads").fetchone()[0])
    finally:
        con.close()
    return data_dir


def make_legacy(con: sqlite3.Connection, data_dir: Path, upload_id: int) -> None:
    """Store an upload as before revision 0006: content in chunks, samples as BLOBs."""
    blobs = data_dir / "blobs"
    (key,) = con.execute("SELECT content_key FROM uploads WHERE id = ?", (upload_id,)).fetchone()
    data = (blobs / key).read_bytes()
    con.executemany(
        "INSERT INTO upload_chunks (upload_id, seq, data) VALUES (?, ?, ?)",
        [(upload_id, i, data[o : o + CHUNK]) for i, o in enumerate(range(0, len(data), CHUNK))],
    )
    con.execute("UPDATE uploads SET content_key = NULL WHERE id = ?", (upload_id,))
    files = set()
    for rec_id, samples_key, first, n in con.execute(
        "SELECT id, samples_key, samples_offset, n FROM ae_records WHERE upload_id = ?",
        (upload_id,),
    ).fetchall():
        raw = (blobs / samples_key).read_bytes()[4 * first : 4 * (first + n)]
        con.execute(
            "UPDATE ae_records SET samples = ?, samples_key = NULL, samples_offset = NULL"
            " WHERE id = ?",
            (raw, rec_id),
        )
        files.add(samples_key)
    con.commit()
    (blobs / key).unlink()
    for samples_key in files - {key}:  # a float32 .npy's records point into its own file
        (blobs / samples_key).unlink()


@pytest.fixture()
def target() -> Iterator[str]:
    with postgres_database() as url:
        yield url


def migrate(data_dir: Path, url: str) -> subprocess.CompletedProcess[str]:
    """``axiswatch migrate-db``, content files cut into :data:`CHUNK`-byte rows."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "migrate-db",
            "--from-data-dir",
            str(data_dir),
            "--to",
            url,
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
        env={**os.environ, "AXISWATCH_BLOB_CHUNK_BYTES": str(CHUNK)},
    )


def sqlite_counts(db_path: Path) -> dict[str, int]:
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        return {
            t.name: con.execute(f"SELECT count(*) FROM {t.name}").fetchone()[0]
            for t in Base.metadata.sorted_tables
        }
    finally:
        con.close()


def test_everything_moves_and_every_upload_checks_out(
    embedded: Path, target: str, tmp_path: Path
) -> None:
    result = migrate(embedded, target)
    assert result.returncode == 0, result.stderr
    assert "upload_chunks:" in result.stdout and "(sha256)" in result.stdout  # progress shown

    source = embedded / "axiswatch.db"
    before = sqlite_counts(source)
    con = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
    try:
        files = {
            u: (k, size)
            for u, k, size in con.execute(
                "SELECT id, content_key, size_bytes FROM uploads WHERE content_key IS NOT NULL"
            )
        }
        records = {
            r: stored_samples(con, embedded, r)
            for (r,) in con.execute("SELECT id FROM ae_records ORDER BY id")
        }
    finally:
        con.close()
    assert len(files) == before["uploads"] - 1  # one upload from before the blob store
    assert before["upload_chunks"] > 0  # ... whose content is in chunks
    assert len(records) >= before["uploads"]
    engine = create_engine(target)
    with engine.connect() as conn:
        after = {t: conn.execute(text(f"SELECT count(*) FROM {t}")).scalar_one() for t in before}
        # The content files became chunks of CHUNK bytes; every other table moved row for row.
        chunks = before["upload_chunks"] + sum(math.ceil(n / CHUNK) for _, n in files.values())
        assert after == {**before, "upload_chunks": chunks}
        for upload_id, sha256 in conn.execute(text("SELECT id, sha256 FROM uploads")):
            rows = conn.execute(
                text("SELECT data FROM upload_chunks WHERE upload_id = :u ORDER BY seq"),
                {"u": upload_id},
            ).all()
            assert max(len(c[0]) for c in rows) == CHUNK
            assert hashlib.sha256(b"".join(bytes(c[0]) for c in rows)).hexdigest() == sha256
        assert (
            conn.execute(
                text("SELECT count(*) FROM uploads WHERE content_key IS NOT NULL")
            ).scalar_one()
            == 0
        )
        moved = {
            r: (bytes(samples), key, offset)
            for r, samples, key, offset in conn.execute(
                text("SELECT id, samples, samples_key, samples_offset FROM ae_records")
            )
        }
        assert moved == {r: (raw, None, None) for r, raw in records.items()}
        max_id = conn.execute(text("SELECT max(id) FROM uploads")).scalar_one()
    engine.dispose()

    # The moved install runs: the same users log in, and new rows get fresh ids.
    (tmp_path / "pg-data").mkdir()  # an existing data dir: start_server adds no users
    srv = start_server(
        tmp_path / "pg-data",
        demo=False,
        env={"AXISWATCH_DATABASE_URL": target, "AXISWATCH_VIEWER_ENABLED": "false"},
    )
    try:
        with login(srv.url, "engineer") as c:
            listed = c.get("/api/v1/uploads").json()
            r = c.post(
                "/api/v1/uploads",
                data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
                files={"file": ("new.npy", npy_bytes(seed=999, n=5_000))},
            )
            # a content file's upload, now read from PostgreSQL's chunks
            upload_id = max(files)
            content = c.get(f"/api/v1/uploads/{upload_id}/content")
        assert content.status_code == 200, content.text
        assert len(content.content) == files[upload_id][1]
        assert r.status_code == 201, r.text
        assert r.json()["id"] > max_id
        assert len(listed if isinstance(listed, list) else listed["items"]) >= 2
        assert (
            httpx.post(
                srv.url + "/api/v1/auth/login",
                json={"username": "admin", "password": PASSWORD},
                timeout=30,
            ).status_code
            == 200
        )
    finally:
        srv.stop()


def stored_samples(con: sqlite3.Connection, data_dir: Path, record_id: int) -> bytes:
    """An AE record's samples bytes in the embedded install (file slice or BLOB)."""
    samples, key, first, n = con.execute(
        "SELECT samples, samples_key, samples_offset, n FROM ae_records WHERE id = ?",
        (record_id,),
    ).fetchone()
    if key is None:
        assert len(samples) == 4 * n
        return bytes(samples)
    with (data_dir / "blobs" / key).open("rb") as f:
        f.seek(4 * first)
        raw = f.read(4 * n)
    assert len(raw) == 4 * n and samples == b""
    return raw


def damaged_copy(embedded: Path, dest: Path, column: str) -> tuple[int, Path]:
    """A copy of the install; the newest upload's ``column`` file, to damage."""
    shutil.copytree(embedded, dest)
    con = sqlite3.connect(f"file:{dest / 'axiswatch.db'}?mode=ro", uri=True)
    try:
        upload_id, key = con.execute(
            f"SELECT upload_id, {column} FROM ae_records JOIN uploads ON uploads.id = upload_id"
            " ORDER BY upload_id DESC LIMIT 1"
        ).fetchone()
    finally:
        con.close()
    return upload_id, dest / "blobs" / key


def test_a_missing_content_file_stops_the_move(embedded: Path, target: str, tmp_path: Path) -> None:
    upload_id, path = damaged_copy(embedded, tmp_path / "data", "content_key")
    path.unlink()
    result = migrate(tmp_path / "data", target)
    assert result.returncode == 1
    # (a float32 .npy's samples are its content file: the records may be read first)
    assert f"upload {upload_id}" in result.stderr and "cannot be read" in result.stderr
    engine = create_engine(target)
    with engine.connect() as conn:  # nothing committed: the move can be run again
        assert conn.execute(text("SELECT count(*) FROM uploads")).scalar_one() == 0
    engine.dispose()


def test_a_short_samples_file_stops_the_move(embedded: Path, target: str, tmp_path: Path) -> None:
    upload_id, path = damaged_copy(embedded, tmp_path / "data", "samples_key")
    with path.open("r+b") as f:
        f.truncate(path.stat().st_size - 4)
    result = migrate(tmp_path / "data", target)
    assert result.returncode == 1
    assert f"(upload {upload_id}) is short" in result.stderr


def test_a_non_empty_target_is_refused(embedded: Path, target: str) -> None:
    assert migrate(embedded, target).returncode == 0
    again = migrate(embedded, target)
    assert again.returncode == 1
    assert "not empty" in again.stderr


def test_verification_catches_a_changed_chunk(embedded: Path, target: str) -> None:
    assert migrate(embedded, target).returncode == 0
    engine = create_engine(target)
    with engine.begin() as conn:
        conn.execute(
            text(
                "UPDATE upload_chunks SET data = :d"
                " WHERE seq = 0 AND upload_id = (SELECT max(id) FROM uploads)"
            ),
            {"d": b"tampered"},
        )
    engine.dispose()
    db = Database(target)
    try:
        with pytest.raises(MigrationError, match="sha256 mismatch"):
            _verify_uploads(db, None)
    finally:
        db.dispose()
