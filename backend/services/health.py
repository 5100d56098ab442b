"""Health of an axis: AE load factor per record against its baseline, with uncertainty.

Each AE record gets ``a = RMS / baseline`` (feed-normalised when the record's feed differs
from the baseline's: sim_core.health), its uncertainty (same-mounting budget of thesis
Table 6-5 plus the baseline mean's Type A), the Table 8-3 class and the probabilities of
exceeding 2x, 3x, 5x. Records flagged as electromagnetic spikes (extreme kurtosis) are
kept but excluded from decisions.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import Database
from backend.models import Result, Upload
from backend.services import baselines
from backend.services.ae_features import FEATURES
from backend.services.comparison import get_result
from sim_core import health as science
from sim_core.uncertainty import Estimate

HEALTH = "health"
MM_MIN = 60e3  # m/s -> mm/min
# Excess kurtosis above which a record is an electromagnetic spike, not AE from the nut:
# chosen because Table 7-3's ballscrew records reach 16 (sec. 6.4.1.5: spikes are extreme).
SPIKE_KURTOSIS = 50.0


def record_time(upload: Upload, record: dict[str, Any]) -> datetime:
    """When a record was taken: its own stamp, else the upload's recorded/received time
    plus the record's offset."""
    if record.get("time"):
        return datetime.fromisoformat(record["time"])
    base = upload.recorded_at or upload.received_at
    return base + timedelta(seconds=float(record.get("time_s") or 0.0))


def evaluate_upload(db: Database, upload_id: int) -> dict[str, Any] | None:
    """Assess every record of an AE upload against its baseline; store and return it."""
    with db.read() as session:
        upload = session.get_one(Upload, upload_id)
        features = get_result(session, upload_id, FEATURES)
        if upload.axis_id is None or features is None:
            return None
        baseline = baselines.matching(session, upload.axis_id, upload.direction, upload.feed_m_s)
        payload = assess(upload, features.payload.get("records", []), baseline)
    with db.write() as session:
        session.execute(delete(Result).where(Result.upload_id == upload_id, Result.kind == HEALTH))
        session.add(Result(upload_id=upload_id, kind=HEALTH, payload=payload))
    return payload


def assess(upload: Upload, records: list[dict[str, Any]], baseline: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "baseline_id": baseline.id if baseline else None,
        "direction": upload.direction,
        "feed_mm_min": upload.feed_m_s * MM_MIN if upload.feed_m_s else None,
        "records": [],
    }
    for rec in records:
        rms = rec.get("rms")
        kurtosis = rec.get("kurtosis")
        row: dict[str, Any] = {
            "index": rec["index"],
            "time": record_time(upload, rec).isoformat(),
            "rms": rms,
            "spike": bool(kurtosis is not None and kurtosis > SPIKE_KURTOSIS),
        }
        if baseline is not None and rms and rms > 0:
            feeds = {}
            if upload.feed_m_s and baseline.feed_m_s:
                feeds = {
                    "feed_mm_min": upload.feed_m_s * MM_MIN,
                    "baseline_feed_mm_min": baseline.feed_m_s * MM_MIN,
                }
            a = science.load_factor_estimate(
                Estimate(float(rms), 0.0), Estimate(baseline.value, baseline.u), **feeds
            )
            judged = science.assess_load_factor(a)
            row.update(
                a=judged.a,
                u=judged.a * judged.u_rel,
                u_rel=judged.u_rel,
                cls=judged.cls,
                confident_cls=judged.confident_cls,
                p_exceed=dict(zip(("2x", "3x", "5x"), judged.p_exceed, strict=True)),
                f_w=judged.f_w,
                f_w_band=[judged.f_w_low, judged.f_w_high],
            )
        out["records"].append(row)
    return out


def axis_evaluations(session: Session, axis_id: int) -> list[dict[str, Any]]:
    """Every assessed record of an axis, oldest first, with its upload id."""
    rows = session.execute(
        select(Upload.id, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == HEALTH)
    ).all()
    points = [
        {
            **rec,
            "upload_id": uid,
            "direction": payload.get("direction"),
            "feed_mm_min": payload.get("feed_mm_min"),
        }
        for uid, payload in rows
        for rec in payload.get("records", [])
    ]
    return sorted(points, key=lambda p: (p["time"], p["upload_id"], p["index"]))


def reassess_axis(db: Database, axis_id: int) -> None:
    """Assess every AE upload of an axis again (after its baselines changed)."""
    with db.read() as session:
        ids = session.scalars(select(Upload.id).where(Upload.axis_id == axis_id)).all()
    for uid in ids:
        evaluate_upload(db, uid)
