"""``axiswatch migrate-db``: move an embedded (SQLite) install into PostgreSQL.

Every table is copied in foreign-key order into a freshly migrated, empty target, upload
content included, streamed a batch at a time so a large install never sits in memory.
PostgreSQL has no blob store (:mod:`backend.storage.blobs`), so what the source keeps in
blob files moves into the database: an upload's content file becomes ``upload_chunks``
rows (``AXISWATCH_BLOB_CHUNK_BYTES`` each, as the app writes them) and its content key is
NULL in the target; an AE record's ``n`` float32 from ``samples_offset`` of its samples
file become its ``samples`` BLOB (key and offset NULL). Uploads stored before the blob
store (``upload_chunks`` already) are copied as they are. Then sequences are moved past
the copied ids, and every upload's content is read back *from the target* and its sha256
checked against the upload's record (and every AE record's samples against ``4 * n``
bytes). Stop the app first: the source must not change during the move.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TextIO, cast

from sqlalchemy import Connection, Table, func, insert, select, text

from backend import migrations
from backend.db import Database
from backend.models import AERecordRow, Base, Upload, UploadChunk
from backend.storage.blobs import BlobStore

# Rows per insert batch, and the byte budget per batch of upload chunks (1 MiB each) or AE
# records (samples inline): memory holds one batch, plus one record.
BATCH_ROWS = 500
BATCH_BYTES = 32 * 1024 * 1024

Row = dict[str, Any]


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
    from backend.settings import get_settings

    chunk_bytes = get_settings(data_dir=args.from_data_dir).blob_chunk_bytes
    try:
        migrate(f"sqlite:///{source.resolve()}", args.to, chunk_bytes=chunk_bytes, out=sys.stdout)
    except MigrationError as exc:
        print(f"axiswatch migrate-db: {exc}", file=sys.stderr)
        return 1
    return 0


def migrate(
    source_url: str,
    target_url: str,
    *,
    chunk_bytes: int = 1024 * 1024,
    out: TextIO | None = None,
) -> dict[str, int]:
    """Copy ``source_url`` into ``target_url``; return rows written per table.

    ``chunk_bytes`` is the size of the ``upload_chunks`` rows made from content files.
    """
    src, dst = Database(source_url), Database(target_url)
    try:
        migrations.upgrade(src.engine)  # what the app would do at its next start anyway
        migrations.upgrade(dst.engine)
        copied: dict[str, int] = {}
        with src.engine.connect() as s, dst.engine.connect() as d:
            _require_empty(d)
            samples = _SamplesReader(src.blobs)
            try:
                for table in Base.metadata.sorted_tables:
                    if table.name == Upload.__tablename__:
                        copied[table.name] = _copy_table(s, d, table, out, _no_content_key)
                    elif table.name == AERecordRow.__tablename__:
                        copied[table.name] = _copy_table(s, d, table, out, samples.inline)
                    else:
                        copied[table.name] = _copy_table(s, d, table, out)
                    if table.name == UploadChunk.__tablename__:
                        copied[table.name] += _chunk_content_files(
                            s, d, src.blobs, chunk_bytes, out
                        )
            finally:
                samples.close()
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


class _Inserts:
    """Rows for one target table, inserted a batch at a time (``BATCH_ROWS`` rows or
    ``BATCH_BYTES`` of BLOBs, whichever comes first): memory holds one batch."""

    def __init__(self, d: Connection, table: Table) -> None:
        self.d, self.table = d, table
        self.done = 0
        self._batch: list[Row] = []
        self._bytes = 0

    def add(self, row: Row, blob_bytes: int = 0) -> bool:
        """Queue ``row``; ``True`` when that filled a batch and it was inserted."""
        self._batch.append(row)
        self._bytes += blob_bytes
        if len(self._batch) < BATCH_ROWS and self._bytes < BATCH_BYTES:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        if self._batch:
            self.d.execute(insert(self.table), self._batch)
            self.done += len(self._batch)
            self._batch, self._bytes = [], 0


def _copy_table(
    s: Connection,
    d: Connection,
    table: Table,
    out: TextIO | None,
    transform: Callable[[Row], Row] | None = None,
) -> int:
    total = int(s.scalar(select(func.count()).select_from(table)) or 0)
    order = list(table.primary_key.columns)
    started = time.monotonic()
    inserts = _Inserts(d, table)
    blob = {UploadChunk.__tablename__: "data", AERecordRow.__tablename__: "samples"}.get(table.name)
    rows = s.execution_options(yield_per=BATCH_ROWS).execute(select(table).order_by(*order))
    for row in rows:
        values = dict(row._mapping)
        if transform is not None:
            values = transform(values)
        if inserts.add(values, len(values[blob]) if blob else 0):
            _say(out, f"\r  {table.name}: {inserts.done}/{total} rows", end="")
    inserts.flush()
    elapsed = time.monotonic() - started
    _say(out, f"\r  {table.name}: {inserts.done}/{total} rows ({elapsed:.1f} s)")
    return inserts.done


def _no_content_key(row: Row) -> Row:
    """The target keeps the content in ``upload_chunks`` (written by _chunk_content_files)."""
    return {**row, "content_key": None}


def _chunk_content_files(
    s: Connection, d: Connection, blobs: BlobStore | None, chunk_bytes: int, out: TextIO | None
) -> int:
    """``upload_chunks`` rows for every source upload whose content is a blob file."""
    uploads = s.execute(
        select(Upload.id, Upload.content_key)
        .where(Upload.content_key.is_not(None))
        .order_by(Upload.id)
    ).all()
    if not uploads:
        return 0
    if blobs is None:
        raise MigrationError("the source names content files but is not a SQLite file")
    started = time.monotonic()
    inserts = _Inserts(d, cast(Table, UploadChunk.__table__))
    for i, (upload_id, key) in enumerate(uploads, 1):
        for seq, data in enumerate(_read_chunks(blobs, str(key), chunk_bytes, upload_id)):
            inserts.add({"upload_id": upload_id, "seq": seq, "data": data}, len(data))
        _say(out, f"\r  upload content files: {i}/{len(uploads)} uploads", end="")
    inserts.flush()
    _say(
        out,
        f"\r  upload content files: {len(uploads)}/{len(uploads)} uploads, {inserts.done} "
        f"chunks ({time.monotonic() - started:.1f} s)",
    )
    return inserts.done


def _read_chunks(blobs: BlobStore, key: str, chunk_bytes: int, upload_id: int) -> Iterator[bytes]:
    try:
        f = blobs.path(key).open("rb")
    except (OSError, ValueError) as exc:
        raise MigrationError(
            f"the content file of upload {upload_id} cannot be read: {exc}"
        ) from None
    with f:
        while chunk := f.read(chunk_bytes):
            yield chunk


class _SamplesReader:
    """Turns AE rows that point into a samples file into rows with their samples BLOB.

    Rows come in id order, so one upload's records (one file) follow each other: the file
    stays open until the next one is needed, and only one record is read at a time.
    """

    def __init__(self, blobs: BlobStore | None) -> None:
        self.blobs = blobs
        self.key: str | None = None
        self.file: IO[bytes] | None = None

    def inline(self, row: Row) -> Row:
        key = row["samples_key"]
        if key is None:
            return row
        f = self._open(key, row)
        f.seek(4 * int(row["samples_offset"] or 0))
        data = f.read(4 * int(row["n"]))
        if len(data) != 4 * int(row["n"]):
            raise MigrationError(
                f"the samples file {key} of AE record {row['id']} (upload {row['upload_id']}) "
                f"is short: {len(data)} of {4 * int(row['n'])} bytes"
            )
        return {**row, "samples": data, "samples_key": None, "samples_offset": None}

    def _open(self, key: str, row: Row) -> IO[bytes]:
        if self.file is not None and key == self.key:
            return self.file
        self.close()
        if self.blobs is None:
            raise MigrationError("the source names AE samples files but is not a SQLite file")
        try:
            self.file = self.blobs.path(key).open("rb")
        except (OSError, ValueError) as exc:
            raise MigrationError(
                f"the samples file of AE record {row['id']} (upload {row['upload_id']}) "
                f"cannot be read: {exc}"
            ) from None
        self.key = key
        return self.file

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
        self.file, self.key = None, None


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
        # PostgreSQL reads a TOASTed value's length from its header, not its bytes
        short = conn.scalars(
            select(AERecordRow.upload_id)
            .where(func.length(AERecordRow.samples) != 4 * AERecordRow.n)
            .distinct()
            .order_by(AERecordRow.upload_id)
        ).all()
        unmoved = conn.scalars(
            select(Upload.id).where(Upload.content_key.is_not(None)).order_by(Upload.id)
        ).all()
    _say(out, f"\r  verified {len(uploads)}/{len(uploads)} uploads (sha256)")
    if bad:
        raise MigrationError(f"sha256 mismatch after the move for upload(s) {bad}")
    if short:
        raise MigrationError(f"AE samples not 4 * n bytes after the move for upload(s) {short}")
    if unmoved:
        raise MigrationError(f"upload(s) {unmoved} still name a content file in the target")


def _say(out: TextIO | None, line: str, end: str = "\n") -> None:
    if out is not None:
        out.write(line + end)
        out.flush()
