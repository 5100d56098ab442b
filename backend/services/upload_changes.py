"""Correct an upload's metadata (and so how its file is read), or delete it; both audited.

An edit re-reads the stored content when it changes how the file is parsed (axis, axis
map, units, columns, ...): parsed outside any transaction, then the old signals, results,
jobs and per-axis uploads are replaced in one write transaction, so a correction that
cannot be processed is refused (422) and changes nothing. A deletion removes the upload,
the uploads made from the same file, and everything computed from them in one
transaction; the blob files go after the commit (a crash in between leaves only files
that the start-up sweep removes).
"""

from __future__ import annotations

import secrets
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend import units
from backend.db import Database
from backend.ingest.sniff import HEAD_BYTES
from backend.jobs import runner
from backend.models import AERecordRow, AuditEntry, Job, Result, Signal, Upload
from backend.services.ingest import PARSE_OPTIONS, Ingested, ingest, samples_path
from backend.services.uploads import (
    UploadError,
    UploadMeta,
    iter_content,
    parse_meta,
    place,
    resolve_axis,
)
from backend.states import JobKind, JobStatus
from backend.storage.spool import SPOOL_SUFFIX

EDITABLE = ("axis", "direction", "feed_mm_min", "recorded_at", "label", *PARSE_OPTIONS)
"""The fields of an edit: the upload form's, except the machine and the file."""

_PROCESSING_JOBS = (JobKind.COMPARE, JobKind.AE_FEATURES)
_TRACE_KINDS = {"sinumerik_trace": "sinumerik_trace", "csv_trace": "csv"}


@dataclass(frozen=True)
class _Current:
    """What an edit starts from, read in one session."""

    fields: dict[str, str]
    kind: str
    source: int | None
    axis: str | None


def edit(
    db: Database, upload_id: int, changes: Mapping[str, Any], *, actor: str, spool_dir: Path
) -> None:
    """Apply ``changes`` (form field -> new value; ``None`` or ``""`` clears it) and process
    the upload again. Raises :class:`UploadError` (404, 409, 422) or
    :class:`~backend.ingest.errors.IngestError` (422) and changes nothing then."""
    if unknown := sorted(set(changes) - set(EDITABLE)):
        raise UploadError(
            422, f"{', '.join(unknown)}: not editable (editable: {', '.join(EDITABLE)})"
        )
    with db.read() as session:
        now = _current(session, upload_id)
    fields = dict(now.fields)
    for key, value in changes.items():
        text = _as_field(value)
        if text:
            fields[key] = text
        else:
            fields.pop(key, None)
    meta = parse_meta(fields)
    reread = _rereads(now, meta, changes)
    if reread and now.source is not None:
        raise UploadError(
            422,
            f"upload {upload_id} is axis {now.axis} of the file held by upload {now.source}: "
            f"edit upload {now.source} (its axis and axis_map) to change how the file is read",
            next(iter(k for k in changes if k == "axis" or k in PARSE_OPTIONS)),
        )
    ingested, samples_key = _reread(db, upload_id, now, meta, spool_dir) if reread else (None, None)
    with db.write() as session:
        upload = session.get_one(Upload, upload_id)
        _refuse_while_processing(session, [upload_id, *_parts(session, upload_id)])
        machine, axis, _ = resolve_axis(session, meta)
        upload.direction, upload.feed_m_s = meta.direction, meta.feed_m_s
        upload.recorded_at, upload.label = meta.recorded_at, meta.label
        upload.options = dict(meta.options)
        old_samples = []
        if ingested is not None:
            old_samples = _clear_parsed(session, upload)
            place(session, upload, machine, axis, ingested, samples_key)
        else:
            if "axis" in changes:
                upload.axis_id = axis.id if axis else None
            _requeue(session, upload)
        session.add(
            AuditEntry(
                actor=actor,
                action="edit_upload",
                subject=f"upload {upload_id}",
                detail={"changes": {k: _as_field(v) for k, v in changes.items()}},
            )
        )
    _unlink_unnamed(db, old_samples)


def delete_upload(db: Database, upload_id: int, *, actor: str) -> list[int]:
    """Remove an upload, the uploads made from its file, their signals, records, results
    and jobs. Returns the ids removed."""
    with db.write() as session:
        upload = session.get(Upload, upload_id)
        if upload is None:
            raise UploadError(404, f"upload {upload_id} not found")
        ids = [upload_id, *(_parts(session, upload_id) if upload.source_upload_id is None else [])]
        _refuse_while_processing(session, ids)
        keys = set(
            session.scalars(
                select(AERecordRow.samples_key)
                .where(AERecordRow.upload_id.in_(ids), AERecordRow.samples_key.is_not(None))
                .distinct()
            )
        )
        if upload.content_key is not None:
            keys.add(upload.content_key)
        session.add(
            AuditEntry(
                actor=actor,
                action="delete_upload",
                subject=f"upload {upload_id}",
                detail={
                    "deleted": ids,
                    "machine": upload.machine.name,
                    "axis": upload.axis.name if upload.axis else None,
                    "file": upload.original_filename,
                    "sha256": upload.sha256,
                    "kind": upload.kind,
                    "size_bytes": upload.size_bytes,
                },
            )
        )
        # The database removes what hangs off them (signals, records, chunks, results,
        # jobs, keys); parameter sets keep their values and lose the link.
        session.execute(delete(Upload).where(Upload.id.in_(ids)))
    _unlink_unnamed(db, [k for k in keys if k])
    return ids


def _current(session: Session, upload_id: int) -> _Current:
    upload = session.get(Upload, upload_id)
    if upload is None:
        raise UploadError(404, f"upload {upload_id} not found")
    fields = {"machine": upload.machine.name, **(upload.options or {})}
    if upload.axis is not None:
        fields["axis"] = upload.axis.name
    if upload.direction:
        fields["direction"] = upload.direction
    if upload.feed_m_s is not None:
        fields["feed_mm_min"] = _as_field(upload.feed_m_s * units.MM_MIN_PER_M_S)
    if upload.recorded_at is not None:
        fields["recorded_at"] = upload.recorded_at.isoformat()
    if upload.label:
        fields["label"] = upload.label
    return _Current(
        fields, upload.kind, upload.source_upload_id, upload.axis.name if upload.axis else None
    )


def _as_field(value: Any) -> str:
    """A value as the upload form carries it."""
    if value is None:
        return ""
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, float):
        return f"{value:.12g}"
    return str(value).strip()


def _rereads(now: _Current, meta: UploadMeta, changes: Mapping[str, Any]) -> bool:
    """Whether the edit changes how the file is read: its parse options, or a trace's axis
    (which names the file's axes)."""
    options_changed = dict(meta.options) != {
        k: v for k, v in now.fields.items() if k in PARSE_OPTIONS
    }
    axis_changed = "axis" in changes and meta.axis != now.axis
    return options_changed or (axis_changed and now.kind in _TRACE_KINDS)


def _reread(
    db: Database, upload_id: int, now: _Current, meta: UploadMeta, spool_dir: Path
) -> tuple[Ingested, str | None]:
    """Parse the stored content again with the new options (no transaction held)."""
    spool_dir.mkdir(parents=True, exist_ok=True)
    path = spool_dir / (secrets.token_hex(16) + SPOOL_SUFFIX)
    try:
        with db.read() as session, path.open("wb") as out:
            for chunk in iter_content(session, upload_id):
                out.write(chunk)
        with path.open("rb") as f:
            head = f.read(HEAD_BYTES)
        with db.read() as session:
            _, _, axes = resolve_axis(session, meta)
        options = dict(meta.options)
        if now.kind in ("csv_trace", "tiepie_csv"):  # read as it was recognised
            options.setdefault("content", "trace" if now.kind == "csv_trace" else "ae")
        kind = _TRACE_KINDS.get(now.kind, "csv" if now.kind == "tiepie_csv" else now.kind)
        ingested = ingest(path, kind, head, options, axes)
        samples_key = None
        if db.blobs is not None and ingested.samples_file is not None:
            samples_key = db.blobs.put(ingested.samples_file, db.blobs.new_samples_key())
        return ingested, samples_key
    finally:
        path.unlink(missing_ok=True)
        samples_path(path).unlink(missing_ok=True)


def _parts(session: Session, upload_id: int) -> list[int]:
    """The uploads made from the same file as ``upload_id`` (which holds it)."""
    return list(session.scalars(select(Upload.id).where(Upload.source_upload_id == upload_id)))


def _refuse_while_processing(session: Session, ids: list[int]) -> None:
    busy = session.scalar(
        select(Job.upload_id).where(Job.upload_id.in_(ids), Job.status == JobStatus.PROCESSING)
    )
    if busy is not None:
        raise UploadError(
            409, f"upload {busy} is being processed right now; try again when its job is done"
        )


def _clear_parsed(session: Session, upload: Upload) -> list[str]:
    """Remove what the last parse produced; return the AE samples files no longer named."""
    old = set(
        session.scalars(
            select(AERecordRow.samples_key)
            .where(AERecordRow.upload_id == upload.id, AERecordRow.samples_key.is_not(None))
            .distinct()
        )
    )
    session.execute(delete(Upload).where(Upload.source_upload_id == upload.id))
    for table in (Signal, AERecordRow, Result, Job):
        session.execute(delete(table).where(table.upload_id == upload.id))
    return [k for k in old if k and k != upload.content_key]


def _requeue(session: Session, upload: Upload) -> None:
    """Run the upload's processing again with the corrected metadata."""
    runner.requeue(session, upload.id, "metadata edited", kinds=_PROCESSING_JOBS)


def _unlink_unnamed(db: Database, keys: list[str]) -> None:
    """After the commit: remove the blob files no row names any more."""
    if db.blobs is None or not keys:
        return
    with db.read() as session:
        named = set(
            session.scalars(select(Upload.content_key).where(Upload.content_key.in_(keys)))
        ) | set(
            session.scalars(
                select(AERecordRow.samples_key).where(AERecordRow.samples_key.in_(keys))
            )
        )
    for key in keys:
        if key not in named:
            db.blobs.path(key).unlink(missing_ok=True)
