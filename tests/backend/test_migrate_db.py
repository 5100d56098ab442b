"""``axiswatch migrate-db``: an embedded install moves into PostgreSQL whole and verified."""

from __future__ import annotations

import hashlib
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
from tests.backend.test_uploads import npy_bytes
from tests.conftest import PASSWORD, REPO, login, postgres_database, start_server


@pytest.fixture(scope="module")
def embedded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stopped embedded install: demo data plus uploads spanning many 4 KiB chunks."""
    data_dir = tmp_path_factory.mktemp("embedded") / "data"
    srv = start_server(
        data_dir,
        env={"AXISWATCH_BLOB_CHUNK_BYTES": "4096", "AXISWATCH_VIEWER_ENABLED": "false"},
    )
    try:
        with srv.client("engineer") as c:
            for seed in (1, 2):
                r = c.post(
                    "/api/v1/uploads",
                    data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
                    files={"file": (f"m{seed}.npy", npy_bytes(seed=900 + seed, n=20_000))},
                )
                assert r.status_code == 201, r.text
    finally:
        srv.stop()
    return data_dir


@pytest.fixture()
def target() -> Iterator[str]:
    with postgres_database() as url:
        yield url


def migrate(data_dir: Path, url: str) -> subprocess.CompletedProcess[str]:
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

    before = sqlite_counts(embedded / "axiswatch.db")
    assert before["upload_chunks"] > 2 * before["uploads"]  # several chunks per upload
    engine = create_engine(target)
    with engine.connect() as conn:
        after = {t: conn.execute(text(f"SELECT count(*) FROM {t}")).scalar_one() for t in before}
        assert after == before
        for upload_id, sha256 in conn.execute(text("SELECT id, sha256 FROM uploads")):
            chunks = conn.execute(
                text("SELECT data FROM upload_chunks WHERE upload_id = :u ORDER BY seq"),
                {"u": upload_id},
            ).all()
            assert hashlib.sha256(b"".join(bytes(c[0]) for c in chunks)).hexdigest() == sha256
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
