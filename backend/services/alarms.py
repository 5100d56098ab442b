"""Alarm rules, evaluated after every assessment: raise with debounce, clear, explain.

Rules per axis (:mod:`backend.services.alarm_rules`, the defaults until an engineer
changes them):
``ae_high_wear`` / ``ae_elevated`` on the AE load factor (JCGM 106 decision: the limit is
exceeded with probability >= ``confidence``; debounce ``n`` of ``m``, clear after ``k``),
``residual`` on the model residual rms of ``signal`` against ``factor`` x its rms in the
reference calibration (the noise level), ``drift`` on fitted parameters that moved more than
``relative`` from the reference by more than both calibrations' uncertainties explain
(:func:`sim_core.calibration.significant_change`: ``|delta| > 1.96 sqrt(u_ref^2 + u^2)``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db import Database
from backend.models import Alarm, AlarmRules, ParameterSet, Result, SensorCheck, Upload, utcnow
from backend.services import alarm_rules, health, references
from backend.states import OPEN_ALARM, AlarmStatus
from backend.storage.results import ResultKind
from sim_core import failure_modes, uncertainty
from sim_core.calibration import estimates, significant_change
from sim_core.sensor_health import PLBCheck, sensor_health


def rules_for(session: Session, axis_id: int) -> alarm_rules.RuleSet:
    """The axis's rules: its stored overrides over the defaults."""
    row = session.get(AlarmRules, axis_id)
    return alarm_rules.DEFAULT.merged(row.rules if row is not None else {})


def sensor_state(session: Session, axis_id: int) -> dict[str, Any] | None:
    """Bayesian sensor/coupling health from the pencil-lead checks of the current mounting."""
    checks = session.scalars(
        select(SensorCheck)
        .where(SensorCheck.axis_id == axis_id)
        .order_by(SensorCheck.recorded_at, SensorCheck.id)
    ).all()
    if not checks:
        return None
    mounting = checks[-1].mounting
    current = [PLBCheck(c.amplitude_v, c.duration_s) for c in checks if c.mounting == mounting]
    state = sensor_health(current)
    return {
        "p_faulty": state.p_faulty,
        "doubtful": state.doubtful,
        "mounting": mounting,
        "checks": len(current),
    }


def evaluate(db: Database, axis_id: int) -> None:
    """Run every rule of an axis over its history; raise or clear alarms."""
    with db.write() as session:
        rules = rules_for(session, axis_id)
        sensor = sensor_state(session, axis_id)
        doubtful = bool(sensor and sensor["doubtful"])
        points = [
            p for p in health.axis_evaluations(session, axis_id) if "a" in p and not p["spike"]
        ]
        for name, rule in (
            ("ae_high_wear", rules.ae_high_wear),
            ("ae_elevated", rules.ae_elevated),
        ):
            if not rule.enabled:
                continue
            over = [
                uncertainty.confident_exceedance(
                    p["a"],
                    p["u"],
                    rule.limit,
                    rule.confidence,
                    # few records: Student's t, not the normal (null: infinite dof)
                    dof=p.get("dof") or math.inf,
                )
                for p in points
            ]
            triggers = [p for p, o in zip(points, over, strict=True) if o][-rule.n :]
            _apply(
                session,
                axis_id,
                name,
                (rule.severity, rule.debounce()),
                over,
                doubtful,
                f"AE load factor confidently above {rule.limit:g}x baseline in "
                f"{rule.n} of the last {rule.m} records",
                {"records": _refs(triggers), "signals": ["ae"]},
                "ae_class",
                "",
            )
        _residual_rule(session, axis_id, rules.residual, doubtful)
        _drift_rule(session, axis_id, rules.drift, doubtful)


def _refs(points: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [
        {
            "upload_id": p["upload_id"],
            "record": p["index"],
            "time": p["time"],
            "a": p["a"],
            "p_exceed": p.get("p_exceed"),
        }
        for p in points
    ]


def _apply(
    session: Session,
    axis_id: int,
    source: str,
    how: tuple[str, failure_modes.DebounceConfig],
    over: list[bool],
    doubtful: bool,
    message: str,
    explanation: dict[str, Any],
    kind: failure_modes.AlarmKind,
    signal_name: str,
) -> None:
    severity, cfg = how
    active_now = bool(over) and bool(failure_modes.debounce(over, cfg)[-1])
    open_alarm = session.scalar(
        select(Alarm).where(
            Alarm.axis_id == axis_id,
            Alarm.source == source,
            Alarm.status.in_(OPEN_ALARM),
        )
    )
    if active_now and open_alarm is None:
        causes = failure_modes.likely_causes([failure_modes.alarm_signal(kind, signal_name)])
        session.add(
            Alarm(
                axis_id=axis_id,
                source=source,
                severity=severity,
                message=message,
                sensor_doubtful=doubtful,
                explanation={
                    **explanation,
                    "likely_causes": [
                        {
                            "key": m.key,
                            "component": m.component,
                            "mode": m.mode,
                            "detection": list(m.detection),
                        }
                        for m in causes
                    ],
                },
            )
        )
    elif not active_now and open_alarm is not None and over:
        open_alarm.status = AlarmStatus.CLEARED
        open_alarm.cleared_at = utcnow()


def _residual_rule(
    session: Session, axis_id: int, rule: alarm_rules.ResidualRule, doubtful: bool
) -> None:
    if not rule.enabled:
        return
    reference = references.reference_set(session, axis_id)
    noise = (reference.fit.get("residual_rms") or {}).get(rule.signal) if reference else None
    if not noise:
        return
    rows = session.execute(
        select(Upload.id, Upload.recorded_at, Upload.received_at, Result.payload)
        .join(Result, Result.upload_id == Upload.id)
        .where(Upload.axis_id == axis_id, Result.kind == ResultKind.COMPARISON)
    ).all()
    rows = sorted(rows, key=lambda r: (r.recorded_at or r.received_at, r.id))
    values = [((r.payload.get("metrics") or {}).get(rule.signal) or {}).get("rms") for r in rows]
    pairs = [(r, v) for r, v in zip(rows, values, strict=True) if v is not None]
    limit = rule.factor * float(noise)
    over = [v > limit for _, v in pairs]
    triggers = [{"upload_id": r.id, "rms": v} for r, v in pairs if v > limit][-rule.n :]
    _apply(
        session,
        axis_id,
        f"residual:{rule.signal}",
        (rule.severity, rule.debounce()),
        over,
        doubtful,
        f"model residual of {rule.signal} above {rule.factor:g}x its reference level ({limit:.3g})",
        {"uploads": triggers, "limit": limit, "signals": [rule.signal]},
        "residual",
        rule.signal,
    )


def _drift_rule(
    session: Session, axis_id: int, rule: alarm_rules.DriftRule, doubtful: bool
) -> None:
    if not rule.enabled:
        return
    reference = references.reference_set(session, axis_id)
    if reference is None:
        return
    later = session.scalars(
        select(ParameterSet)
        .where(
            ParameterSet.axis_id == axis_id,
            ParameterSet.source == "calibration",
            ParameterSet.is_reference.is_(False),
            ParameterSet.created_at >= reference.created_at,
        )
        .order_by(ParameterSet.created_at, ParameterSet.id)
    ).all()
    ref_est = _estimates(reference)
    for name in rule.parameters:
        if name not in ref_est or not later:
            continue
        over = [_drifted(ref_est[name], _estimates(s).get(name), rule.relative) for s in later]
        last = later[-1]
        ref, u_ref = ref_est[name]
        now, u_now = _estimates(last).get(name, (ref, 0.0))
        _apply(
            session,
            axis_id,
            f"drift:{name}",
            (rule.severity, failure_modes.DebounceConfig(n=1, m=1, k=1)),
            over,
            doubtful,
            f"fitted {name} moved {100 * (now / ref - 1):+.0f} % from the reference "
            f"({abs(now - ref) / max(math.hypot(u_ref, u_now), 1e-300):.1f} x the combined "
            "standard uncertainty of both calibrations)",
            {
                "parameter_sets": [reference.id, last.id],
                "uploads": [reference.upload_id, last.upload_id],
                "values": [ref, now],
                "stderr": [u_ref, u_now],
            },
            "drift",
            _DRIFT_SIGNAL_OF.get(name, name),
        )


# Combined values have no entry in failure_modes' table: they show what their members show.
_DRIFT_SIGNAL_OF = {"J_total": "J_M", "m_eq": "m_L"}


def _estimates(pset: ParameterSet) -> dict[str, tuple[float, float]]:
    """``name -> (value, standard uncertainty)`` of a parameter set: what its fit reports
    with an uncertainty (:func:`sim_core.calibration.estimates`; a pair the trace could not
    separate only as their combination), else the value and the half-width of its stored
    95 % interval / 1.96."""
    out = estimates(pset.fit or {})
    for name, ci in (pset.ci or {}).items():
        value = (pset.values or {}).get(name)
        if name in out or value is None or not ci or None in ci:
            continue
        out[name] = (float(value), (float(ci[1]) - float(ci[0])) / (2 * 1.959963984540054))
    return out


def _drifted(ref: tuple[float, float], fit: tuple[float, float] | None, relative: float) -> bool:
    """Moved by more than ``relative`` of the reference and significantly against both
    calibrations' uncertainties."""
    if fit is None or ref[0] == 0:
        return False
    moved = abs(fit[0] / ref[0] - 1) > relative
    return moved and significant_change(ref[0], ref[1], fit[0], fit[1])


def residual_limits(session: Session, axis_id: int, units: Mapping[str, str]) -> dict[str, Any]:
    """The limits the alarm rules hold residuals to, for drawing them with the residuals.

    The ``residual`` rule (``alarm_rules.DEFAULT``, per-axis overrides) raises when the rms
    of one signal's residual exceeds ``factor`` x that signal's residual rms in the axis's
    reference calibration (the noise level). Returns ``{"signals": {name: {"rms_limit",
    "reference_rms", "factor", "unit"}}, "rule": {...}, "reference_set_id", "why"}``; the
    dict of signals is empty, and ``why`` says so, while there is no limit (rule disabled,
    no reference calibration, or no residual rms of that signal in it). Values in the
    signal's SI unit.
    """
    rule = rules_for(session, axis_id).residual
    reference = references.reference_set(session, axis_id)
    signal = rule.signal
    out: dict[str, Any] = {
        "rule": {
            "enabled": rule.enabled,
            "signal": rule.signal,
            "factor": rule.factor,
            "severity": rule.severity,
        },
        "reference_set_id": reference.id if reference else None,
        "signals": {},
        "why": None,
    }
    noise = ((reference.fit or {}).get("residual_rms") or {}).get(signal) if reference else None
    if not rule.enabled:
        out["why"] = "the residual alarm rule is disabled"
    elif reference is None:
        out["why"] = "no reference calibration yet: calibrate a healthy trace to set the limit"
    elif not noise:
        out["why"] = f"the reference calibration has no residual rms of {signal}"
    else:
        out["signals"][signal] = {
            "rms_limit": rule.factor * float(noise),
            "reference_rms": float(noise),
            "factor": rule.factor,
            "unit": units.get(signal, "SI"),
        }
    return out
