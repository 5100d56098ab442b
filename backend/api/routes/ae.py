"""AE views of an upload: features (computed by the job), waveform, spectrum, position."""

from __future__ import annotations

import io
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query

from backend.api.deps import ReadSessionDep, RowId
from backend.models import Upload
from backend.services import ae_features
from backend.services.comparison import get_result
from sim_core import ae

router = APIRouter(prefix="/uploads", tags=["acoustic emission"])

RecordQ = Annotated[int, Query(ge=0, le=2**31, description="record index")]
PointsQ = Annotated[int, Query(ge=2, le=200_000)]


def _upload(session: Any, upload_id: RowId) -> Upload:
    upload = session.get(Upload, upload_id)
    if upload is None:
        raise HTTPException(404, f"upload {upload_id} not found")
    return upload


def _record(session: Any, upload_id: RowId, record: int) -> Any:
    _upload(session, upload_id)
    try:
        return ae_features.get_record(session, upload_id, record)
    except LookupError as exc:
        raise HTTPException(404, str(exc)) from exc


@router.get("/{upload_id}/features")
def features(upload_id: RowId, session: ReadSessionDep) -> dict[str, Any]:
    """Per-record features: statistics (V, V^2 s, eu), 50 kHz band energies, hits."""
    upload = _upload(session, upload_id)
    payload = ae_features.features_payload(session, upload_id)
    if payload is None:
        why = f": {upload.error}" if upload.error else ""
        raise HTTPException(
            404, f"upload {upload_id} has no AE features (status {upload.status}){why}"
        )
    return payload


@router.get("/{upload_id}/waveform")
def waveform(
    upload_id: RowId,
    session: ReadSessionDep,
    record: RecordQ = 0,
    max_points: PointsQ = 4000,
    t_min: float | None = None,
    t_max: float | None = None,
) -> dict[str, Any]:
    """Raw, band-passed and envelope (V) of one record, min/max-downsampled; t in s from
    the trigger (negative in the pre-trigger); ``t_min``/``t_max`` zoom in (re-fetch)."""
    row = _record(session, upload_id, record)
    kind = _upload(session, upload_id).kind
    return ae_features.waveform(row, max_points, kind, t_min, t_max)


@router.get("/{upload_id}/spectrum")
def spectrum(
    upload_id: RowId, session: ReadSessionDep, record: RecordQ = 0, max_points: PointsQ = 4000
) -> dict[str, Any]:
    """Amplitude spectrum (V) and band energies (V^2 s) of one record."""
    return ae_features.spectrum(_record(session, upload_id, record), max_points)


@router.get("/{upload_id}/ae-position")
def ae_position(upload_id: RowId, session: ReadSessionDep, record: RecordQ = 0) -> dict[str, Any]:
    """The record's envelope against the nut's travel from the record start, m (needs the
    upload's direction and feed)."""
    upload = _upload(session, upload_id)
    result = get_result(session, upload_id, ae_features.FEATURES)
    if result is None or result.data is None:
        raise HTTPException(404, f"upload {upload_id} has no AE features yet")
    with np.load(io.BytesIO(result.data), allow_pickle=False) as npz:
        if f"{record}.t" not in npz.files:
            raise HTTPException(404, f"record {record} not found in upload {upload_id}")
        if not (upload.direction and upload.feed_m_s):
            raise HTTPException(
                404, f"upload {upload_id} has no direction/feed: the nut position is unknown"
            )
        t = npz[f"{record}.t"].astype(np.float64)
        x_m = ae.nut_position(
            t,
            x_start_m=0.0,
            direction=1 if upload.direction == "+" else -1,
            feed_m_s=upload.feed_m_s,
        )
        return {
            "record": record,
            "direction": upload.direction,
            "feed_mm_min": upload.feed_m_s * 60e3 if upload.feed_m_s else None,
            "x_m": x_m.tolist(),
            "t": t.tolist(),
            "envelope": npz[f"{record}.v"].tolist(),
        }
