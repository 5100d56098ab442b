"""Alarms across machines: list, explain, acknowledge, clear; the failure-mode table."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query
from sqlalchemy import select

from backend.api.auth import RequireEngineer
from backend.api.deps import DatabaseDep, ReadSessionDep, RowId
from backend.api.routes.axis_health import alarm_view
from backend.models import Alarm, Axis, Machine, utcnow
from backend.payloads.alarms import AlarmWithAxisOut, FailureModeOut
from backend.states import AlarmStatus
from sim_core.failure_modes import FAILURE_MODES

router = APIRouter(tags=["alarms"])


def _view(alarm: Alarm, axis: Axis, machine: Machine) -> dict[str, Any]:
    return {**alarm_view(alarm), "machine": machine.name, "axis": axis.name}


@router.get("/alarms", response_model=list[AlarmWithAxisOut])
def list_alarms(
    session: ReadSessionDep,
    status: AlarmStatus | Literal["open"] | None = "open",
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[dict[str, Any]]:
    """Newest first; ``open`` (default) is active or acknowledged."""
    query = select(Alarm, Axis, Machine).join(Axis, Alarm.axis_id == Axis.id).join(Machine)
    if status == "open":
        query = query.where(Alarm.status != AlarmStatus.CLEARED)
    elif status is not None:
        query = query.where(Alarm.status == status)
    rows = session.execute(query.order_by(Alarm.raised_at.desc()).limit(limit)).all()
    return [_view(a, ax, m) for a, ax, m in rows]


@router.get("/alarms/{alarm_id}", response_model=AlarmWithAxisOut)
def get_alarm(alarm_id: RowId, session: ReadSessionDep) -> dict[str, Any]:
    row = session.execute(
        select(Alarm, Axis, Machine)
        .join(Axis, Alarm.axis_id == Axis.id)
        .join(Machine)
        .where(Alarm.id == alarm_id)
    ).first()
    if row is None:
        raise HTTPException(404, f"alarm {alarm_id} not found")
    return _view(*row)


def _change(db: Any, alarm_id: RowId, status: AlarmStatus, by: str | None) -> dict[str, Any]:
    with db.write() as session:
        alarm = session.get(Alarm, alarm_id)
        if alarm is None:
            raise HTTPException(404, f"alarm {alarm_id} not found")
        if alarm.status == AlarmStatus.CLEARED:
            raise HTTPException(409, f"alarm {alarm_id} is cleared already")
        if status == AlarmStatus.ACKNOWLEDGED:
            alarm.status, alarm.acknowledged_at, alarm.acknowledged_by = status, utcnow(), by
        else:
            alarm.status, alarm.cleared_at = status, utcnow()
        session.flush()
    with db.read() as session:
        return get_alarm(alarm_id, session)


@router.post(
    "/alarms/{alarm_id}/ack", response_model=AlarmWithAxisOut, dependencies=[RequireEngineer]
)
def acknowledge(alarm_id: RowId, db: DatabaseDep) -> dict[str, Any]:
    return _change(db, alarm_id, AlarmStatus.ACKNOWLEDGED, None)


@router.post(
    "/alarms/{alarm_id}/clear", response_model=AlarmWithAxisOut, dependencies=[RequireEngineer]
)
def clear(alarm_id: RowId, db: DatabaseDep) -> dict[str, Any]:
    return _change(db, alarm_id, AlarmStatus.CLEARED, None)


@router.get("/failure-modes", response_model=list[FailureModeOut])
def failure_modes() -> list[dict[str, Any]]:
    """Table 8-2: each failure mode with the signals that detect it."""
    return [
        {
            "key": m.key,
            "component": m.component,
            "function": m.function,
            "mode": m.mode,
            "root_causes": list(m.root_causes),
            "effect": m.effect,
            "detection": list(m.detection),
            "source": m.source,
        }
        for m in FAILURE_MODES
    ]
