"""One writer process per SQLite data dir.

SQLite releases before 3.51.3 can corrupt a WAL database when several processes write and
checkpoint at once (the WAL-reset bug; Debian 12 ships 3.40.1). The embedded default is
one server process: :func:`claim` takes an exclusive lock on ``<data dir>/axiswatch.lock``
for the server's lifetime, so a second server (or worker) on the same data dir is refused
with a message pointing at PostgreSQL. The offline admin commands (``user create``,
``token create``) write a few rows with auto-checkpoints off and never checkpoint (the
server does), which keeps them out of the checkpoint race; the HTTP API does the same
online.
"""

from __future__ import annotations

import fcntl
import os
import sqlite3
from pathlib import Path
from typing import IO

FIXED_IN = (3, 51, 3)


def sqlite_version() -> tuple[int, ...]:
    return tuple(int(p) for p in sqlite3.sqlite_version.split("."))


def multiprocess_safe() -> bool:
    """True if this SQLite library can take several writer processes on one WAL file."""
    return sqlite_version() >= FIXED_IN


class DataDirBusyError(RuntimeError):
    """Another process writes this data dir."""


def claim(data_dir: Path) -> IO[str]:
    """Hold the data dir's writer lock; keep the returned file open while writing."""
    data_dir.mkdir(parents=True, exist_ok=True)
    path = data_dir / "axiswatch.lock"
    handle = path.open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        advice = (
            f"SQLite {sqlite3.sqlite_version} can corrupt a WAL database with several "
            "writer processes (fixed in 3.51.3)"
            if not multiprocess_safe()
            else "the embedded database takes one writer process"
        )
        raise DataDirBusyError(
            f"{data_dir} is in use by {holder}: {advice}. Stop it, or point several "
            "processes at PostgreSQL (AXISWATCH_DATABASE_URL)."
        ) from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"AxisWatch pid {os.getpid()}\n")
    handle.flush()
    return handle
