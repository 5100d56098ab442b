"""Make a spooled upload durable: validate its metadata, then one short write transaction.

The slow part (receiving the body) happened before, into the spool file; here it is
parsed in full, then (beside SQLite) fsync'd and renamed into the blob store with the AE
samples file (:mod:`backend.storage.blobs`), and the ``uploads`` row naming them is
committed in one short ``BEGIN IMMEDIATE`` transaction. On PostgreSQL the file is copied
into ``upload_chunks`` rows in that transaction instead. Either way a row never exists
without its content, a slow client never holds the write lock, and the 201 is sent only
after the commit.
"""

from __future__ import annotations

import hashlib
import math
import re
import secrets
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import func, insert, select
from sqlalchemy.orm import Session

from backend.db import Database
from backend.ingest.sniff import HEAD_BYTES, KINDS, sniff_kind
from backend.models import AERecordRow, Axis, IdempotencyKey, Job, Machine, Upload, UploadChunk
from backend.services.ingest import AxisInfo, ingest, samples_path
from backend.storage.blobs import BlobStore, blob_store
from backend.storage.spool import SPOOL_SUFFIX, SpooledFile

MM_PER_MIN = 1e-3 / 60.0  # 1 mm/min in m/s
MAX_FEED_MM_MIN = 200_000.0  # chosen because 4x the GEISS rapid traverse (50000 mm/min)


class UploadError(Exception):
    """Bad upload input; ``field`` names the form field at fault when there is one."""

    def __init__(self, status_code: int, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.status_code = status_code
        self.message = message
        self.field = field


@dataclass(frozen=True)
class UploadMeta:
    """Upload metadata in SI, validated."""

    machine: str
    axis: str | None = None
    direction: str | None = None
    feed_m_s: float | None = None
    recorded_at: datetime | None = None
    label: str = ""
    is_demo: bool = False


def parse_meta(fields: Mapping[str, str]) -> UploadMeta:
    """Validate the form fields ``machine``, ``axis``, ``direction``, ``feed_mm_min``,
    ``recorded_at`` and ``label``; raise :class:`UploadError` naming the first bad one."""
    machine = fields.get("machine", "").strip()
    if not machine:
        raise UploadError(422, "form field 'machine' is required", "machine")
    axis = fields.get("axis", "").strip() or None
    direction = fields.get("direction", "").strip() or None
    if direction not in (None, "+", "-"):
        raise UploadError(
            422, f"form field 'direction' must be '+' or '-', got {direction!r}", "direction"
        )
    feed_m_s = None
    if raw := fields.get("feed_mm_min", "").strip():
        try:
            feed_mm_min = float(raw)
        except ValueError:
            raise UploadError(
                422, f"form field 'feed_mm_min' is not a number: {raw!r}", "feed_mm_min"
            ) from None
        if not math.isfinite(feed_mm_min) or not 0 < feed_mm_min <= MAX_FEED_MM_MIN:
            raise UploadError(
                422,
                f"form field 'feed_mm_min' must be in (0, {MAX_FEED_MM_MIN:g}] mm/min",
                "feed_mm_min",
            )
        feed_m_s = feed_mm_min * MM_PER_MIN
    recorded_at = None
    if raw := fields.get("recorded_at", "").strip():
        try:
            recorded_at = datetime.fromisoformat(raw.replace("Z", "+00:00"))
        except ValueError:
            raise UploadError(
                422, f"form field 'recorded_at' is not an ISO 8601 time: {raw!r}", "recorded_at"
            ) from None
        if recorded_at.tzinfo is None:
            recorded_at = recorded_at.replace(tzinfo=UTC)
    label = fields.get("label", "").strip()[:128]
    return UploadMeta(machine, axis, direction, feed_m_s, recorded_at, label)


def store(
    db: Database,
    spooled: SpooledFile,
    meta: UploadMeta,
    *,
    chunk_bytes: int,
    fields: Mapping[str, str] | None = None,
    idempotency_key: str | None = None,
) -> tuple[int, bool]:
    """Parse and store a spooled file with its metadata. Returns ``(upload_id, created)``.

    The same content (by SHA-256) stored before returns that upload and ``created=False``.
    A file that fails to parse raises :class:`~backend.ingest.errors.IngestError` and
    nothing is stored. The spool file is removed in every case.
    """
    try:
        if any(not ch.isprintable() for ch in spooled.filename):
            raise UploadError(
                422, "the file name contains control characters (e.g. NUL); rename the file", "file"
            )
        if spooled.size == 0:
            raise UploadError(422, "the uploaded file is empty", "file")
        kind = sniff_kind(spooled.head)
        if kind is None:
            raise UploadError(
                415,
                "file content is not a supported format; expected one of: "
                + ", ".join(KINDS.values()),
                "file",
            )
        with db.read() as session:
            _, axis, axes = _resolve_axis(session, meta)
            existing = session.scalar(select(Upload.id).where(Upload.sha256 == spooled.sha256))
        if existing is not None:
            if idempotency_key:
                with db.write() as session:
                    _remember_key(session, idempotency_key, existing)
            return existing, False
        # The slow part, outside any transaction: parse the whole file.
        ingested = ingest(spooled.path, kind, spooled.head, fields or {}, axes)
        # Beside SQLite the bytes become files before the (then short) write transaction:
        # fsync'd and renamed into the blob store, so the commit below only names them.
        content_key = samples_key = None
        blobs = db.blobs
        if blobs is not None:
            content_key = blobs.put(spooled.path, blobs.content_key(spooled.sha256))
            if ingested.samples_file is not None:
                samples_key = blobs.put(ingested.samples_file, blobs.new_samples_key())
        with db.write() as session:
            machine, axis, _ = _resolve_axis(session, meta)
            existing = session.scalar(select(Upload.id).where(Upload.sha256 == spooled.sha256))
            if existing is not None:  # the same file arrived twice at once
                _remember_key(session, idempotency_key, existing)
                if blobs is not None and samples_key is not None:  # the other upload has
                    blobs.path(samples_key).unlink(missing_ok=True)  # its own samples file
                return existing, False
            upload = Upload(
                machine_id=machine.id,
                axis_id=axis.id if axis else None,
                original_filename=_display_name(spooled.filename),
                kind=ingested.kind,
                size_bytes=spooled.size,
                sha256=spooled.sha256,
                direction=meta.direction,
                feed_m_s=meta.feed_m_s,
                recorded_at=meta.recorded_at,
                status="queued" if ingested.jobs else "stored",
                summary=ingested.summary,
                is_demo=meta.is_demo,
                label=meta.label,
                content_key=content_key,
            )
            session.add(upload)
            session.flush()
            if content_key is None:
                _write_chunks(session, upload.id, spooled.path, chunk_bytes)
            ingested.persist(session, upload.id, samples_key, content_key)
            _remember_key(session, idempotency_key, upload.id)
            session.add_all(
                Job(upload_id=upload.id, kind=k, args=ingested.job_args.get(k, {}))
                for k in ingested.jobs
            )
            return upload.id, True
    finally:
        spooled.path.unlink(missing_ok=True)
        samples_path(spooled.path).unlink(missing_ok=True)


IDEMPOTENCY_KEY = re.compile(r"[A-Za-z0-9._:-]{8,128}")


def check_idempotency_key(key: str | None) -> str | None:
    """The ``Idempotency-Key`` header, validated (8-128 of ``A-Za-z0-9._:-``)."""
    if key is None:
        return None
    if not IDEMPOTENCY_KEY.fullmatch(key):
        raise UploadError(
            400,
            "Idempotency-Key must be 8-128 characters of A-Z a-z 0-9 . _ : -",
            "Idempotency-Key",
        )
    return key


def upload_for_key(db: Database, key: str | None) -> int | None:
    """The upload an earlier request with this key stored, if any."""
    if key is None:
        return None
    with db.read() as session:
        return session.scalar(select(IdempotencyKey.upload_id).where(IdempotencyKey.key == key))


def _remember_key(session: Session, key: str | None, upload_id: int) -> None:
    if key is not None and session.get(IdempotencyKey, key) is None:
        session.add(IdempotencyKey(key=key, upload_id=upload_id))


def store_bytes(
    db: Database,
    spool_dir: Path,
    content: bytes,
    filename: str,
    meta: UploadMeta,
    *,
    chunk_bytes: int,
) -> tuple[int, bool]:
    """Store content generated in-process (demo data) through the same path as an upload."""
    spool_dir.mkdir(parents=True, exist_ok=True)
    path = spool_dir / (secrets.token_hex(16) + SPOOL_SUFFIX)
    path.write_bytes(content)
    spooled = SpooledFile(
        path, filename, len(content), hashlib.sha256(content).hexdigest(), content[:HEAD_BYTES]
    )
    return store(db, spooled, meta, chunk_bytes=chunk_bytes)


def iter_content(session: Session, upload_id: int) -> Iterator[bytes]:
    """The stored content, chunk by chunk, in order."""
    key = session.scalar(select(Upload.content_key).where(Upload.id == upload_id))
    if key is not None:
        yield from _blobs(session).read(key)
        return
    seqs = session.scalars(
        select(UploadChunk.seq).where(UploadChunk.upload_id == upload_id).order_by(UploadChunk.seq)
    ).all()
    for seq in seqs:
        data = session.scalar(
            select(UploadChunk.data).where(
                UploadChunk.upload_id == upload_id, UploadChunk.seq == seq
            )
        )
        if data is not None:
            yield data


def stored_size(session: Session, upload_id: int) -> int:
    key = session.scalar(select(Upload.content_key).where(Upload.id == upload_id))
    if key is not None:
        try:
            return _blobs(session).size(key)
        except FileNotFoundError:
            return 0
    return int(
        session.scalar(
            select(func.coalesce(func.sum(func.length(UploadChunk.data)), 0)).where(
                UploadChunk.upload_id == upload_id
            )
        )
        or 0
    )


def sweep_blobs(db: Database) -> int:
    """Remove blob files no row names (a crash between rename and commit); at start-up."""
    if db.blobs is None:
        return 0
    with db.write() as session:  # no upload can commit a new key meanwhile
        named = set(
            session.scalars(select(Upload.content_key).where(Upload.content_key.is_not(None)))
        )
        named |= set(
            session.scalars(
                select(AERecordRow.samples_key)
                .where(AERecordRow.samples_key.is_not(None))
                .distinct()
            )
        )
        return db.blobs.sweep(k for k in named if k)


def _blobs(session: Session) -> BlobStore:
    store = blob_store(session.get_bind().engine.url)
    if store is None:
        raise RuntimeError("an upload names a content file but the database is not SQLite")
    return store


def _resolve_axis(session: Session, meta: UploadMeta) -> tuple[Machine, Axis | None, AxisInfo]:
    machine = session.scalar(select(Machine).where(Machine.name == meta.machine))
    if machine is None:
        known = ", ".join(session.scalars(select(Machine.name).order_by(Machine.name))) or "none"
        raise UploadError(422, f"unknown machine {meta.machine!r} (known: {known})", "machine")
    info = AxisInfo(
        upload_axis=meta.axis,
        rotary=frozenset(a.name for a in machine.axes if a.kind == "rotary"),
        known=frozenset(a.name for a in machine.axes),
    )
    if meta.axis is None:
        return machine, None, info
    for axis in machine.axes:
        if axis.name == meta.axis:
            return machine, axis, info
    known = ", ".join(a.name for a in machine.axes)
    raise UploadError(
        422, f"unknown axis {meta.axis!r} on machine {machine.name!r} (known: {known})", "axis"
    )


def _write_chunks(session: Session, upload_id: int, path: Path, chunk_bytes: int) -> None:
    with path.open("rb") as src:
        seq = 0
        while chunk := src.read(chunk_bytes):
            # Core insert, executed at once: no chunk stays in the ORM identity map.
            session.execute(insert(UploadChunk).values(upload_id=upload_id, seq=seq, data=chunk))
            seq += 1


def _display_name(filename: str) -> str:
    """The client's filename as metadata: last path component, printable, <= 255 chars."""
    name = filename.replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(ch for ch in name if ch.isprintable())
    return name[:255]
