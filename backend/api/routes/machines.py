"""Machines and their axes."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from sqlalchemy import select
from sqlalchemy.orm import selectinload

from backend.api.deps import ReadSessionDep
from backend.api.schemas import MachineOut
from backend.models import Machine

router = APIRouter(prefix="/machines", tags=["machines"])


@router.get("", response_model=list[MachineOut])
def list_machines(session: ReadSessionDep) -> list[MachineOut]:
    machines = session.scalars(
        select(Machine).options(selectinload(Machine.axes)).order_by(Machine.name)
    )
    return [MachineOut.of(m) for m in machines]


@router.get("/{name}", response_model=MachineOut)
def get_machine(name: str, session: ReadSessionDep) -> MachineOut:
    machine = session.scalar(
        select(Machine).options(selectinload(Machine.axes)).where(Machine.name == name)
    )
    if machine is None:
        raise HTTPException(404, f"machine {name!r} not found")
    return MachineOut.of(machine)
