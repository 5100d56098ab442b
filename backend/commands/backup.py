"""``axiswatch backup DIR`` and ``axiswatch restore DIR``: online snapshot, verified restore.

The snapshot is taken with SQLite's online backup API from a read-only connection, so a
running server keeps accepting uploads meanwhile and the copy is one consistent
transaction's view (the WAL's committed frames included). ``DIR`` receives
``axiswatch.db`` and ``manifest.json`` (time, schema revision, upload count, SQLite
version, SHA-256 of the snapshot file); both are written to temporary names, fsync'd and
renamed, so a crash leaves no half-written backup that looks whole.

Restore refuses a non-empty data directory unless ``--force``, checks the snapshot
against the manifest's SHA-256, puts it in place (removing any old ``-wal``/``-shm``,
which SQLite would otherwise replay onto the restored file), runs
``PRAGMA integrity_check`` and re-hashes every upload's content (``upload_chunks`` in
``seq`` order) against ``uploads.sha256``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sqlite3
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

DB_NAME = "axiswatch.db"
MANIFEST = "manifest.json"
FORMAT = 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    b = sub.add_parser("backup", help="consistent online snapshot of the database into DIR")
    b.add_argument("dir", type=Path, metavar="DIR", help="backup folder (new or empty)")
    b.add_argument("--data-dir", type=Path, default=None, help="data dir (default from settings)")
    b.set_defaults(func=run_backup)
    r = sub.add_parser("restore", help="restore a backup into the data dir, then verify it")
    r.add_argument("dir", type=Path, metavar="DIR", help="a folder written by axiswatch backup")
    r.add_argument("--data-dir", type=Path, default=None, help="data dir (default from settings)")
    r.add_argument(
        "--force", action="store_true", help="replace the contents of a non-empty data dir"
    )
    r.set_defaults(func=run_restore)


class BackupError(Exception):
    """A backup or restore that must not go ahead; the message says why."""


def run_backup(args: argparse.Namespace) -> int:
    try:
        manifest = backup(_db_path(args.data_dir), args.dir, out=sys.stderr)
    except (BackupError, sqlite3.Error, OSError) as exc:
        print(f"axiswatch backup: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(manifest, indent=2))
    return 0


def run_restore(args: argparse.Namespace) -> int:
    try:
        report = restore(args.dir, _db_path(args.data_dir), force=args.force, out=sys.stderr)
    except (BackupError, sqlite3.Error, OSError) as exc:
        print(f"axiswatch restore: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(report, indent=2))
    return 0


def _db_path(data_dir: Path | None) -> Path:
    from backend.settings import get_settings

    settings = get_settings(data_dir=data_dir)
    url = settings.resolved_database_url
    if not url.startswith("sqlite:///"):
        raise BackupError(
            "backup/restore handle the embedded SQLite database only "
            f"(this is {url.split(':')[0]}); use the database server's own tools"
        )
    return Path(url.removeprefix("sqlite:///"))


def backup(db_path: Path, dest: Path, *, out: TextIO | None = None) -> dict[str, object]:
    """Snapshot ``db_path`` into ``dest``; returns the manifest."""
    if not db_path.is_file():
        raise BackupError(f"no database at {db_path}")
    if dest.exists() and any(dest.iterdir()):
        raise BackupError(f"{dest} is not empty; give a new or empty folder")
    dest.mkdir(parents=True, exist_ok=True)
    tmp = dest / (DB_NAME + ".tmp")
    tmp.unlink(missing_ok=True)
    started = time.monotonic()
    source = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    target = sqlite3.connect(tmp)
    try:
        # All pages in one step = one read transaction: a consistent view that a busy
        # writer never invalidates (stepping N pages at a time restarts from scratch
        # whenever another connection commits, which under steady uploads may be forever).
        # In WAL mode the writer is not blocked meanwhile.
        size_mib = db_path.stat().st_size / 2**20
        _say(out, f"backup: copying {db_path} ({size_mib:.1f} MiB + WAL) ...")
        source.backup(target, pages=-1)
        _say(out, f"backup: copied in {time.monotonic() - started:.1f} s; checking the snapshot")
    finally:
        target.close()
        source.close()
    check = sqlite3.connect(f"file:{tmp}?mode=ro", uri=True)
    try:
        integrity = check.execute("PRAGMA integrity_check").fetchone()[0]
        if integrity != "ok":
            raise BackupError(f"the snapshot fails PRAGMA integrity_check: {integrity}")
        uploads, content_bytes = check.execute(
            "SELECT count(*), coalesce(sum(size_bytes), 0) FROM uploads"
        ).fetchone()
        revision = _revision(check)
    finally:
        check.close()
    _fsync(tmp)
    digest = _sha256_file(tmp)
    tmp.rename(dest / DB_NAME)
    manifest: dict[str, object] = {
        "format": FORMAT,
        "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "source": str(db_path),
        "schema_revision": revision,
        "uploads": int(uploads),
        "upload_bytes": int(content_bytes),
        "sqlite_version": sqlite3.sqlite_version,
        "file": DB_NAME,
        "size_bytes": (dest / DB_NAME).stat().st_size,
        "sha256": digest,
        "seconds": round(time.monotonic() - started, 3),
    }
    _write_atomic(dest / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    _fsync_dir(dest)
    return manifest


def restore(
    src: Path, db_path: Path, *, force: bool = False, out: TextIO | None = None
) -> dict[str, object]:
    """Put the backup in ``src`` in place at ``db_path`` and verify every upload."""
    try:
        manifest = json.loads((src / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BackupError(
            f"{src} has no {MANIFEST}: not a backup made by axiswatch backup"
        ) from None
    snapshot = src / str(manifest.get("file", DB_NAME))
    data_dir = db_path.parent
    if data_dir.exists() and any(data_dir.iterdir()) and not force:
        raise BackupError(
            f"{data_dir} is not empty; stop the server and pass --force to replace it"
        )
    _say(out, f"restore: checking {snapshot.name} against the manifest")
    if (digest := _sha256_file(snapshot)) != manifest.get("sha256"):
        raise BackupError(
            f"{snapshot} has sha256 {digest}, the manifest says {manifest.get('sha256')}"
        )
    data_dir.mkdir(parents=True, exist_ok=True)
    tmp = db_path.with_name(db_path.name + ".restore-tmp")
    shutil.copyfile(snapshot, tmp)
    _fsync(tmp)
    for stale in (Path(f"{db_path}-wal"), Path(f"{db_path}-shm"), Path(f"{db_path}-journal")):
        stale.unlink(missing_ok=True)
    os.replace(tmp, db_path)
    _fsync_dir(data_dir)
    shutil.rmtree(data_dir / "spool", ignore_errors=True)  # leftovers of the replaced data
    report = verify(db_path, out=out)
    report["schema_revision_backup"] = manifest.get("schema_revision")
    if report["uploads"] != manifest.get("uploads"):
        raise BackupError(
            f"restored {report['uploads']} uploads, the manifest says {manifest.get('uploads')}"
        )
    return report


def verify(db_path: Path, *, out: TextIO | None = None) -> dict[str, object]:
    """``PRAGMA integrity_check`` and a re-hash of every upload; raises on any mismatch."""
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        integrity = con.execute("PRAGMA integrity_check").fetchone()[0]
        if integrity != "ok":
            raise BackupError(f"{db_path} fails PRAGMA integrity_check: {integrity}")
        uploads = con.execute("SELECT id, sha256, size_bytes FROM uploads ORDER BY id").fetchall()
        bad: list[str] = []
        checked_bytes = 0
        for n, (upload_id, sha256, size) in enumerate(uploads, 1):
            digest = hashlib.sha256()
            stored = 0
            for (chunk,) in con.execute(
                "SELECT data FROM upload_chunks WHERE upload_id = ? ORDER BY seq", (upload_id,)
            ):
                digest.update(chunk)
                stored += len(chunk)
            checked_bytes += stored
            if digest.hexdigest() != sha256 or stored != size:
                bad.append(f"upload {upload_id} ({stored} of {size} bytes, sha256 mismatch)")
            _say(
                out,
                f"\rverify: {n}/{len(uploads)} uploads, {checked_bytes / 2**20:.1f} MiB",
                end="",
            )
        _say(out, "")
        revision = _revision(con)
    finally:
        con.close()
    if bad:
        raise BackupError(f"{len(bad)} upload(s) do not match their sha256: " + "; ".join(bad[:10]))
    return {
        "uploads": len(uploads),
        "verified_bytes": checked_bytes,
        "schema_revision": revision,
        "integrity_check": "ok",
    }


def _revision(con: sqlite3.Connection) -> str | None:
    try:
        row = con.execute("SELECT version_num FROM alembic_version").fetchone()
    except sqlite3.OperationalError:
        return None
    return None if row is None else str(row[0])


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _fsync(path: Path) -> None:
    with path.open("rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _say(out: TextIO | None, text: str, end: str = "\n") -> None:
    if out is not None:
        out.write(text + end)
        out.flush()
