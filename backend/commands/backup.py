"""``axiswatch backup DIR`` and ``axiswatch restore DIR``: online snapshot, verified restore.

The snapshot is taken with SQLite's online backup API from a read-only connection, so a
running server keeps accepting uploads meanwhile and the copy is one consistent
transaction's view (the WAL's committed frames included). Then every blob file the
*snapshot* names (``uploads.content_key``, ``ae_records.samples_key``; see
:mod:`backend.storage.blobs`) is copied beside it. Blob files never change once a row
names them, so these copies are consistent with the snapshot; files of uploads committed
after it are simply not part of this backup. ``DIR`` mirrors the data dir:

- ``axiswatch.db`` (a self-contained file: rollback journal mode, no ``-wal`` to carry),
- ``blobs/content/..``, ``blobs/samples/..`` (the named blob files),
- ``blobs.sha256`` (``sha256sum`` format, one line per blob file),
- ``manifest.json`` (time, schema revision, upload count, SQLite version, SHA-256 of the
  snapshot and of ``blobs.sha256``), written last: a backup without it is incomplete.

Every file is written to a temporary name, fsync'd and renamed (and its directory fsync'd),
so a crash leaves no half-written backup that looks whole.

Restore refuses a non-empty data directory unless ``--force``, and a data directory a
server holds; checks the snapshot and every blob file against the manifest's SHA-256s while
copying them back (a copy that does not match never replaces a file), runs :func:`verify`
on the copied snapshot, and only then puts it in place (removing any old ``-wal``/``-shm``,
which SQLite would otherwise replay onto the restored file) and removes blob files the
restored database does not name. A restore that fails before that leaves the data
directory as it was: what it added is removed, and a data directory it created is gone.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shutil
import sqlite3
import sys
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from backend.storage.blobs import BlobStore
from backend.storage.fsync import fsync_dir, fsync_file

DB_NAME = "axiswatch.db"
MANIFEST = "manifest.json"
BLOBS = "blobs"
BLOB_LIST = "blobs.sha256"
# 1: the database file only; 2: also the blob files it names (blobs/, blobs.sha256)
FORMAT = 2
PROGRESS_S = 0.5  # at most this often a progress line (many small files)


def add_parser(sub: argparse._SubParsersAction) -> None:
    b = sub.add_parser(
        "backup", help="consistent online snapshot of the database and its blob files into DIR"
    )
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
    """Snapshot ``db_path`` and the blob files it names into ``dest``; returns the manifest."""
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
        # The copy inherits WAL mode; in rollback mode it is one file that opening it
        # (the checks below, restore) leaves alone. The server turns WAL on again.
        target.execute("PRAGMA journal_mode=DELETE")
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
        keys = _named_blobs(check)
    finally:
        check.close()
    fsync_file(tmp)
    digest = _sha256_file(tmp)
    tmp.rename(dest / DB_NAME)
    fsync_dir(dest)
    listing = _copy_blobs(
        BlobStore(db_path.parent / BLOBS), BlobStore(dest / BLOBS), keys, out, "backup"
    )
    _write_atomic(dest / BLOB_LIST, "".join(f"{h}  {BLOBS}/{k}\n" for k, h in listing.items()))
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
        "blob_files": len(listing),
        "blob_bytes": sum((dest / BLOBS / k).stat().st_size for k in listing),
        "blob_list": BLOB_LIST,
        "blob_list_sha256": _sha256_file(dest / BLOB_LIST),
        "seconds": round(time.monotonic() - started, 3),
    }
    _write_atomic(dest / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    fsync_dir(dest)
    return manifest


def restore(
    src: Path, db_path: Path, *, force: bool = False, out: TextIO | None = None
) -> dict[str, object]:
    """Put the backup in ``src`` in place at ``db_path`` (blob files beside it), verify it."""
    from backend.storage import single_writer

    try:
        manifest: dict[str, Any] = json.loads((src / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BackupError(
            f"{src} has no {MANIFEST}: not a backup made by axiswatch backup"
        ) from None
    if int(manifest.get("format", 1)) > FORMAT:
        raise BackupError(
            f"{src} is backup format {manifest.get('format')}; this axiswatch reads up to "
            f"{FORMAT} (restore with a newer axiswatch)"
        )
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
    expected = _blob_list(src, manifest)
    existed = data_dir.exists()
    kept = set(data_dir.iterdir()) if existed else set()
    try:  # a running server would write on while its files are replaced
        lock = single_writer.claim(data_dir)
    except single_writer.DataDirBusyError as exc:
        raise BackupError(str(exc)) from None
    added: list[Path] = []  # what this restore made inside folders that were there before
    try:
        # Everything is checked before the database is swapped, and until then the old data
        # dir stays whole: a blob file the old database names is either kept or replaced by
        # the same bytes (content is keyed by its SHA-256, samples by a random token; a copy
        # replaces a file only once its hash matches the list), and a failure removes what
        # the restore added (a half-restored data dir would look like data).
        store = BlobStore(data_dir / BLOBS)
        copied = _copy_blobs(
            BlobStore(src / BLOBS), store, list(expected), out, "restore", expected, added
        )
        if wrong := [k for k, h in copied.items() if h != expected[k]]:
            raise BackupError(
                f"{len(wrong)} blob file(s) of the backup do not match {BLOB_LIST}: "
                + ", ".join(wrong[:10])
            )
        tmp = db_path.with_name(db_path.name + ".restore-tmp")
        added.append(tmp)
        shutil.copyfile(snapshot, tmp)
        fsync_file(tmp)
        report = verify(tmp, out=out)  # beside the blob files, as it will be used
        report["schema_revision_backup"] = manifest.get("schema_revision")
        if report["uploads"] != manifest.get("uploads"):
            raise BackupError(
                f"the backup holds {report['uploads']} uploads, the manifest says "
                f"{manifest.get('uploads')}"
            )
    except BaseException:
        lock.close()
        _remove_added(data_dir, existed, kept, added)
        _say(out, f"restore: failed; {data_dir} is left as it was")
        raise
    try:
        for stale in (Path(f"{db_path}-wal"), Path(f"{db_path}-shm"), Path(f"{db_path}-journal")):
            stale.unlink(missing_ok=True)
        os.replace(tmp, db_path)
        fsync_dir(data_dir)
        shutil.rmtree(data_dir / "spool", ignore_errors=True)  # leftovers of the replaced data
        if removed := store.sweep(expected):  # the replaced database's files
            _say(out, f"restore: removed {removed} blob file(s) of the replaced data")
    finally:
        lock.close()
    return report


def _remove_added(data_dir: Path, existed: bool, kept: set[Path], added: list[Path]) -> None:
    """Undo a failed restore: the data dir as it was (gone again if it was not there)."""
    if not existed:
        shutil.rmtree(data_dir, ignore_errors=True)
        return
    for path in reversed(added):  # files before the folders they are in
        with contextlib.suppress(OSError):  # a folder that is not empty stays
            if path.is_dir():
                path.rmdir()
            else:
                path.unlink(missing_ok=True)
    for entry in set(data_dir.iterdir()) - kept:  # e.g. the lock file, a new blobs/
        if entry.is_dir():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def verify(db_path: Path, *, out: TextIO | None = None) -> dict[str, object]:
    """Check a data dir's database and blob files; raises :class:`BackupError` naming the
    uploads that fail.

    ``PRAGMA integrity_check``; every upload's content (its blob file, else its
    ``upload_chunks`` in ``seq`` order) re-hashed against ``uploads.sha256`` and
    ``size_bytes``; every AE samples file present and long enough for its records
    (``4 * (samples_offset + n)`` bytes), and every samples BLOB ``4 * n`` bytes.
    """
    store = BlobStore(db_path.parent / BLOBS)
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    bad: list[str] = []
    try:
        integrity = con.execute("PRAGMA integrity_check").fetchone()[0]
        if integrity != "ok":
            raise BackupError(f"{db_path} fails PRAGMA integrity_check: {integrity}")
        has_keys = "content_key" in _columns(con, "uploads")
        uploads = con.execute(
            "SELECT id, sha256, size_bytes, "
            + ("content_key" if has_keys else "NULL")
            + " FROM uploads ORDER BY id"
        ).fetchall()
        checked_bytes = 0
        progress = _Progress(out)
        for n, (upload_id, sha256, size, key) in enumerate(uploads, 1):
            digest = hashlib.sha256()
            stored = 0
            try:
                for chunk in _content(con, store, upload_id, key):
                    digest.update(chunk)
                    stored += len(chunk)
            except FileNotFoundError:
                bad.append(f"upload {upload_id}: content file {key} is missing")
            except ValueError as exc:
                bad.append(f"upload {upload_id}: {exc}")
            else:
                if digest.hexdigest() != sha256 or stored != size:
                    bad.append(f"upload {upload_id} ({stored} of {size} bytes, sha256 mismatch)")
            checked_bytes += stored
            progress(
                f"verify: {n}/{len(uploads)} uploads, {checked_bytes / 2**20:.1f} MiB",
                done=n == len(uploads),
            )
        samples_files = _verify_samples(con, store, bad) if has_keys else 0
        revision = _revision(con)
    finally:
        con.close()
    if bad:
        raise BackupError(f"{len(bad)} problem(s) with stored uploads: " + "; ".join(bad[:10]))
    return {
        "uploads": len(uploads),
        "verified_bytes": checked_bytes,
        "samples_files": samples_files,
        "schema_revision": revision,
        "integrity_check": "ok",
    }


def _content(
    con: sqlite3.Connection, store: BlobStore, upload_id: int, key: str | None
) -> Iterator[bytes]:
    if key is not None:
        yield from store.read(key)
        return
    for (chunk,) in con.execute(
        "SELECT data FROM upload_chunks WHERE upload_id = ? ORDER BY seq", (upload_id,)
    ):
        yield chunk


def _verify_samples(con: sqlite3.Connection, store: BlobStore, bad: list[str]) -> int:
    """Samples files exist and hold their records; returns how many files were checked."""
    files = 0
    for upload_id, key, need, unplaced in con.execute(
        "SELECT upload_id, samples_key, max(4 * (coalesce(samples_offset, 0) + n)),"
        " sum(samples_offset IS NULL) FROM ae_records WHERE samples_key IS NOT NULL"
        " GROUP BY upload_id, samples_key ORDER BY upload_id"
    ):
        files += 1
        try:
            have = store.path(key).stat().st_size
        except FileNotFoundError:
            bad.append(f"upload {upload_id}: AE samples file {key} is missing")
            continue
        except ValueError as exc:
            bad.append(f"upload {upload_id}: {exc}")
            continue
        if have < need:
            bad.append(
                f"upload {upload_id}: AE samples file {key} is short ({have} of {need} bytes)"
            )
        if unplaced:
            bad.append(f"upload {upload_id}: {unplaced} AE record(s) name {key} without an offset")
    for upload_id, count in con.execute(
        "SELECT upload_id, count(*) FROM ae_records WHERE samples_key IS NULL"
        " AND length(samples) != 4 * n GROUP BY upload_id ORDER BY upload_id"
    ):
        bad.append(f"upload {upload_id}: {count} AE record(s) whose samples are not 4 * n bytes")
    return files


def _named_blobs(con: sqlite3.Connection) -> list[str]:
    """Every blob key the database names (none before revision 0006)."""
    if "content_key" not in _columns(con, "uploads"):
        return []
    keys = con.execute(
        "SELECT content_key FROM uploads WHERE content_key IS NOT NULL"
        " UNION SELECT samples_key FROM ae_records WHERE samples_key IS NOT NULL"
    ).fetchall()
    return [str(k) for (k,) in keys]


def _copy_blobs(
    src: BlobStore,
    dest: BlobStore,
    keys: list[str],
    out: TextIO | None,
    what: str,
    expected: dict[str, str] | None = None,
    added: list[Path] | None = None,
) -> dict[str, str]:
    """Copy the files of ``keys`` durably; returns each key's SHA-256 (hex) as copied.

    With ``expected`` (key -> SHA-256) a copy that does not match is not put in place; the
    files and folders made are appended to ``added``.
    """
    hashes: dict[str, str] = {}
    dirs: set[Path] = set()
    copied_bytes = 0
    progress = _Progress(out)
    made = added if added is not None else []
    for n, key in enumerate(keys, 1):
        try:
            source = src.path(key)
        except ValueError as exc:
            raise BackupError(str(exc)) from None
        target = dest.path(key)
        missing = [d for d in (target.parent, *target.parent.parents) if not d.exists()]
        target.parent.mkdir(parents=True, exist_ok=True)
        made.extend(reversed(missing))
        if not target.exists():
            made.append(target)
        try:
            hashes[key], size = _copy_file(
                source, target, None if expected is None else expected[key]
            )
        except FileNotFoundError:
            raise BackupError(f"blob file {source} is missing") from None
        copied_bytes += size
        dirs.add(target.parent)
        progress(
            f"{what}: {n}/{len(keys)} blob files, {copied_bytes / 2**20:.1f} MiB",
            done=n == len(keys),
        )
    for d in sorted(dirs):
        fsync_dir(d)
    for d in {p.parent for p in dirs} | ({dest.root} if dirs else set()):
        fsync_dir(d)
    return hashes


def _copy_file(src: Path, dest: Path, expected: str | None = None) -> tuple[str, int]:
    """Copy ``src`` to ``dest`` via a temporary name, fsync'd; returns (SHA-256, size).

    With ``expected`` a copy of another SHA-256 is dropped and ``dest`` left as it was.
    """
    tmp = dest.with_name(dest.name + ".tmp")
    digest, size = hashlib.sha256(), 0
    try:
        with src.open("rb") as fin, tmp.open("wb") as fout:
            while chunk := fin.read(1 << 20):
                digest.update(chunk)
                fout.write(chunk)
                size += len(chunk)
            fout.flush()
            os.fsync(fout.fileno())
        if expected is not None and digest.hexdigest() != expected:
            tmp.unlink()
        else:
            os.replace(tmp, dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return digest.hexdigest(), size


def _blob_list(src: Path, manifest: dict[str, Any]) -> dict[str, str]:
    """The backup's blob files, key -> SHA-256, checked against the manifest."""
    if int(manifest.get("format", 1)) < 2:
        return {}  # a database-only backup (before blob files)
    path = src / str(manifest.get("blob_list", BLOB_LIST))
    if (digest := _sha256_file(path)) != manifest.get("blob_list_sha256"):
        raise BackupError(
            f"{path} has sha256 {digest}, the manifest says {manifest.get('blob_list_sha256')}"
        )
    listing: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        sha, _, name = line.partition("  ")
        listing[name.removeprefix(BLOBS + "/")] = sha
    if len(listing) != manifest.get("blob_files"):
        raise BackupError(
            f"{path} lists {len(listing)} files, the manifest says {manifest.get('blob_files')}"
        )
    return listing


class _Progress:
    """One ``\\r`` progress line, rewritten at most every :data:`PROGRESS_S`."""

    def __init__(self, out: TextIO | None) -> None:
        self.out, self.last = out, 0.0

    def __call__(self, text: str, *, done: bool = False) -> None:
        now = time.monotonic()
        if done or now - self.last >= PROGRESS_S:
            self.last = now
            _say(self.out, "\r" + text, end="\n" if done else "")


def _columns(con: sqlite3.Connection, table: str) -> set[str]:
    return {row[1] for row in con.execute(f"PRAGMA table_info({table})")}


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


def _say(out: TextIO | None, text: str, end: str = "\n") -> None:
    if out is not None:
        out.write(text + end)
        out.flush()
