"""Uploads: receive (streamed to the spool, then one short transaction), list, download."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import datetime
from typing import Annotated, Any, Literal
from urllib.parse import quote

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, StreamingResponse
from pydantic import BaseModel, Field
from sqlalchemy import func, select
from sqlalchemy.orm import Session, joinedload

from backend.api.admission import UploadSlots
from backend.api.auth import RequireEngineer, RequireViewer, require_uploader
from backend.api.deps import DatabaseDep, ReadSessionDep, RowId, RowIdField, SettingsDep
from backend.api.schemas import (
    JobOut,
    RefusalOut,
    SignalOut,
    TraceOut,
    TraceSignalOut,
    UploadCreated,
    UploadDetail,
    UploadOut,
)
from backend.db import Database
from backend.ingest.errors import IngestError
from backend.jobs import runner
from backend.models import Axis, Job, Machine, ParameterSet, Signal, Upload
from backend.payloads.comparison import ComparisonOut
from backend.services import (
    alarms,
    audit,
    comparison,
    downsample,
    references,
    signals,
    upload_changes,
)
from backend.services import uploads as service
from backend.settings import Settings
from backend.states import JobStatus
from backend.storage import results
from backend.storage.results import ResultKind
from backend.storage.spool import spool_multipart
from sim_core import SimulationError

router = APIRouter(prefix="/uploads", tags=["uploads"])

_MULTIPART_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file", "machine"],
                    "properties": {
                        "file": {"type": "string", "format": "binary"},
                        "machine": {"type": "string", "example": "GEISS"},
                        "axis": {"type": "string", "example": "Y1"},
                        "direction": {"type": "string", "enum": ["+", "-"]},
                        "feed_mm_min": {"type": "number", "example": 10000},
                        "recorded_at": {"type": "string", "format": "date-time"},
                        "label": {"type": "string"},
                        "axis_map": {
                            "type": "string",
                            "description": "file axis to machine axis",
                            "example": "7=C",
                        },
                        "columns": {
                            "type": "string",
                            "description": "CSV: KIND[@AXIS]=COLUMN[:UNIT],...",
                            "example": "position_setpoint=X1_CommandPosition:mm",
                        },
                        "units": {"type": "string", "example": "X1_ActualPosition=mm"},
                        "time_column": {"type": "string"},
                        "sample_period_s": {"type": "number", "example": 0.1},
                        "content": {"type": "string", "enum": ["trace", "ae"]},
                        "sample_rate_hz": {"type": "number"},
                        "threshold_v": {"type": "number"},
                    },
                }
            }
        },
    }
}


@router.post(
    "",
    status_code=201,
    dependencies=[Depends(require_uploader)],
    response_model=UploadCreated,
    openapi_extra=_MULTIPART_DOC,
    responses={200: {"model": UploadCreated, "description": "same content stored before"}},
)
async def create_upload(request: Request, db: DatabaseDep, settings: SettingsDep) -> JSONResponse:
    """Store a file. 201 when new; 200 with the earlier id when the same content and
    metadata exist, or the ``Idempotency-Key`` header repeats an earlier request of the
    same client with the same content (a retry). The same content with other metadata is
    a 409 naming the earlier upload and what differs (``upload_id``, ``differs``: update
    it with PATCH), unless the earlier upload failed: then it is corrected with the new
    metadata (200, ``updated``). A file that cannot be processed as sent is refused (4xx
    with the remedy) and recorded for its axis (``GET /uploads/refusals``)."""
    key = service.check_idempotency_key(request.headers.get("idempotency-key"))
    _refuse_when_jobs_pile_up(db, settings)
    slots: UploadSlots = request.app.state.upload_slots
    async with slots.admit(_content_length(request)):
        return await _receive(request, db, settings, key)


def _content_length(request: Request) -> int | None:
    try:
        return int(request.headers["content-length"])
    except (KeyError, ValueError):
        return None


def _refuse_when_jobs_pile_up(db: Database, settings: Settings) -> None:
    """Back-pressure on processing: 503 + Retry-After when too many jobs wait."""
    with db.read() as session:
        queued = session.scalar(select(func.count()).where(Job.status == JobStatus.QUEUED)) or 0
    if queued >= settings.max_queued_jobs:
        raise HTTPException(
            503,
            f"busy: {queued} jobs are waiting to be processed; retry later",
            headers={"Retry-After": "30"},
        )


async def _receive(
    request: Request, db: Database, settings: Settings, key: str | None
) -> JSONResponse:
    spooled = await spool_multipart(
        request.headers.get("content-type"),
        request.headers.get("content-length"),
        request.stream(),
        spool_dir=settings.spool_dir,
        max_bytes=settings.max_upload_bytes,
        idle_timeout_s=settings.upload_idle_timeout_s,
    )
    principal = request.state.principal
    meta: service.UploadMeta | None = None
    try:
        if spooled.file is None:
            raise service.UploadError(422, "multipart part 'file' is required", "file")
        meta = service.parse_meta(spooled.fields)
        if not principal.may_upload_to(meta.machine):
            raise service.UploadError(
                403, f"this token may not upload to machine {meta.machine!r}", "machine"
            )
        stored = await run_in_threadpool(
            service.store,
            db,
            spooled.file,
            meta,
            chunk_bytes=settings.blob_chunk_bytes,
            idempotency_key=key,
            owner=f"{principal.kind}:{principal.name}",
        )
        if stored.correction is not None:
            await run_in_threadpool(
                upload_changes.edit,
                db,
                stored.upload_id,
                stored.correction,
                actor=principal.name,
                spool_dir=settings.spool_dir,
            )
    except (service.UploadError, IngestError) as exc:
        if meta is not None and exc.status_code in REFUSALS_RECORDED:
            await run_in_threadpool(
                audit.record_refusal,
                db,
                actor=principal.name,
                machine=meta.machine,
                axis=meta.axis,
                filename=spooled.file.filename if spooled.file else "",
                status_code=exc.status_code,
                message=exc.message,
                field=exc.field,
            )
        raise
    finally:
        spooled.discard()
    if stored.created or stored.correction is not None:
        request.app.state.runner.wake()
    return _created_response(
        db, stored.upload_id, created=stored.created, updated=stored.correction is not None
    )


# Refusals of the file itself are shown beside its axis; a 409 is an offer, not a refusal.
REFUSALS_RECORDED = frozenset({413, 415, 422})


def _created_response(
    db: Database, upload_id: RowId, *, created: bool, updated: bool = False
) -> JSONResponse:
    with db.read() as session:
        upload = session.get_one(Upload, upload_id)
        parts = session.scalars(select(Upload.id).where(Upload.source_upload_id == upload_id))
        body = UploadCreated(
            id=upload.id,
            kind=upload.kind,
            sha256=upload.sha256,
            status=upload.status,
            updated=updated,
            axes=list((upload.summary or {}).get("axes") or []),
            parts=list(parts),
        )
    return JSONResponse(body.model_dump(), status_code=201 if created else 200)


@router.get("", response_model=list[UploadOut], dependencies=[RequireViewer])
def list_uploads(
    session: ReadSessionDep,
    machine: str | None = None,
    axis: str | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**63 - 1)] = 0,  # SQLite's 64-bit INTEGER
) -> list[UploadOut]:
    """Newest first."""
    query = select(Upload).options(joinedload(Upload.machine), joinedload(Upload.axis))
    if machine is not None:
        query = query.join(Machine, Upload.machine_id == Machine.id).where(Machine.name == machine)
    if axis is not None:
        query = query.join(Axis, Upload.axis_id == Axis.id).where(Axis.name == axis)
    query = query.order_by(Upload.received_at.desc(), Upload.id.desc()).limit(limit).offset(offset)
    return [UploadOut.of(u) for u in session.scalars(query)]


@router.get("/refusals", response_model=list[RefusalOut], dependencies=[RequireViewer])
def list_refusals(
    session: ReadSessionDep,
    machine: str | None = None,
    axis: str | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
) -> list[RefusalOut]:
    """Uploads that were refused (nothing stored), newest first, with the reason."""
    return [RefusalOut.model_validate(r) for r in audit.refusals(session, machine, axis, limit)]


@router.get("/{upload_id}", response_model=UploadDetail, dependencies=[RequireViewer])
def get_upload(upload_id: RowId, session: ReadSessionDep) -> UploadDetail:
    """An upload with its processing jobs (status, progress, error) and parsed signals."""
    upload = _get(session, upload_id)
    jobs = session.scalars(select(Job).where(Job.upload_id == upload_id).order_by(Job.id))
    return UploadDetail(
        **UploadOut.of(upload).model_dump(),
        jobs=[JobOut.of(j) for j in jobs],
        signals=[_signal_out(r) for r in signals.signal_rows(session, _holder(upload))],
    )


@router.post("/{upload_id}/retry", response_model=UploadDetail, dependencies=[RequireEngineer])
def retry_upload(upload_id: RowId, request: Request, db: DatabaseDep) -> UploadDetail:
    """Queue the failed jobs of an upload again."""
    with db.read() as session:
        _get(session, upload_id)
    if runner.retry(db, upload_id) == 0:
        raise HTTPException(409, f"upload {upload_id} has no failed job to retry")
    request.app.state.runner.wake()
    with db.read() as session:
        return get_upload(upload_id, session)


@router.get("/{upload_id}/trace", response_model=TraceOut, dependencies=[RequireViewer])
def get_trace(
    upload_id: RowId,
    session: ReadSessionDep,
    signals_: Annotated[
        str | None, Query(alias="signals", description="comma-separated signal ids (default all)")
    ] = None,
    max_points: Annotated[int, Query(ge=2, le=200_000)] = 2000,
    t_min: float | None = None,
    t_max: float | None = None,
) -> TraceOut:
    """Trace signals in SI, min/max-downsampled to at most ``max_points`` per signal
    within ``[t_min, t_max]`` (s) — re-fetch with a narrower window to zoom."""
    rows = signals.signal_rows(session, _holder(_get(session, upload_id)))
    if not rows:
        raise HTTPException(404, f"upload {upload_id} has no parsed trace signals")
    wanted = [s.strip() for s in signals_.split(",")] if signals_ else [r.signal_id for r in rows]
    by_id = {r.signal_id: r for r in rows}
    if unknown := [s for s in wanted if s not in by_id]:
        raise HTTPException(
            422, f"unknown signal(s) {', '.join(unknown)}; this trace has {', '.join(by_id)}"
        )
    out = []
    for sid in wanted:
        sig = signals.to_trace_signal(by_id[sid])
        part = downsample.window(sig.time, t_min, t_max)
        t, v = downsample.minmax(sig.time[part], sig.value[part], max_points)
        out.append(
            TraceSignalOut(
                **_signal_out(by_id[sid]).model_dump(),
                t=t.tolist(),
                v=v.tolist(),
                downsampled=t.size < sig.time[part].size,
            )
        )
    return TraceOut(upload_id=upload_id, max_points=max_points, signals=out)


@router.get("/{upload_id}/content", response_class=StreamingResponse, dependencies=[RequireViewer])
def download_upload(upload_id: RowId, db: DatabaseDep) -> StreamingResponse:
    """The stored bytes exactly as received."""
    with db.read() as session:
        upload = session.get(Upload, upload_id)
        if upload is None:
            raise HTTPException(404, f"upload {upload_id} not found")
        name, size = upload.original_filename or f"upload-{upload_id}", upload.size_bytes
        holder = _holder(upload)

    def chunks() -> Iterator[bytes]:
        with db.read() as session:
            yield from service.iter_content(session, holder)

    return StreamingResponse(
        chunks(),
        media_type="application/octet-stream",
        headers={
            "Content-Length": str(size),
            "Content-Disposition": f"attachment; filename*=UTF-8''{quote(name)}",
        },
    )


def _get(session: Session, upload_id: RowId) -> Upload:
    upload = session.get(
        Upload, upload_id, options=[joinedload(Upload.machine), joinedload(Upload.axis)]
    )
    if upload is None:
        raise HTTPException(404, f"upload {upload_id} not found")
    return upload


def _holder(upload: Upload) -> int:
    """The upload that holds the file and its signals (itself, or the one it was made from)."""
    return upload.source_upload_id or upload.id


def _signal_out(row: Signal) -> SignalOut:
    return SignalOut(
        id=row.signal_id,
        name=row.name,
        kind=row.kind,
        unit=row.unit,
        axis=row.axis_name,
        interval_s=row.interval_s,
        n=row.n,
    )


# exclude_unset: a comparison's optional fields it does not have (no gantry partner: no
# skew_partner) stay out of the answer, as they are out of the stored JSON
@router.get(
    "/{upload_id}/comparison",
    response_model=ComparisonOut,
    response_model_exclude_unset=True,
    dependencies=[RequireViewer],
)
def get_comparison(
    upload_id: RowId,
    session: ReadSessionDep,
    max_points: Annotated[int, Query(ge=2, le=20_000)] = 2000,
) -> dict[str, Any]:
    """Model-vs-measured: metrics, and measured / model / residual series (SI) per signal,
    min/max-downsampled to ``max_points``."""
    upload = _get(session, upload_id)
    result = results.get(session, upload_id, ResultKind.COMPARISON)
    if result is None:
        why = f": {upload.error}" if upload.error else ""
        raise HTTPException(
            404, f"upload {upload_id} has no comparison (status {upload.status}){why}"
        )
    series = _series_json(comparison.unpack(result.data) if result.data else {}, max_points)
    return {
        "upload_id": upload_id,
        "created_at": result.created_at.isoformat(),
        "metrics": result.payload,
        "signals": series,
        "limits": _limits(session, upload, result.payload.get("units") or {}),
    }


def _limits(session: Session, upload: Upload, units: dict[str, str]) -> dict[str, Any] | None:
    if upload.axis_id is None:
        return None
    return alarms.residual_limits(session, upload.axis_id, units)


def _series_json(
    labelled: dict[str, dict[str, tuple[Any, Any]]], max_points: int
) -> dict[str, dict[str, dict[str, list[float]]]]:
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for name, labels in labelled.items():
        out[name] = {}
        for label, (t, v) in labels.items():
            t_d, v_d = downsample.minmax(t, v, max_points)
            out[name][label] = {"t": t_d.tolist(), "v": v_d.tolist()}
    return out


class CompareIn(BaseModel):
    overrides: dict[str, float] = Field(
        default_factory=dict, description="model parameters by flat name (SI), over the set"
    )
    parameter_set_id: RowIdField | None = Field(
        None, description="start from this parameter set (default: the axis's reference)"
    )
    max_points: int = Field(2000, ge=2, le=20_000)


@router.post(
    "/{upload_id}/compare",
    response_model=ComparisonOut,
    response_model_exclude_unset=True,
    dependencies=[RequireEngineer],
)
def compare_now(upload_id: RowId, body: CompareIn, session: ReadSessionDep) -> dict[str, Any]:
    """Re-run the comparison now with edited parameters (the parameter editor's "re-run");
    the same shape as GET .../comparison, not stored."""
    upload = _get(session, upload_id)
    try:
        axis, data = comparison.load_trace_input(session, upload)
        if body.parameter_set_id is None:
            ref = references.model_for(session, axis)
        else:
            pset = session.get(ParameterSet, body.parameter_set_id)
            if pset is None or pset.axis_id != axis.id:
                raise HTTPException(
                    422, f"parameter_set_id: set {body.parameter_set_id} is not of axis {axis.name}"
                )
            ref = references.from_set(axis, pset)
        r = comparison.run(data, references.edited(ref, body.overrides), axis.name)
    except (ValueError, SimulationError) as exc:
        raise HTTPException(422, str(exc)) from exc
    r.payload.overrides = body.overrides
    return {
        "upload_id": upload_id,
        "created_at": None,
        "metrics": r.payload,
        "signals": _series_json(comparison.series(r), body.max_points),
        "limits": _limits(session, upload, r.payload.units),
    }


class UploadEdit(BaseModel):
    """The upload form's fields, each optional; ``null`` or ``""`` clears one."""

    axis: str | None = None
    axis_map: str | None = Field(None, max_length=512, examples=["7=C"])
    direction: str | None = Field(None, pattern=r"^[+-]?$")
    feed_mm_min: float | None = Field(None, gt=0, le=service.MAX_FEED_MM_MIN)
    units: str | None = Field(None, max_length=2048)
    columns: str | None = Field(
        None, max_length=2048, examples=["position_setpoint=X1_CommandPosition:mm"]
    )
    time_column: str | None = Field(None, max_length=256)
    sample_period_s: float | None = Field(None, gt=0)
    content: Literal["trace", "ae"] | None = Field(
        None, description="a CSV read as a drive trace or as an AE capture"
    )
    sample_rate_hz: float | None = Field(None, gt=0)
    threshold_v: float | None = Field(None, gt=0)
    recorded_at: datetime | None = None
    label: str | None = Field(None, max_length=128)


@router.patch("/{upload_id}", response_model=UploadDetail, dependencies=[RequireEngineer])
def edit_upload(
    upload_id: RowId, body: UploadEdit, request: Request, db: DatabaseDep, settings: SettingsDep
) -> UploadDetail:
    """Correct an upload's metadata; it is processed again with the new values (the file
    read again when they change how it is read: axis, axis map, units, columns ...). 422
    when the new values cannot be processed, and nothing changes then."""
    upload_changes.edit(
        db,
        upload_id,
        body.model_dump(exclude_unset=True),
        actor=request.state.principal.name,
        spool_dir=settings.spool_dir,
    )
    request.app.state.runner.wake()
    with db.read() as session:
        return get_upload(upload_id, session)


class Deleted(BaseModel):
    deleted: list[int]
    message: str


@router.delete("/{upload_id}", response_model=Deleted, dependencies=[RequireEngineer])
def remove_upload(upload_id: RowId, request: Request, db: DatabaseDep) -> Deleted:
    """Delete an upload with its signals, records and results, and the uploads made from
    the same file; recorded in the audit log. The same file can be uploaded again."""
    ids = upload_changes.delete_upload(db, upload_id, actor=request.state.principal.name)
    also = f" and {', '.join(map(str, ids[1:]))} (the other axes of its file)" if ids[1:] else ""
    return Deleted(deleted=ids, message=f"deleted upload {upload_id}{also}")
