"""Issue 14, hardening: a failed restore leaves the data dir as it was.

Before, a restore that failed half-way left what it had done so far: a new data dir with a
lock file and some blob files (or the failing database itself, put in place before it was
verified), or, restoring over an existing data dir with ``--force``, the backup's new blob
files among the old ones and an old blob file overwritten with the backup's damaged copy.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from backend.agent.client import read_token
from backend.cli import main
from backend.commands.backup import verify
from tests.backend.agent_support import make_token_file
from tests.backend.test_backup import flip_a_byte, last_upload, post, reseal
from tests.conftest import Server, start_server


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    tmp = tmp_path_factory.mktemp("restore")
    server = start_server(tmp / "data")
    token = read_token(make_token_file(server.data_dir, tmp / "token"))
    with httpx.Client(timeout=30) as client:
        for seed in range(3):
            assert post(client, server, token, 800 + seed).status_code == 201
    yield server, token
    server.stop()


def backup(server: Server, dest: Path) -> Path:
    assert main(["backup", str(dest), "--data-dir", str(server.data_dir)]) == 0
    return dest


def restore(bk: Path, target: Path, *extra: str) -> int:
    return main(["restore", str(bk), "--data-dir", str(target), *extra])


def tree(root: Path) -> dict[str, str]:
    """Every file (its SHA-256) and folder under ``root``; the lock file by name only (it
    holds the pid of whoever took it last)."""
    return {
        p.relative_to(root).as_posix(): (
            "folder"
            if p.is_dir()
            else "lock"
            if p.name == "axiswatch.lock"
            else hashlib.sha256(p.read_bytes()).hexdigest()
        )
        for p in sorted(root.rglob("*"))
    }


def blob_keys(bk: Path) -> list[str]:
    """The backup's blob files, in the order restore copies them."""
    lines = (bk / "blobs.sha256").read_text().splitlines()
    return [line.partition("  ")[2].removeprefix("blobs/") for line in lines]


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


@pytest.fixture(scope="module")
def existing(live: tuple[Server, str], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data dir restored from the first uploads (to restore over with --force)."""
    server, _ = live
    tmp = tmp_path_factory.mktemp("existing")
    target = tmp / "data"
    assert restore(backup(server, tmp / "bk"), target) == 0
    return target


def test_a_truncated_blob_file_leaves_no_new_data_dir(
    live: tuple[Server, str], tmp_path: Path
) -> None:
    bk = backup(live[0], tmp_path / "bk")
    truncate(bk / "blobs" / blob_keys(bk)[-1])  # the others are copied first
    target = tmp_path / "new"
    assert restore(bk, target) == 1
    assert not target.exists()


def test_a_backup_that_fails_verification_is_never_put_in_place(
    live: tuple[Server, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Damage from before the backup: the lists agree with the files, verify finds it."""
    bk = backup(live[0], tmp_path / "bk")
    upload_id, path = last_upload(bk / "axiswatch.db")
    flip_a_byte(path)
    reseal(bk)
    capsys.readouterr()
    target = tmp_path / "new"
    assert restore(bk, target) == 1
    err = capsys.readouterr().err
    assert f"upload {upload_id} (" in err and "left as it was" in err
    assert not target.exists()


def test_a_damaged_blob_file_does_not_overwrite_the_existing_one(
    live: tuple[Server, str], existing: Path, tmp_path: Path
) -> None:
    """The backup is of the same data, so its files have the existing files' keys: before,
    the truncated copy replaced the good file, and only then was the mismatch noticed."""
    bk = backup(live[0], tmp_path / "bk")
    shared = [k for k in blob_keys(bk) if (existing / "blobs" / k).exists()]
    truncate(bk / "blobs" / shared[0])
    before = tree(existing)
    assert restore(bk, existing, "--force") == 1
    assert tree(existing) == before
    verify(existing / "axiswatch.db")  # still whole


def test_a_backup_missing_a_file_adds_nothing_to_an_existing_data_dir(
    live: tuple[Server, str], existing: Path, tmp_path: Path
) -> None:
    """A newer backup (more uploads) whose last blob file is gone: before, the files copied
    up to the missing one stayed among the old data."""
    server, token = live
    with httpx.Client(timeout=30) as client:
        for seed in range(2):
            assert post(client, server, token, 850 + seed).status_code == 201
    bk = backup(server, tmp_path / "bk")
    new = [k for k in blob_keys(bk) if not (existing / "blobs" / k).exists()]
    assert len(new) >= 2  # the content and samples files of two uploads
    (bk / "blobs" / new[-1]).unlink()  # the new files listed before it are copied first
    before = tree(existing)
    assert restore(bk, existing, "--force") == 1
    assert tree(existing) == before
    verify(existing / "axiswatch.db")
    shutil.rmtree(bk)
