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
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import func, insert, select
from sqlalchemy.orm import Session

from backend import units
from backend.db import Database
from backend.ingest.sniff import HEAD_BYTES, KINDS, refusal_reason, sniff_kind
from backend.jobs import runner
from backend.models import AERecordRow, Axis, IdempotencyKey, Machine, Upload, UploadChunk
from backend.services.ingest import PARSE_OPTIONS, AxisInfo, Ingested, ingest, samples_path
from backend.states import UploadStatus
from backend.storage.blobs import BlobStore, blob_store
from backend.storage.spool import SPOOL_SUFFIX, SpooledFile

MAX_FEED_MM_MIN = 200_000.0  # chosen because 4x the GEISS rapid traverse (50000 mm/min)


class UploadError(Exception):
    """Bad upload input; ``field`` names the form field at fault when there is one."""

    def __init__(
        self,
        status_code: int,
        message: str,
        field: str | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(message)
        self.status_code = status_code
        self.message = message
        self.field = field
        self.extra = dict(extra or {})
        """More of the error body, e.g. the earlier upload a 409 is about."""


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
    options: Mapping[str, str] = field(default_factory=dict)
    """The parse options as sent (:data:`~backend.services.ingest.PARSE_OPTIONS`)."""


@dataclass(frozen=True)
class Stored:
    """What :func:`store` did: ``created`` a new upload, or found the same content stored
    before: with the same metadata (a retry), or as a failed upload that the metadata sent
    now should correct (``correction``: the fields of that edit, see
    :func:`backend.services.upload_changes.edit`)."""

    upload_id: int
    created: bool
    correction: dict[str, Any] | None = None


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
        feed_m_s = units.m_s(feed_mm_min)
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
    options = {k: v for k in PARSE_OPTIONS if (v := fields.get(k, "").strip())}
    return UploadMeta(machine, axis, direction, feed_m_s, recorded_at, label, options=options)


def store(
    db: Database,
    spooled: SpooledFile,
    meta: UploadMeta,
    *,
    chunk_bytes: int,
    idempotency_key: str | None = None,
    owner: str = "",
) -> Stored:
    """Parse and store a spooled file with its metadata.

    The same content (by SHA-256) stored before with the same metadata returns that upload
    (a retry); with other metadata it is a 409 naming the earlier upload and what differs,
    unless the earlier upload failed: then it is corrected with the new metadata. A file
    that cannot be processed as sent raises :class:`~backend.ingest.errors.IngestError`
    and nothing is stored. A trace of several machine axes is stored once, as one upload
    per axis. The spool file is removed in every case.
    """
    try:
        kind = _check_file(spooled)
        scoped = scoped_key(idempotency_key, owner)
        with db.read() as session:
            _, axis, axes = resolve_axis(session, meta)
            earlier = _earlier(session, scoped, spooled.sha256)
            differs = None if earlier is None else _check_same_content(earlier, meta)
        if earlier is not None and differs is not None:
            return _same_content(db, earlier.id, differs, meta, scoped)
        # The slow part, outside any transaction: parse the whole file.
        ingested = ingest(spooled.path, kind, spooled.head, meta.options, axes)
        # Beside SQLite the bytes become files before the (then short) write transaction:
        # fsync'd and renamed into the blob store, so the commit below only names them.
        content_key = samples_key = None
        blobs = db.blobs
        if blobs is not None:
            content_key = blobs.put(spooled.path, blobs.content_key(spooled.sha256))
            if ingested.samples_file is not None:
                samples_key = blobs.put(ingested.samples_file, blobs.new_samples_key())
        with db.write() as session:
            machine, axis, _ = resolve_axis(session, meta)
            existing = session.scalar(select(Upload.id).where(Upload.sha256 == spooled.sha256))
            if existing is not None:  # the same file arrived twice at once
                _remember_key(session, scoped, existing)
                if blobs is not None and samples_key is not None:  # the other upload has
                    blobs.path(samples_key).unlink(missing_ok=True)  # its own samples file
                return Stored(existing, created=False)
            upload = Upload(
                machine_id=machine.id,
                original_filename=_display_name(spooled.filename),
                size_bytes=spooled.size,
                sha256=spooled.sha256,
                direction=meta.direction,
                feed_m_s=meta.feed_m_s,
                recorded_at=meta.recorded_at,
                is_demo=meta.is_demo,
                label=meta.label,
                content_key=content_key,
                options=dict(meta.options),
            )
            session.add(upload)
            place(session, upload, machine, axis, ingested, samples_key)
            if content_key is None:
                _write_chunks(session, upload.id, spooled.path, chunk_bytes)
            _remember_key(session, scoped, upload.id)
            return Stored(upload.id, created=True)
    finally:
        spooled.path.unlink(missing_ok=True)
        samples_path(spooled.path).unlink(missing_ok=True)


def place(
    session: Session,
    upload: Upload,
    machine: Machine,
    axis: Axis | None,
    ingested: Ingested,
    samples_key: str | None,
) -> list[int]:
    """Write what parsing produced for ``upload`` (flushed, and its content already named):
    kind, summary, status, parsed rows and jobs, and one more upload per further machine
    axis of a trace. Returns the ids of those further uploads."""
    by_name = {a.name: a for a in machine.axes}
    if ingested.axes:
        axis = by_name[ingested.axes[0]]
    upload.axis_id = axis.id if axis else None
    upload.kind = ingested.kind
    upload.summary = ingested.summary
    upload.status = UploadStatus.QUEUED if ingested.jobs else UploadStatus.STORED
    upload.error = None
    session.flush()
    ingested.persist(session, upload.id, samples_key, upload.content_key)
    for k in ingested.jobs:
        runner.enqueue(session, upload.id, k, ingested.job_args.get(k))
    more = []
    for name in ingested.axes[1:]:
        part = Upload(
            machine_id=upload.machine_id,
            axis_id=by_name[name].id,
            source_upload_id=upload.id,
            original_filename=upload.original_filename,
            kind=upload.kind,
            size_bytes=upload.size_bytes,
            # unique per row: the file's hash names the upload that holds the file
            sha256=hashlib.sha256(f"{upload.sha256}/{name}".encode()).hexdigest(),
            direction=upload.direction,
            feed_m_s=upload.feed_m_s,
            recorded_at=upload.recorded_at,
            is_demo=upload.is_demo,
            label=upload.label,
            options=upload.options,
            summary=upload.summary,
            status=upload.status,
        )
        session.add(part)
        session.flush()
        for k in ingested.jobs:
            runner.enqueue(session, part.id, k)
        more.append(part.id)
    return more


def _check_file(spooled: SpooledFile) -> str:
    """The file's kind; refuse a file name or content no parser can take."""
    if any(not ch.isprintable() for ch in spooled.filename):
        raise UploadError(
            422, "the file name contains control characters (e.g. NUL); rename the file", "file"
        )
    if spooled.size == 0:
        raise UploadError(422, "the uploaded file is empty", "file")
    kind = sniff_kind(spooled.head)
    if kind is None and (reason := refusal_reason(spooled.head)) is not None:
        raise UploadError(415, reason, "file")
    if kind is None:
        raise UploadError(
            415,
            "file content is not a supported format; expected one of: " + ", ".join(KINDS.values()),
            "file",
        )
    return kind


def _earlier(session: Session, scoped: str | None, sha256: str) -> Upload | None:
    """The upload a retry (same key) or the same content names; a reused key with other
    content is refused."""
    if scoped is not None:
        by_key = session.scalar(
            select(Upload).join(IdempotencyKey).where(IdempotencyKey.key == scoped)
        )
        if by_key is not None and by_key.sha256 != sha256:
            raise UploadError(
                409,
                f"this Idempotency-Key was used for other content (upload {by_key.id}); "
                "use a new key for a new file",
                "Idempotency-Key",
            )
        if by_key is not None:
            return by_key
    return session.scalar(select(Upload).where(Upload.sha256 == sha256))


def differences(upload: Upload, meta: UploadMeta) -> dict[str, list[Any]]:
    """What the metadata sent with the same content changes: field -> [stored, sent].
    A field not sent changes nothing."""
    stored_axis = upload.axis.name if upload.axis is not None else None
    sent: dict[str, tuple[Any, Any]] = {
        "axis": (stored_axis, meta.axis),
        "direction": (upload.direction, meta.direction),
        "feed_mm_min": (_mm_min(upload.feed_m_s), _mm_min(meta.feed_m_s)),
        "recorded_at": (_iso(upload.recorded_at), _iso(meta.recorded_at)),
        "label": (upload.label or None, meta.label or None),
    }
    stored_options = upload.options or {}
    for key, value in meta.options.items():
        sent[key] = (stored_options.get(key), value)
    return {k: [old, new] for k, (old, new) in sent.items() if new is not None and new != old}


def changes_of(meta: UploadMeta) -> dict[str, Any]:
    """The metadata sent, as the fields of an edit (PATCH) would carry them."""
    out: dict[str, Any] = {
        "axis": meta.axis,
        "direction": meta.direction,
        "feed_mm_min": _mm_min(meta.feed_m_s),
        "recorded_at": meta.recorded_at,
        "label": meta.label or None,
        **meta.options,
    }
    return {k: v for k, v in out.items() if v is not None}


def _check_same_content(earlier: Upload, meta: UploadMeta) -> dict[str, list[Any]]:
    """What the new metadata changes of an earlier upload of the same content; refuse
    (409) what cannot simply be applied: another machine, or a change to an upload that
    did not fail (the client is offered the update instead)."""
    if earlier.machine.name != meta.machine:
        raise UploadError(
            409,
            f"the same content was stored before as upload {earlier.id} of machine "
            f"{earlier.machine.name!r}, not {meta.machine!r}; delete it first to store it again",
            "machine",
            {"upload_id": earlier.id},
        )
    differs = differences(earlier, meta)
    if differs and earlier.status != UploadStatus.FAILED:
        what = ", ".join(f"{k} {old!r} -> {new!r}" for k, (old, new) in differs.items())
        raise UploadError(
            409,
            f"the same content was stored before as upload {earlier.id} with other "
            f"metadata ({what}): update that upload (PATCH /api/v1/uploads/{earlier.id} "
            "with these values) instead of storing it twice",
            None,
            {"upload_id": earlier.id, "differs": differs},
        )
    return differs


def _same_content(
    db: Database, earlier: int, differs: dict[str, list[Any]], meta: UploadMeta, scoped: str | None
) -> Stored:
    if scoped is not None:
        with db.write() as session:
            _remember_key(session, scoped, earlier)
    if differs:  # a failed upload sent again with new metadata: to be corrected with it
        return Stored(earlier, created=False, correction=changes_of(meta))
    return Stored(earlier, created=False)


def _mm_min(feed_m_s: float | None) -> float | None:
    return None if feed_m_s is None else round(feed_m_s * units.MM_MIN_PER_M_S, 6)


def _iso(when: datetime | None) -> str | None:
    return None if when is None else when.astimezone(UTC).isoformat()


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


def scoped_key(key: str | None, owner: str) -> str | None:
    """The stored form of a client's key: scoped to the token or user that sent it, so one
    client's key can never name another's upload."""
    if key is None:
        return None
    return hashlib.sha256(f"{owner}\x00{key}".encode()).hexdigest()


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
) -> Stored:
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


def resolve_axis(session: Session, meta: UploadMeta) -> tuple[Machine, Axis | None, AxisInfo]:
    machine = session.scalar(select(Machine).where(Machine.name == meta.machine))
    if machine is None:
        known = ", ".join(session.scalars(select(Machine.name).order_by(Machine.name))) or "none"
        raise UploadError(422, f"unknown machine {meta.machine!r} (known: {known})", "machine")
    info = AxisInfo(
        upload_axis=meta.axis,
        rotary=frozenset(a.name for a in machine.axes if a.kind == "rotary"),
        known=frozenset(a.name for a in machine.axes),
        machine=machine.name,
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
