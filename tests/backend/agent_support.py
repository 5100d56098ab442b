"""Helpers shared by the agent, crash-safety and backup tests and the load benchmark."""

from __future__ import annotations

import io
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.backend import stored

REPO = Path(__file__).resolve().parents[2]


def cli_token(
    data_dir: Path,
    *,
    role: str = "uploader",
    machine: str | None = "GEISS",
    name: str = "",
    env: dict[str, str] | None = None,
) -> str:
    """A token from ``axiswatch token create`` (the token is the last line it prints)."""
    args = [
        sys.executable,
        "-m",
        "backend.cli",
        "token",
        "create",
        "--data-dir",
        str(data_dir),
        "--role",
        role,
        "--name",
        name or f"tests-{role}",
    ]
    if machine is not None:
        args += ["--machine", machine]
    out = subprocess.run(
        args,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **(env or {})},
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1].strip()


def make_token_file(
    data_dir: Path, dest: Path, *, machine: str | None = "GEISS", role: str = "uploader"
) -> Path:
    """Write a token for ``role`` (scoped to ``machine``) to ``dest``."""
    dest.write_text(cli_token(data_dir, role=role, machine=machine) + "\n", encoding="utf-8")
    return dest


def npy_bytes(seed: int, n: int = 5_000) -> bytes:
    """A small valid .npy file (an AE-like record in volts), unique per seed."""
    buf = io.BytesIO()
    np.save(buf, np.random.default_rng(seed).normal(0, 0.004, n).astype(np.float32))
    return buf.getvalue()


def ro(db_path: Path) -> sqlite3.Connection:
    """A read-only connection to the server's SQLite file."""
    return sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)


def upload_rows(db_path: Path) -> list[tuple[int, str, int]]:
    """``(id, sha256, size_bytes)`` of every upload, read from the file itself."""
    con = ro(db_path)
    try:
        return [
            (int(i), str(s), int(n))
            for i, s, n in con.execute("SELECT id, sha256, size_bytes FROM uploads ORDER BY id")
        ]
    finally:
        con.close()


def stored_content(con: sqlite3.Connection, upload_id: int) -> bytes:
    """The stored bytes of an upload (:func:`tests.backend.stored.stored_content`)."""
    return stored.stored_content(con, upload_id)
