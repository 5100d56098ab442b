"""The two lives of an axis, side by side and never merged (issue 15).

- Fatigue life (ISO 3408-5, :mod:`sim_core.life`): the basic life ``L_h`` and the share of
  it the recorded duty has used. The duty of each uploaded trace (the model's axial nut force
  and nut speed over its replay) is spent at the life load factor ``f_w`` of the AE class
  valid at that record's time, so a later class change never rewrites the past.
- Wear forecast (:mod:`sim_core.wear_forecast`): when the trend of the AE load factor of the
  captures reaches the 5x high-wear class, counted from the request time; "overdue" when the
  forecast crossing is already past.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Axis, Result, Upload
from backend.payloads.life import (
    HISTORY,
    DutyPayload,
    DutyRecordOut,
    FatigueLifeOut,
    FatigueStatus,
    ForecastStatus,
    LifeOut,
    WearForecastOut,
)
from backend.storage.results import ResultKind
from sim_core import life, wear_forecast
from sim_core.health import THRESHOLDS
from sim_core.results import SimulationResult

HIGH_WEAR = THRESHOLDS[-1]  # 5x baseline: "movement with high wear" (Table 8-3)
LEVEL = 0.95  # chosen: the two-sided probability of the forecast band, as the alarms' 95 %
# chosen: the band of where the next captures will lie (wider than the trend's own)
INTERVAL: Literal["prediction", "confidence"] = "prediction"
F_W_BEFORE_AE = 1.0  # Table 8-3 "smooth, no wear" low end: before any AE class (f_w_at)


def duty_payload(result: SimulationResult, lead: float) -> DutyPayload:
    """The duty of one replayed trace: F_m (N), n_m (rpm), revolutions, duration (s)."""
    duty = life.duty_from_series(
        result.t, result.signal("F_a"), life.nut_speed_rpm(result.signal("v_L"), lead)
    )
    return DutyPayload(
        F_m_N=duty.F_m,
        n_m_rpm=duty.n_m_rpm,
        revolutions=duty.revolutions,
        duration_s=duty.duration,
    )


@dataclass(frozen=True)
class DutyRecord:
    """A stored duty with the upload it came from and when it was recorded."""

    upload_id: int
    start: datetime
    duty: life.Duty

    @property
    def end(self) -> datetime:
        return self.start + timedelta(seconds=self.duty.duration)


def duty_records(session: Session, axis_id: int) -> list[DutyRecord]:
    """The axis's stored duty records, oldest first."""
    rows = session.execute(
        select(Upload.id, Upload.recorded_at, Upload.received_at, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == ResultKind.DUTY)
    ).all()
    out = []
    for r in rows:
        try:
            p = DutyPayload.model_validate(r.payload)
        except ValidationError:  # a duty stored without its numbers: no duty to count
            continue
        duty = life.Duty(p.F_m_N, p.n_m_rpm, p.revolutions, p.duration_s)
        out.append(DutyRecord(r.id, _utc(r.recorded_at or r.received_at), duty))
    return sorted(out, key=lambda d: (d.start, d.upload_id))


def summary(
    session: Session, axis: Axis, evaluations: list[dict[str, Any]], *, now: datetime
) -> LifeOut:
    """Fatigue life over the axis's recorded duty and the wear forecast from its captures."""
    records = [] if axis.kind == "rotary" else duty_records(session, axis.id)
    fat = fatigue(records, evaluations)
    if axis.kind == "rotary":
        fat = fat.model_copy(
            update={
                "status": FatigueStatus.NOT_APPLICABLE,
                "basis": "no ballscrew on a rotary axis: ISO 3408-5 fatigue life does not apply",
                "nut": None,
                "C_a_N": None,
                "C_a_source": None,
            }
        )
    return LifeOut(fatigue=fat, wear_forecast=forecast(evaluations, now))


def _utc(t: datetime) -> datetime:
    return t.replace(tzinfo=UTC) if t.tzinfo is None else t.astimezone(UTC)


def _judged(evaluations: Sequence[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    """Assessed captures carrying ``key``, spikes left out, oldest first."""
    points = [p for p in evaluations if p.get(key) is not None and not p.get("spike")]
    return sorted(points, key=lambda p: _utc(datetime.fromisoformat(p["time"])))


def _span(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.3g} h"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _finite(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


def fatigue(records: Sequence[DutyRecord], evaluations: Sequence[dict[str, Any]]) -> FatigueLifeOut:
    """Consumed fatigue life, each record at the f_w of the AE class valid at its end.

    A record's end, not its start: an AE capture taken during the traced run tells the
    condition the run was made in. A class assessed after a record leaves it unchanged.
    """
    nut = life.FAR_32x32
    classes = _judged(evaluations, "f_w")
    t_class = np.array([_utc(datetime.fromisoformat(p["time"])).timestamp() for p in classes])
    bands = [p.get("f_w_band") or [p["f_w"], p["f_w"]] for p in classes]
    f_w_now = float(classes[-1]["f_w"]) if classes else F_W_BEFORE_AE
    empty = FatigueLifeOut(
        status=FatigueStatus.NO_DUTY,
        basis="fatigue life (ISO 3408-5): no duty recorded yet",
        nut=nut.name,
        C_a_N=nut.C_a,
        C_a_source=nut.C_a_source,
        a_1=1.0,
        records=0,
        records_before_first_class=0,
        recorded_hours=None,
        first_record=None,
        last_record=None,
        F_m_N=None,
        n_m_rpm=None,
        f_w_m=None,
        f_w_now=f_w_now,
        L_h=None,
        L_h_band=None,
        consumed_fraction=None,
        consumed_band=None,
        history=[],
    )
    if not records:
        return empty
    t_end = np.array([r.end.timestamp() for r in records])
    idx = np.searchsorted(t_class, t_end, side="right") - 1  # the class valid at each end

    def at(values: Sequence[float]) -> list[float]:
        return life.f_w_at(t_end, t_class, values, before=F_W_BEFORE_AE).tolist()

    f_w = at([p["f_w"] for p in classes])
    lo, hi = at([b[0] for b in bands]), at([b[1] for b in bands])
    duties = [r.duty for r in records]
    mid, low, high = (life.fatigue_life(duties, f, nut.C_a) for f in (f_w, lo, hi))
    before = int(np.sum(idx < 0))
    basis = (
        f"fatigue life (ISO 3408-5) from {_plural(len(records), 'duty record')} "
        f"({_span(mid.duration)} of traced motion), each at the f_w of the AE class at its time"
    )
    if before:
        basis += f"; {before} before the first AE class, at f_w {F_W_BEFORE_AE:.1f}"
    shares = np.diff(np.concatenate([[0.0], mid.cumulative]))
    history = [
        DutyRecordOut(
            upload_id=r.upload_id,
            start=r.start,
            duration_s=r.duty.duration,
            F_m_N=r.duty.F_m,
            n_m_rpm=r.duty.n_m_rpm,
            revolutions=r.duty.revolutions,
            f_w=f_w[j],
            f_w_band=(lo[j], hi[j]),
            f_w_from=_utc(datetime.fromisoformat(classes[idx[j]]["time"])) if idx[j] >= 0 else None,
            consumed_fraction=float(shares[j]),
        )
        for j, r in enumerate(records)
    ][-HISTORY:]
    return empty.model_copy(
        update={
            "status": FatigueStatus.OK,
            "basis": basis,
            "records": len(records),
            "records_before_first_class": before,
            "recorded_hours": mid.duration / 3600.0,
            "first_record": records[0].start,
            "last_record": records[-1].start,
            "F_m_N": mid.F_m,
            "n_m_rpm": mid.n_m_rpm,
            "f_w_m": mid.f_w_m,
            "L_h": _finite(mid.L_h),
            "L_h_band": (_finite(high.L_h), _finite(low.L_h)),
            "consumed_fraction": mid.consumed,
            "consumed_band": (low.consumed, high.consumed),
            "history": history,
        }
    )


def forecast(evaluations: Sequence[dict[str, Any]], now: datetime) -> WearForecastOut:
    """RUL to the 5x class from the trend of the captures' load factor, counted from ``now``."""
    now = _utc(now)
    points = _judged(evaluations, "a")
    times = [_utc(datetime.fromisoformat(p["time"])) for p in points]
    t0 = times[0] if times else now
    t_h = np.array([(t - t0).total_seconds() / 3600.0 for t in times])
    out = WearForecastOut(
        status=ForecastStatus.TOO_FEW_CAPTURES,
        basis=(
            f"wear forecast from the AE trend to the {HIGH_WEAR:g}x class: "
            f"{_plural(len(points), 'assessed capture')}, a trend needs 3 at distinct times"
        ),
        threshold=HIGH_WEAR,
        captures=len(points),
        first_capture=times[0] if times else None,
        last_capture=times[-1] if times else None,
        model=None,
        level=LEVEL,
        interval=INTERVAL,
        now=now,
        rul_h=None,
        rul_band_h=None,
        crossing_date=None,
        crossing_band=None,
        overdue=False,
        overdue_h=None,
    )
    if len(points) < 3 or len(set(t_h.tolist())) < 3:
        return out
    now_h = (now - t0).total_seconds() / 3600.0
    f = wear_forecast.remaining_useful_life(
        t_h, [p["a"] for p in points], HIGH_WEAR, now=now_h, level=LEVEL, interval=INTERVAL
    )
    basis = (
        f"wear forecast from the AE trend of {len(points)} captures to the {HIGH_WEAR:g}x class "
        f"({f.fit.model} trend, {100 * LEVEL:.0f} % {INTERVAL} band), "
        f"last capture {times[-1]:%Y-%m-%d}"
    )
    update: dict[str, Any] = {"basis": basis, "model": f.fit.model}
    cr = f.crossing
    if f.rul is None or cr.t is None:
        update["status"] = ForecastStatus.NO_UPWARD_TREND
        return out.model_copy(update=update)

    def date(h: float | None) -> datetime | None:
        return t0 + timedelta(hours=h) if h is not None and math.isfinite(h) else None

    update.update(
        status=ForecastStatus.OVERDUE if f.overdue else ForecastStatus.AHEAD,
        rul_h=f.rul,
        rul_band_h=(f.rul_lower or 0.0, _finite(f.rul_upper)),
        crossing_date=date(cr.t),
        crossing_band=(date(cr.lower), date(cr.upper)),
        overdue=f.overdue,
        overdue_h=now_h - cr.t if f.overdue else None,
    )
    return out.model_copy(update=update)
