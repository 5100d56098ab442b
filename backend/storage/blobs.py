"""Upload content and AE samples as files beside the SQLite database (the embedded default).

SQLite has one writer at a time. When every byte of an upload went into the database (its
content as BLOB chunks, its AE samples as BLOBs), each upload held the write lock for as
long as it took to write twice its size and checkpoint it, and 20 concurrent uploaders
queued behind each other (p99 of a 10 MB upload ~50 s). Now the bytes go to files first,
outside any transaction, and the transaction only records their keys:

1. the spooled file (and the AE sandbox's samples file) is fsync'd and renamed into
   ``<data dir>/blobs/`` (same file system as the spool: a rename, not a copy);
2. the directory entry is fsync'd;
3. the upload's rows, naming the keys, are committed (``synchronous=FULL``);
4. only then is the 201 sent.

A crash before 3 leaves a file no row names; :meth:`BlobStore.sweep` removes those at
start-up. A row never names a missing file. Files are never changed after 1: content is
keyed by its SHA-256 (the uploads table keeps one row per SHA-256) and samples by a random
token. PostgreSQL installs keep everything in the database (their workers may run on
other hosts, and PostgreSQL has no single-writer lock to spare).
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
from collections.abc import Iterable, Iterator
from functools import lru_cache
from pathlib import Path

from sqlalchemy.engine import URL, make_url

from backend.storage.fsync import fsync_dir, fsync_file

_KEY = re.compile(r"(content/[0-9a-f]{2}/[0-9a-f]{64}|samples/[0-9a-f]{2}/[0-9a-f]{32}\.f32)")
READ_CHUNK = 1 << 20


class BlobStore:
    """Immutable files under ``root``, named by keys the database rows hold."""

    def __init__(self, root: Path) -> None:
        self.root = root

    @staticmethod
    def content_key(sha256: str) -> str:
        """The key of content with this SHA-256 (hex)."""
        return f"content/{sha256[:2]}/{sha256}"

    @staticmethod
    def new_samples_key() -> str:
        """A fresh key for an AE samples file (float32, little-endian)."""
        token = secrets.token_hex(16)
        return f"samples/{token[:2]}/{token}.f32"

    def path(self, key: str) -> Path:
        """The file of ``key``; a key not of this store's own forms is refused."""
        if not _KEY.fullmatch(key):
            raise ValueError(f"not a blob key: {key!r}")
        return self.root / key

    def put(self, src: Path, key: str) -> str:
        """Move ``src`` to ``key`` durably (file and directory entry fsync'd); return ``key``.

        ``src`` should be on the same file system (the spool is): then this is a rename.
        """
        dest = self.path(key)
        dest.parent.mkdir(parents=True, exist_ok=True)
        fsync_file(src)
        try:
            os.replace(src, dest)
        except OSError:  # another file system: copy, then the same guarantees
            tmp = dest.with_name(dest.name + f".tmp{os.getpid()}")
            shutil.copyfile(src, tmp)
            fsync_file(tmp)
            os.replace(tmp, dest)
            src.unlink(missing_ok=True)
        fsync_dir(dest.parent)
        return key

    def read(self, key: str) -> Iterator[bytes]:
        """The file of ``key``, a chunk at a time."""
        with self.path(key).open("rb") as f:
            while chunk := f.read(READ_CHUNK):
                yield chunk

    def size(self, key: str) -> int:
        return self.path(key).stat().st_size

    def keys(self) -> Iterator[str]:
        """Every key with a file in the store."""
        for kind in ("content", "samples"):
            base = self.root / kind
            if not base.is_dir():
                continue
            for path in base.glob("*/*"):
                key = path.relative_to(self.root).as_posix()
                if _KEY.fullmatch(key):
                    yield key

    def sweep(self, referenced: Iterable[str]) -> int:
        """Remove files no row names (a crash between rename and commit); return how many.

        Only safe while nothing is being uploaded (start-up, under the single-writer lock).
        """
        keep = set(referenced)
        removed = 0
        for key in list(self.keys()):
            if key not in keep:
                self.path(key).unlink(missing_ok=True)
                removed += 1
        # half-copied files of put's cross-file-system fallback (or of a restore)
        for kind in ("content", "samples"):
            for path in (self.root / kind).glob("*/*.tmp*"):
                path.unlink(missing_ok=True)
                removed += 1
        return removed


@lru_cache(maxsize=16)
def _store_for(url: str) -> BlobStore | None:
    parsed = make_url(url)
    if not parsed.drivername.startswith("sqlite") or parsed.database in (None, "", ":memory:"):
        return None
    return BlobStore(Path(parsed.database).resolve().parent / "blobs")


def blob_store(url: str | URL) -> BlobStore | None:
    """The store beside a SQLite database file (``<its dir>/blobs``); ``None`` otherwise."""
    return _store_for(url if isinstance(url, str) else url.render_as_string(hide_password=False))
