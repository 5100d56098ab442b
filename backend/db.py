"""Database engine and sessions.

SQLite (the embedded default) is opened for durability and one writer at a time:
WAL journal, ``synchronous=FULL`` (WAL + NORMAL can lose the last commits on power loss),
foreign keys on, a busy timeout, and every write transaction started with
``BEGIN IMMEDIATE`` so two writers never both read then fail to upgrade their lock
("database is locked"). Read-only sessions use a deferred ``BEGIN`` and never block.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

from backend.storage.blobs import blob_store

READ_ONLY = "axiswatch_read_only"


def make_engine(url: str, *, busy_timeout_ms: int = 10_000, checkpoints: bool = True) -> Engine:
    """Create the engine; for SQLite install the pragmas and the ``BEGIN IMMEDIATE`` hook."""
    if not url.startswith("sqlite"):
        return create_engine(url, pool_pre_ping=True)

    engine = create_engine(url, connect_args={"check_same_thread": False})

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Hand transaction control to SQLAlchemy's "begin" event below (pysqlite would
        # otherwise emit its own deferred BEGIN lazily before the first DML).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.execute("PRAGMA foreign_keys=ON")
        if not checkpoints:  # a short-lived admin process beside the server: never checkpoint
            cursor.execute("PRAGMA wal_autocheckpoint=0")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Any) -> None:
        if conn.get_execution_options().get(READ_ONLY):
            conn.exec_driver_sql("BEGIN")
        else:
            conn.exec_driver_sql("BEGIN IMMEDIATE")

    return engine


class Database:
    """The engine plus the two kinds of session the app uses."""

    def __init__(
        self, url: str, *, busy_timeout_ms: int = 10_000, checkpoints: bool = True
    ) -> None:
        self.url = url
        self.engine = make_engine(url, busy_timeout_ms=busy_timeout_ms, checkpoints=checkpoints)
        self._write = sessionmaker(self.engine, expire_on_commit=False)
        self._read = sessionmaker(
            self.engine.execution_options(**{READ_ONLY: True}), expire_on_commit=False
        )
        # SQLite has one writer at a time: writers of this process queue here, in order,
        # instead of spinning in SQLite's busy handler (which gives up after the busy
        # timeout with "database is locked" when a big upload holds the write lock long).
        self._writer = threading.RLock() if url.startswith("sqlite") else None
        # Upload content and AE samples as files beside a SQLite file (backend/storage/blobs.py)
        self.blobs = blob_store(url)

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite), committed on success."""
        with self._writer or contextlib.nullcontext(), self._write.begin() as session:
            yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only session; nothing it does is committed. Objects loaded in it stay
        readable after it closes (closing releases the connection without expiring them)."""
        with self._read() as session:
            yield session

    def dispose(self) -> None:
        self.engine.dispose()
