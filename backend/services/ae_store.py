"""AE records in and out of the database (samples as float32: a blob file beside a SQLite
database, else BLOBs)."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime

import numpy as np
from numpy.typing import DTypeLike
from sqlalchemy import event, insert, select
from sqlalchemy.orm import QueryContext, Session

from backend.ingest.ae_sandbox import SpooledCapture
from backend.models import AERecordRow, Result
from backend.payloads.ae import AECapturePayload
from backend.storage.blobs import BlobStore, blob_store
from backend.storage.results import ResultKind

_F32 = np.dtype("<f4")


def store_capture(
    session: Session,
    upload_id: int,
    capture: SpooledCapture,
    samples_key: str | None = None,
    content_key: str | None = None,
) -> None:
    """Insert an upload's records and the file's metadata (and instrument hit table).

    With blob keys (the sandbox's samples file ``samples_key`` and the upload's own file
    ``content_key``, already in the blob store) the rows point into those files: a record
    whose samples are the upload's own float32 bytes into ``content_key``, the others into
    ``samples_key``. Without, each record's samples are copied in as a BLOB, one record at
    a time (memory holds one record).
    """
    for i, rec in enumerate(capture.records):
        key = content_key if rec.in_source else samples_key
        session.execute(
            insert(AERecordRow).values(
                upload_id=upload_id,
                index=i,
                channel=rec.channel,
                sample_rate_hz=rec.sample_rate_hz,
                pretrigger=rec.pretrigger,
                timestamp=_aware(rec.timestamp),
                time_s=rec.time_s,
                threshold_v=rec.threshold_v,
                n=rec.n,
                samples=b"" if key else capture.samples(rec).tobytes(),
                samples_key=key,
                samples_offset=rec.offset if key else None,
            )
        )
    session.add(
        Result(
            upload_id=upload_id,
            kind=ResultKind.AE_CAPTURE,
            payload=AECapturePayload.model_validate(
                {
                    "metadata": _jsonable(capture.metadata),
                    "instrument_hits": _jsonable(capture.instrument_hits),
                }
            ).model_dump(),
        )
    )


def _aware(ts: datetime | None) -> datetime | None:
    """Instrument clocks that write no zone (TiePie, MATLAB datenum) are taken as UTC."""
    if ts is None or ts.tzinfo is not None:
        return ts
    return ts.replace(tzinfo=UTC)


def record_rows(session: Session, upload_id: int) -> Sequence[AERecordRow]:
    return session.scalars(
        select(AERecordRow).where(AERecordRow.upload_id == upload_id).order_by(AERecordRow.index)
    ).all()


def samples(row: AERecordRow, dtype: DTypeLike = np.float64) -> np.ndarray:
    """The record's samples, V, as ``dtype`` (only this record is read from its file)."""
    if row.samples_key is None:
        return np.frombuffer(row.samples, dtype=_F32).astype(dtype)
    path = samples_path(row)
    x = np.fromfile(path, dtype=_F32, count=row.n, offset=4 * int(row.samples_offset or 0))
    if x.size != row.n:
        raise RuntimeError(f"the samples file of AE record {row.id} is short")
    return x.astype(dtype, copy=False)


def samples_path(row: AERecordRow) -> str:
    """The file a record's samples are in (a record loaded from a SQLite session)."""
    store: BlobStore | None = row.__dict__.get("_blobs")
    if store is None or row.samples_key is None:
        raise RuntimeError(f"AE record {row.id} has no samples file")
    return str(store.path(row.samples_key))


def has_samples_file(row: AERecordRow) -> bool:
    """Whether the record's samples are in a blob file (else a BLOB of the row)."""
    return row.samples_key is not None and row.__dict__.get("_blobs") is not None


@event.listens_for(AERecordRow, "load")
def _remember_blob_store(row: AERecordRow, context: QueryContext) -> None:
    # a record knows where its samples file is, also after its session closed
    row.__dict__["_blobs"] = blob_store(context.session.get_bind().engine.url)


def _jsonable(value: object) -> object:
    """Metadata as JSON: numbers, strings, lists and dicts; anything else as its string."""
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_jsonable(v) for v in value]
    return str(value)
