"""``axiswatch backup`` / ``restore``: an online snapshot under write load, a verified restore.

Beside SQLite an upload's content and AE samples are blob files (``<data dir>/blobs/``), so a
backup is the snapshot plus the files *it* names, and verification reads them back.
"""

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
from backend.commands import backup as backup_command
from backend.commands.backup import BackupError, verify
from tests.backend.agent_support import make_token_file, npy_bytes, upload_rows
from tests.backend.stored import content_path, stored_content
from tests.conftest import Server, start_server


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    tmp = tmp_path_factory.mktemp("backup")
    server = start_server(tmp / "data")
    token = read_token(make_token_file(server.data_dir, tmp / "token"))
    # Made before the backup, so it is in the restored database too.
    make_token_file(server.data_dir, tmp / "viewer-token", machine=None, role="viewer")
    with httpx.Client(timeout=30) as client:
        for seed in range(3):
            assert post(client, server, token, 500 + seed).status_code == 201
    yield server, token
    server.stop()


def post(client: httpx.Client, server: Server, token: str, seed: int) -> httpx.Response:
    return client.post(
        server.url + "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
        files={"file": (f"ae_{seed}.npy", npy_bytes(seed=seed))},
        headers={"Authorization": f"Bearer {token}"},
    )


def named_keys(db_path: Path) -> tuple[set[str], set[str]]:
    """The content keys and samples keys a database names."""
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        content = {k for (k,) in con.execute("SELECT content_key FROM uploads") if k}
        samples = {k for (k,) in con.execute("SELECT samples_key FROM ae_records") if k}
    finally:
        con.close()
    return content, samples


def blob_files(data_dir: Path) -> set[str]:
    root = data_dir / "blobs"
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}


def assert_every_upload_verifies(data_dir: Path) -> int:
    """Independently of the command: each upload's stored bytes hash to its sha256."""
    rows = upload_rows(data_dir / "axiswatch.db")
    con = sqlite3.connect(f"file:{data_dir / 'axiswatch.db'}?mode=ro", uri=True)
    try:
        for upload_id, sha, size in rows:
            data = stored_content(con, upload_id)
            assert (len(data), hashlib.sha256(data).hexdigest()) == (size, sha), upload_id
    finally:
        con.close()
    return len(rows)


def test_online_backup_under_writes_restores_and_verifies(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    server, token = live
    viewer = read_token(server.data_dir.parent / "viewer-token")
    stop = threading.Event()
    posted: list[int] = []

    def writer() -> None:  # keeps writing while the snapshot and the blob files are taken
        with httpx.Client(timeout=30) as client:
            seed = 600
            while not stop.is_set() or not posted:
                posted.append(post(client, server, token, seed).status_code)
                seed += 1

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        assert main(["backup", str(tmp_path / "bk"), "--data-dir", str(server.data_dir)]) == 0
    finally:
        stop.set()
        thread.join()
    assert set(posted) == {201}
    manifest = json.loads((tmp_path / "bk" / "manifest.json").read_text())
    out = capsys.readouterr()
    assert json.loads(out.out) == manifest
    assert "blob files" in out.err  # progress
    assert manifest["uploads"] >= 3
    assert manifest["schema_revision"]
    bk = tmp_path / "bk"
    assert hashlib.sha256((bk / "axiswatch.db").read_bytes()).hexdigest() == manifest["sha256"]
    # Only what a backup is: no temporary names, no -wal/-shm beside the snapshot.
    assert {p.name for p in bk.iterdir()} == {
        "axiswatch.db",
        "manifest.json",
        "blobs.sha256",
        "blobs",
    }
    # Exactly the files the snapshot names, though the data dir has more by now.
    content, samples = named_keys(bk / "axiswatch.db")
    assert len(content) == manifest["uploads"]  # every upload since 0006 is a content file
    assert len(samples) == manifest["uploads"]  # each .npy upload has one samples file
    assert blob_files(bk) == content | samples
    assert manifest["blob_files"] == len(content | samples)
    assert len(upload_rows(server.db_path)) > manifest["uploads"]
    assert blob_files(server.data_dir) > blob_files(bk)

    restored = tmp_path / "restored"
    assert main(["restore", str(bk), "--data-dir", str(restored)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["uploads"] == manifest["uploads"]
    assert report["samples_files"] == len(samples)
    assert report["integrity_check"] == "ok"
    assert blob_files(restored) == content | samples
    assert assert_every_upload_verifies(restored) == manifest["uploads"]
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
    assert blob_files(restored) == content | samples  # its start swept nothing named


def test_uploads_committed_between_snapshot_and_file_copy_are_not_in_the_backup(
    live: tuple[Server, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The deterministic case of the race above: a file the snapshot does not name is
    left out, and what is in the backup restores whole."""
    server, token = live
    copy_blobs = backup_command._copy_blobs
    late: list[int] = []

    def upload_first(*args: object, **kwargs: object) -> dict[str, str]:
        with httpx.Client(timeout=30) as client:
            response = post(client, server, token, 700)
        assert response.status_code == 201, response.text
        late.append(response.json()["id"])
        return copy_blobs(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(backup_command, "_copy_blobs", upload_first)
    manifest = backup_command.backup(server.db_path, tmp_path / "bk")
    monkeypatch.undo()
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    late_file = content_path(con, late[0])
    con.close()
    assert late_file is not None and late_file.is_file()
    key = late_file.relative_to(server.data_dir / "blobs").as_posix()
    assert key not in blob_files(tmp_path / "bk")
    assert late[0] not in [u for u, _, _ in upload_rows(tmp_path / "bk" / "axiswatch.db")]
    report = backup_command.restore(tmp_path / "bk", tmp_path / "restored" / "axiswatch.db")
    assert report["uploads"] == manifest["uploads"]
    assert assert_every_upload_verifies(tmp_path / "restored") == manifest["uploads"]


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
    old_blob = target / "blobs" / "samples" / "ab" / ("ab" + "0" * 30 + ".f32")
    old_blob.parent.mkdir(parents=True)
    old_blob.write_bytes(b"a samples file of the old database")
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(target)]) == 1
    assert "not empty" in capsys.readouterr().err
    assert (target / "axiswatch.db").read_bytes() == b"precious"
    assert main(["restore", str(bk), "--data-dir", str(target), "--force"]) == 0
    wal = target / "axiswatch.db-wal"  # the old WAL must go, or SQLite would replay it
    assert not wal.exists() or b"stale wal" not in wal.read_bytes()
    assert "verify:" in capsys.readouterr().err  # progress
    content, samples = named_keys(target / "axiswatch.db")
    assert blob_files(target) == content | samples  # the old data's file is gone


def test_restore_refuses_the_data_dir_of_a_running_server(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    server, _ = live
    bk = make_backup(live, tmp_path / "bk")
    before = upload_rows(server.db_path)
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(server.data_dir), "--force"]) == 1
    assert "in use" in capsys.readouterr().err
    assert upload_rows(server.db_path) == before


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


def last_upload(db_path: Path) -> tuple[int, Path]:
    """The newest upload of a backup or data dir and its content file."""
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        upload_id = con.execute("SELECT max(id) FROM uploads").fetchone()[0]
        path = content_path(con, upload_id)
    finally:
        con.close()
    assert path is not None and path.is_file()
    return upload_id, path


def flip_a_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def reseal(bk: Path) -> None:
    """Make the manifest and file list agree with edited backup files again, as if the
    damage had happened before the backup hashed them (what only verify can find)."""
    listing = "".join(
        f"{hashlib.sha256((bk / 'blobs' / k).read_bytes()).hexdigest()}  blobs/{k}\n"
        for k in sorted(blob_files(bk))
    )
    (bk / "blobs.sha256").write_text(listing)
    manifest = json.loads((bk / "manifest.json").read_text())
    manifest["sha256"] = hashlib.sha256((bk / "axiswatch.db").read_bytes()).hexdigest()
    manifest["blob_list_sha256"] = hashlib.sha256(listing.encode()).hexdigest()
    manifest["blob_files"] = len(blob_files(bk))
    (bk / "manifest.json").write_text(json.dumps(manifest))


def test_restore_refuses_a_blob_file_that_does_not_match_the_backup_list(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bk = make_backup(live, tmp_path / "bk")
    _, path = last_upload(bk / "axiswatch.db")
    flip_a_byte(path)
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new")]) == 1
    assert "do not match blobs.sha256" in capsys.readouterr().err
    assert not (tmp_path / "new" / "axiswatch.db").exists()  # nothing was put in place


def test_restore_verification_finds_an_upload_whose_content_changed(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Re-hashing is what catches silent damage that integrity_check cannot see."""
    bk = make_backup(live, tmp_path / "bk")
    upload_id, path = last_upload(bk / "axiswatch.db")
    flip_a_byte(path)
    reseal(bk)
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new")]) == 1
    assert f"upload {upload_id} (" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()  # verified before it is put in place: nothing is


def test_uploads_stored_as_chunks_before_the_blob_store_verify_too(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An upload from before revision 0006 keeps its content in upload_chunks."""
    bk = make_backup(live, tmp_path / "bk")
    upload_id, path = last_upload(bk / "axiswatch.db")
    data = path.read_bytes()
    con = sqlite3.connect(bk / "axiswatch.db")
    con.execute("UPDATE uploads SET content_key = NULL WHERE id = ?", (upload_id,))
    con.executemany(
        "INSERT INTO upload_chunks (upload_id, seq, data) VALUES (?, ?, ?)",
        [(upload_id, i, data[o : o + 4096]) for i, o in enumerate(range(0, len(data), 4096))],
    )
    # before 0006 the samples were BLOBs too (a float32 .npy's records point into its file)
    for record_id, key, first, n in con.execute(
        "SELECT id, samples_key, samples_offset, n FROM ae_records WHERE upload_id = ?",
        (upload_id,),
    ).fetchall():
        blob = (bk / "blobs" / key).read_bytes()[4 * first : 4 * (first + n)]
        con.execute(
            "UPDATE ae_records SET samples = ?, samples_key = NULL, samples_offset = NULL "
            "WHERE id = ?",
            (blob, record_id),
        )
    con.commit()
    con.close()
    path.unlink()
    reseal(bk)
    new = tmp_path / "new"
    assert main(["restore", str(bk), "--data-dir", str(new)]) == 0
    assert assert_every_upload_verifies(new) >= 3
    con = sqlite3.connect(new / "axiswatch.db")
    con.execute(
        "UPDATE upload_chunks SET data = zeroblob(length(data)) WHERE upload_id = ? AND seq = 1",
        (upload_id,),
    )
    con.commit()
    con.close()
    with pytest.raises(BackupError, match=f"upload {upload_id} "):
        verify(new / "axiswatch.db")


def samples_files(db_path: Path) -> list[tuple[int, Path, int]]:
    """``(upload id, samples file, bytes its records need)`` of every samples file."""
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        rows = con.execute(
            "SELECT upload_id, samples_key, max(4 * (samples_offset + n)) FROM ae_records"
            " WHERE samples_key IS NOT NULL GROUP BY upload_id, samples_key ORDER BY upload_id"
        ).fetchall()
    finally:
        con.close()
    return [(u, db_path.parent / "blobs" / k, need) for u, k, need in rows]


def test_verify_names_the_upload_of_a_missing_or_short_samples_file(
    live: tuple[Server, str], tmp_path: Path
) -> None:
    bk = make_backup(live, tmp_path / "bk")
    new = tmp_path / "new"
    backup_command.restore(bk, new / "axiswatch.db")
    (first, missing, _), *_, (last, short, need) = samples_files(new / "axiswatch.db")
    assert first != last
    assert short.stat().st_size == need  # the records fill their file: one value less is short
    missing.unlink()
    with short.open("r+b") as f:
        f.truncate(need - 4)
    with pytest.raises(BackupError) as failed:
        verify(new / "axiswatch.db")
    message = str(failed.value)
    assert f"upload {first}: AE samples file" in message and "is missing" in message
    assert f"upload {last}: AE samples file" in message
    assert f"is short ({need - 4} of {need} bytes)" in message


def test_restore_refuses_a_backup_missing_a_samples_file(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bk = make_backup(live, tmp_path / "bk")
    upload_id, path, _ = samples_files(bk / "axiswatch.db")[0]
    path.unlink()
    capsys.readouterr()
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new")]) == 1
    assert f"{path} is missing" in capsys.readouterr().err
    reseal(bk)  # a backup that never had it (damage before the backup): verify finds it
    assert main(["restore", str(bk), "--data-dir", str(tmp_path / "new2")]) == 1
    err = capsys.readouterr().err
    assert f"upload {upload_id}: AE samples file" in err and "is missing" in err
