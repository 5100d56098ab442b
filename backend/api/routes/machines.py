"""Machines, their axes, and the drive templates an axis's model is built from."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.api.auth import RequireEngineer
from backend.api.deps import DatabaseDep, ReadSessionDep
from backend.api.errors import error_body
from backend.api.schemas import (
    AxisIn,
    AxisMachineDataOut,
    AxisOut,
    AxisPatch,
    DriveTemplateOut,
    MachineIn,
    MachineOut,
)
from backend.db import Database
from backend.models import Axis, Machine
from backend.services import machine_data
from backend.services import machines as service
from backend.services.axis_specs import MAX_MACHINE_DATA_BYTES
from sim_core import templates

router = APIRouter(tags=["machines"])

_ERRORS: dict[int | str, dict[str, Any]] = {
    404: {"description": "machine or axis not found"},
    409: {"description": "conflicts with what is stored (the message says what to do)"},
    422: {"description": "invalid input; ``field`` names it, e.g. axes[1].drive"},
}
_MACHINE_DATA_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "description": "the machine-data file itself (SINUMERIK $MA_... lines), at most 1 MiB",
        "content": {
            "text/plain": {"schema": {"type": "string"}},
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
        },
    }
}


def _machine_out(session: Session, machine: Machine) -> MachineOut:
    refs = service.reference_axis_ids(session, (a.id for a in machine.axes))
    return MachineOut.of(machine, refs)


def _axis_out(session: Session, axis: Axis) -> AxisOut:
    return AxisOut.of(axis, bool(service.reference_axis_ids(session, [axis.id])))


def _spec(body: AxisIn) -> service.AxisSpec:
    return service.AxisSpec(**body.model_dump())


@router.get("/machines", response_model=list[MachineOut])
def list_machines(session: ReadSessionDep) -> list[MachineOut]:
    machines = list(
        session.scalars(select(Machine).options(selectinload(Machine.axes)).order_by(Machine.name))
    )
    refs = service.reference_axis_ids(session, (a.id for m in machines for a in m.axes))
    return [MachineOut.of(m, refs) for m in machines]


@router.post(
    "/machines",
    status_code=201,
    response_model=MachineOut,
    dependencies=[RequireEngineer],
    responses=_ERRORS,
)
def create_machine(body: MachineIn, db: DatabaseDep) -> Any:
    """Create a machine with its axes; the answer is what ``GET /machines/{name}`` gives."""
    spec = service.MachineSpec(
        name=body.name,
        description=body.description,
        control=body.control,
        axes=tuple(_spec(a) for a in body.axes),
    )
    with db.write() as session:
        machine = service.create_machine(session, spec)
        return _machine_out(session, machine)


@router.get("/machines/{name}", response_model=MachineOut, responses=_ERRORS)
def get_machine(name: str, session: ReadSessionDep) -> Any:
    machine = service.find_machine(session, name)
    return _machine_out(session, machine)


@router.post(
    "/machines/{machine}/axes",
    status_code=201,
    response_model=AxisOut,
    dependencies=[RequireEngineer],
    responses=_ERRORS,
)
def add_axis(machine: str, body: AxisIn, db: DatabaseDep) -> Any:
    """Add an axis to a machine."""
    with db.write() as session:
        return _axis_out(session, service.add_axis(session, machine, _spec(body)))


@router.patch(
    "/machines/{machine}/axes/{axis}",
    response_model=AxisOut,
    dependencies=[RequireEngineer],
    responses=_ERRORS,
)
def edit_axis(machine: str, axis: str, body: AxisPatch, db: DatabaseDep) -> Any:
    """Change the fields sent; ``parameters`` are merged, a null value removes one."""
    with db.write() as session:
        row = service.edit_axis(session, machine, axis, body.model_dump(exclude_unset=True))
        return _axis_out(session, row)


@router.delete(
    "/machines/{machine}/axes/{axis}",
    status_code=204,
    response_class=Response,
    dependencies=[RequireEngineer],
    responses=_ERRORS,
)
def remove_axis(machine: str, axis: str, db: DatabaseDep) -> Response:
    """Delete an axis (not while uploads belong to it; never on the demo machine)."""
    with db.write() as session:
        service.remove_axis(session, machine, axis)
    return Response(status_code=204)


@router.post(
    "/machines/{machine}/axes/{axis}/machine-data",
    response_model=AxisMachineDataOut,
    dependencies=[RequireEngineer],
    openapi_extra=_MACHINE_DATA_DOC,
    responses={**_ERRORS, 413: {"description": "file over 1 MiB"}},
)
async def attach_machine_data(
    machine: str,
    axis: str,
    request: Request,
    db: DatabaseDep,
    md_axis: Annotated[
        str | None,
        Query(max_length=32, description="the file's axis to apply (e.g. AX7) when it has several"),
    ] = None,
    filename: Annotated[
        str, Query(max_length=255, description="the file's name, kept as a label only")
    ] = "",
) -> Any:
    """Apply a SINUMERIK machine-data file (the raw body) to the axis's parameters; values
    a user typed are kept. Returns the axis and what was applied."""
    limit = MAX_MACHINE_DATA_BYTES
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if content_type and not (
        content_type.startswith("text/") or content_type == "application/octet-stream"
    ):
        return error_body(
            415,
            f"Content-Type {content_type}: send the file itself as the body, as text/plain "
            "or application/octet-stream",
            "file",
        )
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        return error_body(
            413, f"the file is over {limit} bytes (1 MiB): send one axis's data", "file"
        )
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            return error_body(
                413, f"the file is over {limit} bytes (1 MiB): send one axis's data", "file"
            )
        chunks.append(chunk)
    if not size:
        return error_body(422, "the body is empty: send the machine-data file as the body", "file")
    return await run_in_threadpool(_attach, db, machine, axis, b"".join(chunks), filename, md_axis)


def _attach(
    db: Database, machine: str, axis: str, content: bytes, filename: str, md_axis: str | None
) -> Any:
    with db.write() as session:
        row, report = machine_data.attach_machine_data(
            session, machine, axis, content, filename=filename, md_axis=md_axis
        )
        base = _axis_out(session, row)
    return AxisMachineDataOut(
        **base.model_dump(),
        md_axis=report.md_axis,
        applied=report.applied,
        kept=report.kept,
        not_in_model=report.not_in_model,
        travel=report.travel,
    )


@router.get("/drive-templates", response_model=list[DriveTemplateOut])
def drive_templates() -> list[DriveTemplateOut]:
    """Every drive template an axis's model can be built from, with its parameters (unit,
    default, meaning, source)."""
    return [DriveTemplateOut.model_validate(t.to_dict()) for t in templates.TEMPLATES.values()]
