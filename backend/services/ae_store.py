"""AE records in and out of the database (samples as float32 BLOBs)."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime

import numpy as np
from sqlalchemy import insert, select
from sqlalchemy.orm import Session

from backend.ingest.ae_sandbox import SpooledCapture
from backend.models import AERecordRow, Result

_F32 = np.dtype("<f4")
CAPTURE = "ae_capture"


def store_capture(session: Session, upload_id: int, capture: SpooledCapture) -> None:
    """Insert an upload's records, one at a time from the sandbox's samples file (memory
    holds one record), and the file's metadata (and instrument hit table)."""
    for i, rec in enumerate(capture.records):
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
                samples=capture.samples(rec).tobytes(),
            )
        )
    session.add(
        Result(
            upload_id=upload_id,
            kind=CAPTURE,
            payload={
                "metadata": _jsonable(capture.metadata),
                "instrument_hits": _jsonable(capture.instrument_hits),
            },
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


def samples(row: AERecordRow) -> np.ndarray:
    """The record's samples, V, float64."""
    return np.frombuffer(row.samples, dtype=_F32).astype(np.float64)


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
