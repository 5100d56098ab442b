"""AE views of an upload: features (computed by the job), waveform, spectrum, position."""

from __future__ import annotations

import io
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query
from sqlalchemy import select
from sqlalchemy.orm import defer

from backend import units
from backend.api.deps import ReadSessionDep, RowId, UploadDep
from backend.models import AERecordRow
from backend.payloads.ae import AEFeaturesPayload, AEPositionOut, AESpectrumOut, AEWaveformOut
from backend.services import ae_features, ae_waveform, rows
from backend.storage import results
from backend.storage.results import ResultKind
from sim_core import ae

router = APIRouter(prefix="/uploads", tags=["acoustic emission"])

RecordQ = Annotated[int, Query(ge=0, le=2**31, description="record index")]
PointsQ = Annotated[int, Query(ge=2, le=200_000)]


def _record(session: Any, upload_id: RowId, record: int, *, samples: bool = True) -> Any:
    """The record row; with ``samples=False`` its samples are read only when touched."""
    rows.upload(session, upload_id)
    if not samples:
        row = session.scalar(
            select(AERecordRow)
            .options(defer(AERecordRow.samples))
            .where(AERecordRow.upload_id == upload_id, AERecordRow.index == record)
        )
        if row is not None:
            return row
    try:
        return ae_features.get_record(session, upload_id, record)
    except LookupError as exc:
        raise HTTPException(404, str(exc)) from exc


@router.get("/{upload_id}/features", response_model=AEFeaturesPayload)
def features(upload: UploadDep, session: ReadSessionDep) -> AEFeaturesPayload:
    """Per-record features: statistics (V, V^2 s, eu), 50 kHz band energies, hits."""
    payload = ae_features.features_payload(session, upload.id)
    if payload is None:
        why = f": {upload.error}" if upload.error else ""
        raise HTTPException(
            404, f"upload {upload.id} has no AE features (status {upload.status}){why}"
        )
    return payload


@router.get("/{upload_id}/waveform", response_model=AEWaveformOut)
def waveform(
    upload_id: RowId,
    session: ReadSessionDep,
    record: RecordQ = 0,
    max_points: PointsQ = 4000,
    t_min: float | None = None,
    t_max: float | None = None,
) -> dict[str, Any]:
    """Raw, band-passed and envelope (V) of one record, min/max-downsampled; t in s from
    the trigger (negative in the pre-trigger); ``t_min``/``t_max`` zoom in (re-fetch). The
    whole record is filtered once and kept (``ae_waveform.CACHE``): a zoom only slices."""
    upload = rows.upload(session, upload_id)
    row = _record(session, upload_id, record, samples=False)
    rec = ae_waveform.cached_record(upload, row)
    return ae_waveform.waveform_payload(
        rec, record=row.index, max_points=max_points, t_min=t_min, t_max=t_max
    )


@router.get("/{upload_id}/spectrum", response_model=AESpectrumOut)
def spectrum(
    upload_id: RowId, session: ReadSessionDep, record: RecordQ = 0, max_points: PointsQ = 4000
) -> dict[str, Any]:
    """Amplitude spectrum (V) and band energies (V^2 s) of one record (computed once and
    kept for the records viewed last)."""
    row = _record(session, upload_id, record, samples=False)
    return ae_waveform.cached_spectrum(rows.upload(session, upload_id), row, max_points)


@router.get("/{upload_id}/ae-position", response_model=AEPositionOut)
def ae_position(
    upload_id: RowId,
    session: ReadSessionDep,
    record: RecordQ = 0,
    x0_m: Annotated[
        float | None,
        Query(
            allow_inf_nan=False,
            description="nut position at the record start (trigger), m, on the axis's "
            "stroke; without it positions are the travel from the record start",
        ),
    ] = None,
) -> dict[str, Any]:
    """The record's envelope against the nut position, m (needs the upload's direction and
    feed): ``x0_m + direction * feed * t`` with ``x0_m`` given (absolute, on the stroke),
    else the travel from the record start (``x0_m`` null in the answer)."""
    upload = rows.upload(session, upload_id)
    result = results.get(session, upload_id, ResultKind.AE_FEATURES)
    if result is None or result.data is None:
        raise HTTPException(404, f"upload {upload_id} has no AE features yet")
    axis = upload.axis
    if (
        x0_m is not None
        and axis is not None
        and axis.travel_min is not None
        and axis.travel_max is not None
        and not axis.travel_min <= x0_m <= axis.travel_max
    ):
        fmt = units.position_text(axis.kind)
        raise HTTPException(
            422,
            f"x0_m = {x0_m:g} m ({fmt(x0_m)}) lies outside the travel of axis {axis.name} "
            f"({fmt(axis.travel_min)} ... {fmt(axis.travel_max)})",
        )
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
            x_start_m=0.0 if x0_m is None else x0_m,
            direction=1 if upload.direction == "+" else -1,
            feed_m_s=upload.feed_m_s,
        )
        return {
            "record": record,
            "direction": upload.direction,
            "feed_mm_min": units.mm_min(upload.feed_m_s) if upload.feed_m_s else None,
            "x0_m": x0_m,
            "travel_m": [axis.travel_min, axis.travel_max] if axis else None,
            "x_m": x_m.tolist(),
            "t": t.tolist(),
            "envelope": npz[f"{record}.v"].tolist(),
        }
