"""Axis health: class, load factor, alarms, life and RUL; trends; baselines; rules; checks."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import units
from backend.api.auth import RequireEngineer
from backend.api.deps import AxisDep, DatabaseDep, ReadSessionDep, RowId, RowIdField
from backend.models import Alarm, AlarmRules, Baseline, SensorCheck, Upload, utcnow
from backend.payloads.alarms import AlarmRulesOut, SensorStateOut
from backend.payloads.health import AxisHealthOut, BaselineOut, TrendsOut
from backend.services import alarm_rules, alarms, baselines, health, life, rows
from backend.states import AlarmStatus
from backend.storage.results import ResultKind
from sim_core.health import FEED_EXPONENT_TABLE_7_3, THRESHOLDS

router = APIRouter(prefix="/machines/{machine}/axes/{axis}", tags=["health"])


def alarm_view(a: Alarm) -> dict[str, Any]:
    return {
        "id": a.id,
        "source": a.source,
        "severity": a.severity,
        "status": a.status,
        "message": a.message,
        "explanation": a.explanation,
        "sensor_doubtful": a.sensor_doubtful,
        "raised_at": a.raised_at,
        "acknowledged_at": a.acknowledged_at,
        "acknowledged_by": a.acknowledged_by,
        "cleared_at": a.cleared_at,
    }


def baseline_view(b: Baseline) -> dict[str, Any]:
    return {
        "id": b.id,
        "feature": b.feature,
        "direction": b.direction,
        "feed_mm_min": units.mm_min(b.feed_m_s) if b.feed_m_s else None,
        "value": b.value,
        "u": b.u,
        "n": b.n,
        "upload_ids": b.upload_ids,
        "active": b.active,
        "created_at": b.created_at,
    }


@router.get("/health", response_model=AxisHealthOut)
def axis_health(row: AxisDep, session: ReadSessionDep) -> dict[str, Any]:
    """Current class (of the newest assessed record), its load factor with uncertainty and
    exceedance probabilities, open alarms, sensor health, and the two lives: fatigue life
    (ISO 3408-5) and the wear forecast (RUL to 5x, from the request time)."""
    points = health.axis_evaluations(session, row.id)
    judged = [p for p in points if "a" in p and not p["spike"]]
    last = judged[-1] if judged else None
    open_alarms = session.scalars(
        select(Alarm)
        .where(Alarm.axis_id == row.id, Alarm.status != AlarmStatus.CLEARED)
        .order_by(Alarm.raised_at.desc())
    ).all()
    return {
        "machine": row.machine.name,
        "axis": row.name,
        "class": last["cls"] if last else "unknown",
        "confident_class": last["confident_cls"] if last else "unknown",
        "load_factor": {
            "value": last["a"],
            "u": last["u"],
            "u_rel": last.get("u_rel"),
            "dof": last.get("dof"),
            "coverage_factor": last.get("coverage_factor"),
            "interval_95": last.get("interval_95"),
            "p_exceed": last["p_exceed"],
            "upload_id": last["upload_id"],
            "record": last["index"],
            "time": last["time"],
            "budget": health.budget_view(last),
        }
        if last
        else None,
        # thesis sec. 8.1.4: feed <= 30000 mm/min and AE <= 2x baseline
        "normal_work": health.normal_work_summary(points),
        "records_assessed": len(judged),
        "spikes_excluded": sum(1 for p in points if p["spike"]),
        "alarms": [alarm_view(a) for a in open_alarms],
        "sensor": alarms.sensor_state(session, row.id),
        # two named lives: ISO 3408-5 fatigue and the AE wear forecast, RUL from the request
        "life": life.summary(session, row, points, now=utcnow()),
    }


@router.get("/trends", response_model=TrendsOut)
def trends(
    row: AxisDep,
    session: ReadSessionDep,
    feature: Literal["rms", "energy", "kurtosis", "a"] = "rms",
    direction: Literal["+", "-"] | None = None,
) -> dict[str, Any]:
    """A feature of every AE record over time, with the baseline and its x2/x3/x5 bands."""
    points = [
        p
        for p in health.axis_evaluations(session, row.id)
        if direction is None or p["direction"] == direction
    ]
    if feature in ("energy", "kurtosis"):
        extra = _record_feature(session, row.id, feature)
        for p in points:
            p["value"] = extra.get((p["upload_id"], p["index"]))
    else:
        for p in points:
            p["value"] = p.get("a") if feature == "a" else p.get("rms")
    base = baselines.matching(session, row.id, direction, None)
    thresholds = None
    if base is not None and feature in ("rms", "a"):
        scale = base.value if feature == "rms" else 1.0
        thresholds = {f"{t:g}x": t * scale for t in THRESHOLDS}
    return {
        "feature": feature,
        "direction": direction,
        "points": [
            {
                "time": p["time"],
                "value": p["value"],
                "feed_mm_min": p["feed_mm_min"],
                "upload_id": p["upload_id"],
                "record": p["index"],
                "a": p.get("a"),
                "cls": p.get("cls"),
                "p_exceed": p.get("p_exceed"),
                "spike": p["spike"],
            }
            for p in points
        ],
        "baseline": baseline_view(base) if base else None,
        "thresholds": thresholds,
        "feed_exponent": FEED_EXPONENT_TABLE_7_3,
    }


def _record_feature(session: Session, axis_id: int, feature: str) -> dict[tuple[int, int], Any]:
    from backend.models import Result

    rows = session.execute(
        select(Upload.id, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == ResultKind.AE_FEATURES)
    ).all()
    return {(uid, r["index"]): r.get(feature) for uid, p in rows for r in p.get("records", [])}


class BaselineIn(BaseModel):
    upload_ids: list[RowIdField] = Field(min_length=1)
    feature: Literal["rms", "energy"] = "rms"
    direction: Literal["+", "-"] | None = None


@router.get("/baselines", response_model=list[BaselineOut])
def list_baselines(row: AxisDep, session: ReadSessionDep) -> list[dict[str, Any]]:
    made = session.scalars(
        select(Baseline)
        .where(Baseline.axis_id == row.id)
        .order_by(Baseline.created_at, Baseline.id)
    )
    return [baseline_view(b) for b in made]


@router.post(
    "/baselines", status_code=201, response_model=BaselineOut, dependencies=[RequireEngineer]
)
def create_baseline(machine: str, axis: str, body: BaselineIn, db: DatabaseDep) -> dict[str, Any]:
    """A baseline from chosen healthy AE uploads; every AE upload of the axis is re-assessed."""
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        try:
            made = baselines.create(session, row, body.upload_ids, body.feature, body.direction)
        except baselines.BaselineError as exc:
            raise HTTPException(422, f"upload_ids: {exc}") from exc
        view, axis_id = baseline_view(made), row.id
    reassess(db, axis_id)
    return view


@router.delete(
    "/baselines/{baseline_id}", response_model=BaselineOut, dependencies=[RequireEngineer]
)
def retire_baseline(machine: str, axis: str, baseline_id: RowId, db: DatabaseDep) -> dict[str, Any]:
    """Retire a baseline (kept for provenance, no longer matched)."""
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        found = session.get(Baseline, baseline_id)
        if found is None or found.axis_id != row.id:
            raise HTTPException(404, f"baseline {baseline_id} not found on axis {axis}")
        found.active = False
        view, axis_id = baseline_view(found), row.id
    reassess(db, axis_id)
    return view


def reassess(db: Any, axis_id: int) -> None:
    health.reassess_axis(db, axis_id)
    alarms.evaluate(db, axis_id)


@router.get("/alarm-rules", response_model=AlarmRulesOut)
def get_rules(row: AxisDep, session: ReadSessionDep) -> dict[str, Any]:
    return alarms.rules_for(session, row.id).as_dict()


@router.put("/alarm-rules", response_model=AlarmRulesOut, dependencies=[RequireEngineer])
def put_rules(
    machine: str, axis: str, body: dict[str, dict[str, Any]], db: DatabaseDep
) -> dict[str, Any]:
    """Change rule settings (merged over the defaults); alarms are re-evaluated."""
    try:
        rules = alarm_rules.validate(body)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from exc
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        stored = session.get(AlarmRules, row.id)
        if stored is None:
            session.add(AlarmRules(axis_id=row.id, rules=rules))
        else:
            stored.rules = {
                **stored.rules,
                **{k: {**stored.rules.get(k, {}), **v} for k, v in rules.items()},
            }
            stored.updated_at = utcnow()
        axis_id = row.id
    alarms.evaluate(db, axis_id)
    with db.read() as session:
        return alarms.rules_for(session, axis_id).as_dict()


class SensorCheckIn(BaseModel):
    amplitude_v: float = Field(gt=0, description="pencil-lead-break burst amplitude, V")
    duration_s: float = Field(gt=0, description="burst duration, s")
    mounting: int = Field(1, ge=1, description="sensor mounting number (+1 after a remount)")
    recorded_at: datetime | None = None


@router.post(
    "/sensor-checks",
    status_code=201,
    response_model=SensorStateOut,
    dependencies=[RequireEngineer],
)
def add_sensor_check(
    machine: str, axis: str, body: SensorCheckIn, db: DatabaseDep
) -> dict[str, Any] | None:
    """Record a pencil-lead-break check; returns the sensor's updated health."""
    with db.write() as session:
        row = rows.axis_named(session, machine, axis)
        session.add(
            SensorCheck(
                axis_id=row.id,
                mounting=body.mounting,
                amplitude_v=body.amplitude_v,
                duration_s=body.duration_s,
                recorded_at=body.recorded_at or utcnow(),
            )
        )
        session.flush()
        state = alarms.sensor_state(session, row.id)
    return state
