"""What an upload's content is on disk, read straight from the data directory (no app code).

Beside SQLite the content is a file of the blob store (``uploads.content_key`` under
``<data dir>/blobs/``); uploads stored before revision 0006, and PostgreSQL ones, keep it
in ``upload_chunks``.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path


def database_file(con: sqlite3.Connection) -> Path:
    return Path(con.execute("PRAGMA database_list").fetchone()[2])


def content_path(con: sqlite3.Connection, upload_id: int) -> Path | None:
    """The upload's content file, or ``None`` when its content is in ``upload_chunks``."""
    row = con.execute("SELECT content_key FROM uploads WHERE id = ?", (upload_id,)).fetchone()
    if row is None or row[0] is None:
        return None
    return database_file(con).parent / "blobs" / row[0]


def stored_content(con: sqlite3.Connection, upload_id: int) -> bytes:
    """The stored bytes of an upload (empty if they are missing)."""
    path = content_path(con, upload_id)
    if path is not None:
        return path.read_bytes() if path.exists() else b""
    rows = con.execute(
        "SELECT data FROM upload_chunks WHERE upload_id = ? ORDER BY seq", (upload_id,)
    ).fetchall()
    return b"".join(r[0] for r in rows)
