"""Health of an axis: AE load factor per record against its baseline, with uncertainty.

Each AE record gets ``a = RMS / baseline`` (feed-normalised when the record's feed differs
from the baseline's: sim_core.health), its GUM budget (the record's repeatability from its
capture's records, the baseline mean's ``s / sqrt(n)``, the Table 7-3 feed exponent, the
Table 6-5 terms; sim_core.health.load_factor_budget), the Table 8-3 class, the probabilities
of exceeding 2x, 3x, 5x (Student's t with the budget's degrees of freedom) and the thesis's
"normal work" rule (sec. 8.1.4). Records flagged as electromagnetic spikes (extreme kurtosis)
are kept but excluded from decisions and from the capture's spread.

The budget's inputs are stored once per upload (``budget_inputs``) and per record
(``repeatability``), so :func:`budget_view` rebuilds a record's budget table from the same
function the assessment used.
"""

from __future__ import annotations

import math
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import units
from backend.db import Database
from backend.models import Result, Upload
from backend.payloads.health import HealthPayload
from backend.services import baselines
from backend.storage import results
from backend.storage.results import ResultKind
from sim_core import health as science
from sim_core.uncertainty import SAME_MOUNTING_TERMS, Estimate

# Excess kurtosis above which a record is an electromagnetic spike, not AE from the nut:
# chosen because Table 7-3's ballscrew records reach 16 (sec. 6.4.1.5: spikes are extreme).
SPIKE_KURTOSIS = 50.0
LAW = (
    "GUM eq. 10: u_c(a)^2 = sum (c_i u(x_i))^2, uncorrelated inputs; coverage factor "
    "k = t_0.975(nu_eff), nu_eff by Welch-Satterthwaite (GUM G.4); interval "
    "a exp(-+k sigma_ln) on the log scale, sigma_ln = sqrt(ln(1 + u_rel^2))"
)
NORMAL_WORK_SOURCE = (
    "thesis sec. 8.1.4 (beside Table 8-3): normal work when the feed is not higher than "
    "30000 mm/min and the AE load factor not higher than 2x the baseline"
)


def record_time(upload: Upload, record: dict[str, Any]) -> datetime:
    """When a record was taken: its own stamp, else the upload's recorded/received time
    plus the record's offset."""
    if record.get("time"):
        return datetime.fromisoformat(record["time"])
    base = upload.recorded_at or upload.received_at
    return base + timedelta(seconds=float(record.get("time_s") or 0.0))


def evaluate_upload(db: Database, upload_id: int) -> HealthPayload | None:
    """Assess every record of an AE upload against its baseline; store and return it."""
    with db.read() as session:
        upload = session.get_one(Upload, upload_id)
        features = results.get(session, upload_id, ResultKind.AE_FEATURES)
        if upload.axis_id is None or features is None:
            return None
        baseline = baselines.matching(session, upload.axis_id, upload.direction, upload.feed_m_s)
        payload = assess(upload, features.payload.get("records", []), baseline)
    with db.write() as session:
        results.put(session, upload_id, ResultKind.HEALTH, stored(payload))
    return payload


def _finite(x: float) -> float | None:
    """JSON has no inf: an exactly known input's degrees of freedom become ``None``."""
    return x if math.isfinite(x) else None


def _is_spike(rec: dict[str, Any]) -> bool:
    kurtosis = rec.get("kurtosis")
    return bool(kurtosis is not None and kurtosis > SPIKE_KURTOSIS)


def budget_inputs(upload: Upload, baseline: Any) -> dict[str, Any] | None:
    """What the budget of every record of ``upload`` shares: baseline, feeds, Table 6-5 terms."""
    if baseline is None:
        return None
    f, f_0 = upload.feed_m_s, baseline.feed_m_s
    feeds = (units.mm_min(f), units.mm_min(f_0)) if f and f_0 else (None, None)  # both or neither
    return {
        "baseline": {"id": baseline.id, "value": baseline.value, "u": baseline.u, "n": baseline.n},
        "feed_mm_min": feeds[0],
        "baseline_feed_mm_min": feeds[1],
        # chosen: the sensor stays mounted between baseline and record (no remount is
        # recorded against uploads yet), so sensitivity, placement, path and geometry cancel
        "terms": list(SAME_MOUNTING_TERMS),
    }


def _budget(
    rms: float, rep: science.Repeatability, inputs: dict[str, Any]
) -> science.LoadFactorBudget:
    base = inputs["baseline"]
    return science.load_factor_budget(
        rms,
        Estimate(base["value"], base["u"]),
        repeatability=rep,
        baseline_n=base["n"],
        # stored in mm/min (the payload shows them): sim_core takes m/s
        feed_m_s=units.m_s(inputs["feed_mm_min"]),
        baseline_feed_m_s=units.m_s(inputs["baseline_feed_mm_min"]),
        terms=inputs["terms"],
    )


def assess(upload: Upload, records: list[dict[str, Any]], baseline: Any) -> HealthPayload:
    """Every record of an AE upload (its stored features) against ``baseline`` (or none)."""
    feed = units.mm_min(upload.feed_m_s) if upload.feed_m_s else None
    inputs = budget_inputs(upload, baseline)
    out: dict[str, Any] = {
        "baseline_id": baseline.id if baseline else None,
        "direction": upload.direction,
        "feed_mm_min": feed,
        "budget_inputs": inputs,
        "records": [],
    }
    # the capture's usable records: their spread is each record's repeatability
    spread = [r["rms"] for r in records if (r.get("rms") or 0) > 0 and not _is_spike(r)]
    rep = None
    if inputs is not None:
        base = inputs["baseline"]
        rep = science.record_repeatability(spread, Estimate(base["value"], base["u"]), base["n"])
    for rec in records:
        rms = rec.get("rms")
        row: dict[str, Any] = {
            "index": rec["index"],
            "time": record_time(upload, rec).isoformat(),
            "rms": rms,
            "spike": _is_spike(rec),
        }
        if inputs is not None and rep is not None and rms and rms > 0:
            b = _budget(float(rms), rep, inputs)
            judged = science.assess_load_factor(b.estimate, dof=b.dof)
            row.update(
                a=judged.a,
                u=b.estimate.u,
                u_rel=judged.u_rel,
                dof=_finite(b.dof),
                coverage_factor=b.coverage_factor,
                interval_95=list(b.interval),
                repeatability={
                    "u_rel": rep.u_rel,
                    "dof": rep.dof,
                    "n": rep.n,
                    "source": rep.source,
                },
                cls=judged.cls,
                confident_cls=judged.confident_cls,
                p_exceed=dict(zip(("2x", "3x", "5x"), judged.p_exceed, strict=True)),
                f_w=judged.f_w,
                f_w_band=[judged.f_w_low, judged.f_w_high],
            )
        work = science.normal_work(feed, row.get("a"))
        row["normal_work"] = {"state": work.state.value, "reasons": list(work.reasons)}
        out["records"].append(row)
    return HealthPayload.model_validate(out)


def stored(payload: HealthPayload) -> dict[str, Any]:
    """The ``health`` result as stored: a record without a load factor has no ``a`` ...
    ``f_w_band`` keys (readers tell an assessed record by ``"a" in record``)."""
    return payload.model_dump(mode="json", exclude_unset=True)


def budget_view(point: dict[str, Any]) -> dict[str, Any] | None:
    """The GUM budget table of one assessed record (a point of :func:`axis_evaluations`).

    ``rows``: each input's ``name``, ``symbol``, ``value`` and ``u`` in ``unit``,
    ``sensitivity`` ``c_i = da/dx_i``, ``contribution`` ``|c_i| u`` (unit of ``a``),
    ``share`` of the variance ``u_c^2``, ``dof`` (``None``: exactly known), ``kind`` (A/B),
    ``source``. ``None`` for a record assessed before budgets were stored.
    """
    inputs, rep = point.get("budget_inputs"), point.get("repeatability")
    if not inputs or not rep or not point.get("rms"):
        return None
    dof = math.inf if rep["dof"] is None else rep["dof"]
    b = _budget(
        float(point["rms"]),
        science.Repeatability(rep["u_rel"], dof, rep["n"], rep["source"]),
        inputs,
    )
    u_c = b.estimate.u
    return {
        "a": b.estimate.value,
        "u": u_c,
        "u_rel": b.estimate.u_rel,
        "dof": _finite(b.dof),
        "confidence": b.confidence,
        "coverage_factor": b.coverage_factor,
        "interval": list(b.interval),
        "law": LAW,
        "rows": [
            {
                "name": r.name,
                "symbol": r.symbol,
                "value": r.value,
                "u": r.u,
                "unit": r.unit,
                "sensitivity": r.sensitivity,
                "contribution": r.contribution,
                "share": (r.contribution / u_c) ** 2 if u_c > 0 else 0.0,
                "dof": _finite(r.dof),
                "kind": r.kind,
                "source": r.source,
            }
            for r in b.rows
        ],
    }


def normal_work_summary(points: list[dict[str, Any]]) -> dict[str, Any]:
    """The "normal work" rule over an axis's records (spikes left out): the newest record's
    state and reasons, and how many records are normal, flagged or unknown."""
    usable = [p for p in points if not p["spike"]]
    states = [science.normal_work(units.m_s(p.get("feed_mm_min")), p.get("a")) for p in usable]
    counts = {s.value: sum(1 for w in states if w.state is s) for s in science.WorkState}
    last = usable[-1] if usable else None
    return {
        "state": states[-1].state.value if states else science.WorkState.UNKNOWN.value,
        "reasons": list(states[-1].reasons) if states else ["no AE records"],
        "upload_id": last["upload_id"] if last else None,
        "record": last["index"] if last else None,
        "feed_mm_min": last.get("feed_mm_min") if last else None,
        "load_factor": last.get("a") if last else None,
        "counts": counts,
        "limits": {
            "feed_mm_min": units.mm_min(science.NORMAL_WORK_FEED_M_S),
            "load_factor": science.NORMAL_WORK_LOAD_FACTOR,
        },
        "source": NORMAL_WORK_SOURCE,
    }


def axis_evaluations(session: Session, axis_id: int) -> list[dict[str, Any]]:
    """Every assessed record of an axis, oldest first, with its upload id."""
    rows = session.execute(
        select(Upload.id, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == ResultKind.HEALTH)
    ).all()
    points = [
        {
            **rec,
            "upload_id": uid,
            "direction": payload.get("direction"),
            "feed_mm_min": payload.get("feed_mm_min"),
            "budget_inputs": payload.get("budget_inputs"),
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
