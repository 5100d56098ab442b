"""``axiswatch migrate-db``: move an embedded (SQLite) install into PostgreSQL.

Every table is copied in foreign-key order into a freshly migrated, empty target, upload
content included (the ``upload_chunks`` rows, streamed a batch at a time so a large install
never sits in memory), sequences are moved past the copied ids, and then every upload's
content is read back *from the target* and its sha256 checked against the upload's record.
Stop the app first: the source must not change during the move.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path
from typing import TextIO

from sqlalchemy import Connection, Table, func, insert, select, text

from backend import migrations
from backend.db import Database
from backend.models import Base, Upload, UploadChunk

# Rows per insert batch, and the byte budget per batch of upload chunks (1 MiB each).
BATCH_ROWS = 500
BATCH_BYTES = 32 * 1024 * 1024


class MigrationError(RuntimeError):
    pass


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "migrate-db",
        help="copy an embedded install (SQLite, uploads included) into PostgreSQL and verify",
    )
    p.add_argument("--from-data-dir", type=Path, required=True, help="the embedded data dir")
    p.add_argument(
        "--to",
        required=True,
        help="target SQLAlchemy URL, e.g. postgresql+psycopg://axiswatch:PW@db/axiswatch "
        "(an empty database)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    source = args.from_data_dir / "axiswatch.db"
    if not source.is_file():
        print(f"axiswatch migrate-db: no database at {source}", file=sys.stderr)
        return 2
    try:
        migrate(f"sqlite:///{source.resolve()}", args.to, out=sys.stdout)
    except MigrationError as exc:
        print(f"axiswatch migrate-db: {exc}", file=sys.stderr)
        return 1
    return 0


def migrate(source_url: str, target_url: str, *, out: TextIO | None = None) -> dict[str, int]:
    """Copy ``source_url`` into ``target_url``; return rows copied per table."""
    src, dst = Database(source_url), Database(target_url)
    try:
        migrations.upgrade(src.engine)  # what the app would do at its next start anyway
        migrations.upgrade(dst.engine)
        copied: dict[str, int] = {}
        with src.engine.connect() as s, dst.engine.connect() as d:
            _require_empty(d)
            for table in Base.metadata.sorted_tables:
                copied[table.name] = _copy_table(s, d, table, out)
            if d.dialect.name == "postgresql":
                _advance_sequences(d)
            d.commit()
        _verify_uploads(dst, out)
        return copied
    finally:
        src.dispose()
        dst.dispose()


def _require_empty(d: Connection) -> None:
    for table in Base.metadata.sorted_tables:
        if d.scalar(select(func.count()).select_from(table)):
            raise MigrationError(
                f"target table {table.name} is not empty: migrate-db copies into an empty "
                "database only (create a new one)"
            )


def _copy_table(s: Connection, d: Connection, table: Table, out: TextIO | None) -> int:
    total = int(s.scalar(select(func.count()).select_from(table)) or 0)
    order = list(table.primary_key.columns)
    started = time.monotonic()
    done, batch, batch_bytes = 0, [], 0
    rows = s.execution_options(yield_per=BATCH_ROWS).execute(select(table).order_by(*order))
    for row in rows:
        values = dict(row._mapping)
        batch.append(values)
        if table.name == UploadChunk.__tablename__:
            batch_bytes += len(values["data"])
        if len(batch) >= BATCH_ROWS or batch_bytes >= BATCH_BYTES:
            d.execute(insert(table), batch)
            done += len(batch)
            batch, batch_bytes = [], 0
            _say(out, f"\r  {table.name}: {done}/{total} rows", end="")
    if batch:
        d.execute(insert(table), batch)
        done += len(batch)
    _say(out, f"\r  {table.name}: {done}/{total} rows ({time.monotonic() - started:.1f} s)")
    return done


def _advance_sequences(d: Connection) -> None:
    """Serial ids continue after the copied ones (explicit ids do not move a sequence)."""
    for table in Base.metadata.sorted_tables:
        if "id" not in table.c or not table.c.id.primary_key:
            continue
        d.execute(
            text(
                f"SELECT setval(pg_get_serial_sequence('{table.name}', 'id'), "
                f"COALESCE((SELECT MAX(id) FROM {table.name}), 1), "
                f"(SELECT MAX(id) FROM {table.name}) IS NOT NULL)"
            )
        )


def _verify_uploads(dst: Database, out: TextIO | None) -> None:
    """Read every upload back from the target and check its sha256."""
    with dst.read() as session:
        uploads = session.execute(select(Upload.id, Upload.sha256, Upload.size_bytes)).all()
    bad: list[int] = []
    with dst.engine.connect() as conn:
        for i, (upload_id, sha256, size) in enumerate(uploads, 1):
            digest, n = hashlib.sha256(), 0
            seqs = conn.scalars(
                select(UploadChunk.seq)
                .where(UploadChunk.upload_id == upload_id)
                .order_by(UploadChunk.seq)
            ).all()
            for seq in seqs:  # one chunk in memory at a time
                data = conn.scalar(
                    select(UploadChunk.data).where(
                        UploadChunk.upload_id == upload_id, UploadChunk.seq == seq
                    )
                )
                digest.update(data or b"")
                n += len(data or b"")
            if digest.hexdigest() != sha256 or n != size:
                bad.append(upload_id)
            _say(out, f"\r  verified {i}/{len(uploads)} uploads", end="")
    _say(out, f"\r  verified {len(uploads)}/{len(uploads)} uploads (sha256)")
    if bad:
        raise MigrationError(f"sha256 mismatch after the move for upload(s) {bad}")


def _say(out: TextIO | None, line: str, end: str = "\n") -> None:
    if out is not None:
        out.write(line + end)
        out.flush()
