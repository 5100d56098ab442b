"""Ballscrew life of an axis: the recorded duty (from the model's axial nut force and speed
over each uploaded trace), the AE load factor f_w, consumed life and the RUL forecast."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Result, Upload
from sim_core import life
from sim_core.results import SimulationResult

DUTY = "duty"
HIGH_WEAR = 5.0  # Table 8-3: the load factor whose crossing ends the useful life


def duty_payload(result: SimulationResult, lead: float) -> dict[str, Any]:
    """The duty of one replayed trace: F_m (N), n_m (rpm), revolutions, duration (s)."""
    duty = life.duty_from_series(
        result.t, result.signal("F_a"), life.nut_speed_rpm(result.signal("v_L"), lead)
    )
    return {
        "F_m_N": duty.F_m,
        "n_m_rpm": duty.n_m_rpm,
        "revolutions": duty.revolutions,
        "duration_s": duty.duration,
    }


def summary(
    session: Session, axis_id: int, evaluations: list[dict[str, Any]], f_w: float
) -> dict[str, Any]:
    """Consumed life over the recorded duties and the RUL from the load-factor trend."""
    rows = session.execute(
        select(Upload.id, Upload.recorded_at, Upload.received_at, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == DUTY)
    ).all()
    nut = life.FAR_32x32
    duties = [
        life.Duty(
            r.payload["F_m_N"],
            r.payload["n_m_rpm"],
            r.payload["revolutions"],
            r.payload["duration_s"],
        )
        for r in rows
        if r.payload.get("F_m_N")
    ]
    out: dict[str, Any] = {
        "C_a_N": nut.C_a,
        "f_w": f_w,
        "duties": len(duties),
        "consumed_fraction": None,
        "L_h": None,
        "rul_h": None,
        "rul_band_h": None,
        "crossing_date": None,
    }
    if duties:
        consumed = float(life.accumulate_consumed(duties, f_w, nut.C_a)[-1])
        revs = sum(d.revolutions for d in duties)
        hours = sum(d.duration for d in duties) / 3600.0
        F_m = life.cubic_mean_load([d.F_m for d in duties], [d.revolutions for d in duties])
        n_m = revs / (hours * 60.0) if hours > 0 else 0.0
        L = life.basic_life(nut.C_a, F_m, f_w) if F_m > 0 else math.inf
        out.update(
            consumed_fraction=consumed,
            F_m_N=F_m,
            n_m_rpm=n_m,
            L_h=life.life_hours(L, n_m) if n_m > 0 else None,
            recorded_hours=hours,
        )
    points = [p for p in evaluations if "a" in p and not p["spike"]]
    if len(points) >= 3:
        t0 = datetime.fromisoformat(points[0]["time"])
        t_h = np.array(
            [(datetime.fromisoformat(p["time"]) - t0).total_seconds() / 3600.0 for p in points]
        )
        if np.ptp(t_h) > 0:
            forecast = life.remaining_useful_life(t_h, [p["a"] for p in points], HIGH_WEAR)
            out["rul_h"] = forecast.rul
            out["rul_band_h"] = [forecast.rul_lower, forecast.rul_upper]
            if forecast.rul is not None and math.isfinite(forecast.rul):
                now = t0 + timedelta(hours=forecast.t_now)
                out["crossing_date"] = (
                    (now + timedelta(hours=forecast.rul)).astimezone(UTC).isoformat()
                )
    return out
