"""Per-axis model work: calibration from an upload, parameter history."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Request
from pydantic import BaseModel, Field
from sqlalchemy import select

from backend.api.auth import RequireEngineer
from backend.api.deps import AxisDep, DatabaseDep, ReadSessionDep, RowIdField
from backend.jobs import runner
from backend.models import ParameterSet, Upload
from backend.services import references, rows
from backend.states import JobKind, JobStatus
from sim_core import model_parameters, with_overrides
from sim_core.calibration import MODEL_VERSION

router = APIRouter(prefix="/axes", tags=["axes"])


class CalibrateIn(BaseModel):
    upload_id: RowIdField
    params: list[str] | None = Field(
        None, description="flat parameter names to fit (default: what the trace identifies)"
    )
    reference: bool = Field(True, description="make the result the axis's reference model")
    name: str | None = Field(None, max_length=128)
    method: Literal["auto", "full", "reduced"] = Field(
        "auto",
        description="full: fit the full drive model (axes with a preset); reduced: identify "
        "the reduced closed-loop model from the trace; auto: full for a preset axis whose "
        "reference is not a reduced model, else reduced",
    )


class ParameterSetOut(BaseModel):
    id: int
    name: str
    source: str
    is_reference: bool
    upload_id: int | None
    model_version: str
    created_at: datetime
    recorded_at: datetime | None = Field(
        None,
        description="when the trace it was calibrated from was recorded (that upload's "
        "recorded_at): the time a drift belongs to; null for a set without a trace",
    )
    values: dict[str, float]
    ci95: dict[str, list[float | None]] = Field(
        description="95 % confidence interval (lo, hi) of each fitted value"
    )
    fit: dict[str, Any]

    @classmethod
    def of(cls, s: ParameterSet, recorded_at: datetime | None = None) -> ParameterSetOut:
        return cls(
            id=s.id,
            name=s.name,
            source=s.source,
            is_reference=s.is_reference,
            upload_id=s.upload_id,
            model_version=s.model_version,
            created_at=s.created_at,
            recorded_at=recorded_at,
            values=s.values,
            ci95=s.ci,
            fit=s.fit,
        )


class ParameterHistoryOut(BaseModel):
    machine: str
    axis: str
    model: Literal["full", "reduced"] = Field(
        description="the model the editor edits: the full drive model, or the reduced "
        "closed-loop model identified as the axis's reference"
    )
    preset: dict[str, dict[str, Any]] = Field(
        description="the values the editor starts from: the preset / template model, or "
        "the identified reference"
    )
    sets: list[ParameterSetOut]


class JobQueued(BaseModel):
    """A job put in the queue (follow it with GET /uploads/{id} or GET /jobs)."""

    job_id: int
    status: JobStatus


@router.post(
    "/{machine}/{axis}/calibrate",
    status_code=202,
    response_model=JobQueued,
    dependencies=[RequireEngineer],
)
def calibrate(
    machine: str, axis: str, body: CalibrateIn, request: Request, db: DatabaseDep
) -> JobQueued:
    """Queue a calibration of the axis's model to a trace upload; returns the job."""
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        upload = session.get(Upload, body.upload_id)
        if upload is None:
            raise HTTPException(422, f"upload_id: upload {body.upload_id} not found")
        if upload.axis_id != row.id:
            raise HTTPException(422, f"upload_id: upload {body.upload_id} is not a trace of {axis}")
        try:
            model = references.preset(row)
        except ValueError as exc:
            raise HTTPException(422, str(exc)) from exc
        if body.params:
            if body.method == "reduced" or not row.preset:
                raise HTTPException(
                    422,
                    "params: the reduced model chooses what the trace identifies; params "
                    "apply to the full model of a preset axis (method 'full')",
                )
            known = model_parameters(model)
            if unknown := [p for p in body.params if p not in known]:
                raise HTTPException(
                    422, f"params: unknown parameter(s) {', '.join(unknown)} for axis {axis}"
                )
        job = runner.enqueue(
            session, upload.id, JobKind.CALIBRATE, body.model_dump(exclude={"upload_id"})
        )
        session.flush()
        job_id = job.id
    request.app.state.runner.wake()
    return JobQueued(job_id=job_id, status=JobStatus.QUEUED)


@router.get("/{machine}/{axis}/parameters", response_model=ParameterHistoryOut)
def parameter_history(row: AxisDep, session: ReadSessionDep) -> ParameterHistoryOut:
    """The preset values and every parameter set of the axis, oldest first (drift)."""
    try:
        kind, table = references.parameter_table(session, row)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from exc
    found = session.execute(
        select(ParameterSet, Upload.recorded_at)
        .outerjoin(Upload, Upload.id == ParameterSet.upload_id)
        .where(ParameterSet.axis_id == row.id)
        .order_by(ParameterSet.created_at, ParameterSet.id)
    )
    preset = {
        name: {"value": value, "unit": unit, "description": doc}
        for name, (value, unit, doc) in table.items()
    }
    return ParameterHistoryOut(
        machine=row.machine.name,
        axis=row.name,
        model=kind,  # type: ignore[arg-type]
        preset=preset,
        sets=[ParameterSetOut.of(s, recorded_at) for s, recorded_at in found],
    )


class ParameterSetIn(BaseModel):
    name: str = Field(min_length=1, max_length=128)
    values: dict[str, float] = Field(description="flat parameter names -> SI values")
    reference: bool = Field(False, description="make it the axis's reference model")


@router.post(
    "/{machine}/{axis}/parameters",
    status_code=201,
    response_model=ParameterSetOut,
    dependencies=[RequireEngineer],
)
def save_parameters(
    machine: str, axis: str, body: ParameterSetIn, db: DatabaseDep
) -> ParameterSetOut:
    """Save a named parameter set (e.g. from the parameter editor)."""
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        ref = references.reference_set(session, row.id)
        values, version = dict(body.values), MODEL_VERSION
        try:  # names and values checked by building the model they describe
            if ref is not None and references.is_reduced(ref):
                start = references.from_set(row, ref)
                edited = references.edited(start, body.values).reduced
                assert edited is not None
                values, version = edited.values(), ref.model_version
            else:
                with_overrides(references.preset(row), body.values)
        except ValueError as exc:
            raise HTTPException(422, f"values: {exc}") from exc
        s = ParameterSet(
            axis_id=row.id,
            name=body.name,
            source="user",
            is_reference=body.reference,
            values=values,
            ci={},
            fit={},
            model_version=version,
        )
        session.add(s)
        session.flush()
        return ParameterSetOut.of(s)
