"""The agent's durable queue: one small SQLite file in the state directory.

A file is written here as ``pending`` — path, size, mtime, SHA-256, metadata and its
``Idempotency-Key`` — in a committed, fsync'd transaction (``synchronous=FULL``) *before*
the first byte is sent, and marked ``stored`` only after the server's 2xx. So a crash or
restart at any moment leaves either a pending row (sent again with the same key: the
server answers with the first upload, stored once) or a stored row (never sent again).

One agent per state directory: an exclusive ``flock`` on ``agent.lock`` keeps a second
agent from sending the same queue twice.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Literal

from backend.storage.fsync import fsync_dir

State = Literal["pending", "stored", "rejected", "gone"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS files (
    id INTEGER PRIMARY KEY,
    path TEXT NOT NULL,
    size INTEGER NOT NULL,
    mtime_ns INTEGER NOT NULL,
    sha256 TEXT NOT NULL,
    key TEXT NOT NULL,
    fields TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('pending', 'stored', 'rejected', 'gone')),
    attempts INTEGER NOT NULL DEFAULT 0,
    next_at REAL NOT NULL DEFAULT 0,
    status INTEGER,
    message TEXT NOT NULL DEFAULT '',
    upload_id INTEGER,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    UNIQUE (path, sha256)
);
CREATE INDEX IF NOT EXISTS files_due ON files (state, next_at);
"""


class QueueLockedError(RuntimeError):
    """Another agent holds this state directory."""


@dataclass(frozen=True)
class Entry:
    id: int
    path: Path
    size: int
    mtime_ns: int
    sha256: str
    key: str
    fields: dict[str, str]
    state: State
    attempts: int
    next_at: float
    status: int | None
    message: str
    upload_id: int | None


class Queue:
    """The queue file ``<state_dir>/queue.db``, locked for this process while open."""

    def __init__(self, state_dir: Path) -> None:
        state_dir.mkdir(parents=True, exist_ok=True)
        self.path = state_dir / "queue.db"
        self._lock: IO[str] | None = (state_dir / "agent.lock").open("a")
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            self._lock = None
            raise QueueLockedError(
                f"another axiswatch agent is using {state_dir} (lock {state_dir / 'agent.lock'})"
            ) from None
        # One connection, serialised by a lock: the agent may be driven from another thread.
        self._mutex = threading.RLock()
        self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(_SCHEMA)
        fsync_dir(state_dir)

    def close(self) -> None:
        self._db.close()
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __enter__(self) -> Queue:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def latest_by_path(self) -> dict[Path, tuple[int, int]]:
        """``path -> (size, mtime_ns)`` of the newest entry of every path ever queued."""
        rows = self._query(
            "SELECT path, size, mtime_ns FROM files WHERE id IN "
            "(SELECT max(id) FROM files GROUP BY path)"
        )
        return {Path(str(p)): (int(s), int(m)) for p, s, m in rows}  # type: ignore[call-overload]

    def enqueue(
        self,
        path: Path,
        size: int,
        mtime_ns: int,
        sha256: str,
        key: str,
        fields: dict[str, str],
    ) -> int | None:
        """Add a pending file; None (and only the size/mtime refreshed) when the same
        content under the same path is queued already."""
        now = time.time()
        with self._tx():
            row = self._db.execute(
                "SELECT id FROM files WHERE path = ? AND sha256 = ?", (str(path), sha256)
            ).fetchone()
            if row is not None:
                self._db.execute(
                    "UPDATE files SET size = ?, mtime_ns = ?, updated_at = ? WHERE id = ?",
                    (size, mtime_ns, now, row[0]),
                )
                return None
            cur = self._db.execute(
                "INSERT INTO files (path, size, mtime_ns, sha256, key, fields, state, "
                "created_at, updated_at) VALUES (?, ?, ?, ?, ?, ?, 'pending', ?, ?)",
                (str(path), size, mtime_ns, sha256, key, json.dumps(fields), now, now),
            )
            return cur.lastrowid

    def due(self, now: float | None = None, limit: int = 100) -> list[Entry]:
        """Pending entries whose retry time has come, oldest first."""
        rows = self._query(
            f"SELECT {_COLUMNS} FROM files WHERE state = 'pending' AND next_at <= ? "
            "ORDER BY next_at, id LIMIT ?",
            (time.time() if now is None else now, limit),
        )
        return [_entry(r) for r in rows]

    def next_due_at(self) -> float | None:
        [row] = self._query("SELECT min(next_at) FROM files WHERE state = 'pending'")
        return None if row[0] is None else float(row[0])  # type: ignore[arg-type]

    def finish(
        self,
        entry_id: int,
        state: State,
        *,
        status: int | None,
        message: str,
        upload_id: int | None = None,
    ) -> None:
        """Record a final outcome (stored, rejected, gone)."""
        with self._tx():
            self._db.execute(
                "UPDATE files SET state = ?, status = ?, message = ?, upload_id = ?, "
                "attempts = attempts + 1, updated_at = ? WHERE id = ?",
                (state, status, message[:2000], upload_id, time.time(), entry_id),
            )

    def defer(self, entry_id: int, next_at: float, *, status: int | None, message: str) -> None:
        """Record a failed attempt and when to try again."""
        with self._tx():
            self._db.execute(
                "UPDATE files SET attempts = attempts + 1, next_at = ?, status = ?, "
                "message = ?, updated_at = ? WHERE id = ?",
                (next_at, status, message[:2000], time.time(), entry_id),
            )

    def entries(self) -> list[Entry]:
        rows = self._query(f"SELECT {_COLUMNS} FROM files ORDER BY id")
        return [_entry(r) for r in rows]

    def counts(self) -> dict[str, int]:
        rows = self._query("SELECT state, count(*) FROM files GROUP BY state")
        return {str(state): int(n) for state, n in rows}  # type: ignore[call-overload]

    def _query(self, sql: str, params: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
        with self._mutex:
            return self._db.execute(sql, params).fetchall()

    @contextlib.contextmanager
    def _tx(self) -> Iterator[None]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT`` (fsync'd: ``synchronous=FULL``)."""
        with self._mutex:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")


_COLUMNS = (
    "id, path, size, mtime_ns, sha256, key, fields, state, attempts, next_at, status, "
    "message, upload_id"
)


def _entry(row: tuple[object, ...]) -> Entry:
    (id_, path, size, mtime_ns, sha, key, fields, state, attempts, next_at, status, msg, up) = row
    return Entry(
        id=int(id_),  # type: ignore[call-overload]
        path=Path(str(path)),
        size=int(size),  # type: ignore[call-overload]
        mtime_ns=int(mtime_ns),  # type: ignore[call-overload]
        sha256=str(sha),
        key=str(key),
        fields=json.loads(str(fields)),
        state=str(state),  # type: ignore[arg-type]
        attempts=int(attempts),  # type: ignore[call-overload]
        next_at=float(next_at),  # type: ignore[arg-type]
        status=None if status is None else int(status),  # type: ignore[call-overload]
        message=str(msg),
        upload_id=None if up is None else int(up),  # type: ignore[call-overload]
    )
