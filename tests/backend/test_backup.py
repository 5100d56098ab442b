"""``axiswatch backup`` / ``restore``: an online snapshot under write load, a verified restore."""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from backend.agent.client import read_token
from backend.cli import main
from tests.backend.agent_support import make_token_file, npy_bytes, upload_rows
from tests.conftest import Server, start_server


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    tmp = tmp_path_factory.mktemp("backup")
    server = start_server(tmp / "data")
    token = read_token(make_token_file(server.data_dir, tmp / "token"))
    # Made before the backup, so it is in the restored database too.
    make_token_file(server.data_dir, tmp / "viewer-token", machine=None, role="viewer")
    yield server, token
    server.stop()


def post(client: httpx.Client, server: Server, token: str, seed: int) -> httpx.Response:
    return client.post(
        server.url + "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
        files={"file": (f"ae_{seed}.npy", npy_bytes(seed=seed))},
        headers={"Authorization": f"Bearer {token}"},
    )


def test_online_backup_under_writes_restores_and_verifies(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    server, token = live
    viewer = read_token(server.data_dir.parent / "viewer-token")
    with httpx.Client(timeout=30) as client:
        for seed in range(3):
            assert post(client, server, token, 500 + seed).status_code == 201
    stop = threading.Event()

    def writer() -> None:  # keeps writing while the snapshot is taken
        with httpx.Client(timeout=30) as client:
            seed = 600
            while not stop.is_set():
                post(client, server, token, seed)
                seed += 1

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        assert main(["backup", str(tmp_path / "bk"), "--data-dir", str(server.data_dir)]) == 0
    finally:
        stop.set()
        thread.join()
    manifest = json.loads((tmp_path / "bk" / "manifest.json").read_text())
    out = capsys.readouterr()
    assert json.loads(out.out) == manifest
    assert manifest["uploads"] >= 3
    assert manifest["schema_revision"]
    snapshot = tmp_path / "bk" / "axiswatch.db"
    assert hashlib.sha256(snapshot.read_bytes()).hexdigest() == manifest["sha256"]
    assert not list((tmp_path / "bk").glob("*.tmp"))

    restored = tmp_path / "restored"
    assert main(["restore", str(tmp_path / "bk"), "--data-dir", str(restored)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["uploads"] == manifest["uploads"]
    assert report["integrity_check"] == "ok"
    assert len(upload_rows(restored / "axiswatch.db")) == manifest["uploads"]
    # The restored data dir serves: the content comes back byte for byte.
    again = start_server(restored)
    try:
        upload_id, sha, _ = upload_rows(restored / "axiswatch.db")[-1]
        response = httpx.get(
            f"{again.url}/api/v1/uploads/{upload_id}/content",
            headers={"Authorization": f"Bearer {viewer}"},  # a token restored with the data
            timeout=30,
        )
        assert response.status_code == 200, response.text
        assert hashlib.sha256(response.content).hexdigest() == sha
    finally:
        again.stop()


def make_backup(live: tuple[Server, str], dest: Path) -> Path:
    server, _ = live
    assert main(["backup", str(dest), "--data-dir", str(server.data_dir)]) == 0
    return dest


def test_restore_refuses_a_non_empty_data_dir_without_force(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bk = make_backup(live, tmp_path / "bk")
    target = tmp_path / "data"
    target.mkdir()
    (target / "axiswatch.db").write_bytes(b"precious")
    (target / "axiswatch.db-wal").write_bytes(b"stale wal of the old database")
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(target)]) == 1
    assert "not empty" in capsys.readouterr().err
    assert (target / "axiswatch.db").read_bytes() == b"precious"
    assert main(["restore", str(bk), "--data-dir", str(target), "--force"]) == 0
    wal = target / "axiswatch.db-wal"  # the old WAL must go, or SQLite would replay it
    assert not wal.exists() or b"stale wal" not in wal.read_bytes()
    assert "verify:" in capsys.readouterr().err  # progress


def test_backup_refuses_a_non_empty_destination(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bk").mkdir()
    (tmp_path / "bk" / "other").write_text("x")
    server, _ = live
    assert main(["backup", str(tmp_path / "bk"), "--data-dir", str(server.data_dir)]) == 1
    assert "not empty" in capsys.readouterr().err


def test_restore_refuses_a_snapshot_that_does_not_match_its_manifest(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bk = make_backup(live, tmp_path / "bk")
    with (bk / "axiswatch.db").open("r+b") as f:
        f.seek(-10, 2)
        f.write(b"0123456789")
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new")]) == 1
    assert "the manifest says" in capsys.readouterr().err


def test_restore_verification_finds_an_upload_whose_content_changed(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Re-hashing is what catches silent damage that integrity_check cannot see."""
    bk = make_backup(live, tmp_path / "bk")
    con = sqlite3.connect(bk / "axiswatch.db")
    upload_id = con.execute("SELECT max(id) FROM uploads").fetchone()[0]
    con.execute(
        "UPDATE upload_chunks SET data = zeroblob(length(data)) WHERE upload_id = ? AND seq = 0",
        (upload_id,),
    )
    con.commit()
    con.close()
    manifest = json.loads((bk / "manifest.json").read_text())
    manifest["sha256"] = hashlib.sha256((bk / "axiswatch.db").read_bytes()).hexdigest()
    (bk / "manifest.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new")]) == 1
    assert f"upload {upload_id}" in capsys.readouterr().err
