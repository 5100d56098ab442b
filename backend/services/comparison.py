"""The comparison job: drive an axis's model with a trace's setpoint, store the residuals.

Measured signals are taken by kind from the parsed trace (SINUMERIK meas. system 1 is the
motor encoder, meas. system 2 the direct linear scale on the GEISS linear axes), put on
the setpoint's time grid, and held against the model by :func:`sim_core.residuals.compare`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import Database
from backend.ingest.trace import SignalKind, TraceSignal
from backend.jobs.runner import JobContext
from backend.models import Axis, Result, Upload
from backend.services import life, models, signals
from backend.services.downsample import minmax
from sim_core import long_traces, machines, residuals
from sim_core.mechanics import LinearTrainParams
from sim_core.results import SimulationResult

COMPARISON = "comparison"
STORED_POINTS = 20_000  # per signal kept for charts; metrics use every sample
# SINAMICS reports currents as rms values (r0078, the trace's ActCurr); the model's i_q is the
# peak of the phase current (amplitude-invariant dq): measured rms -> peak before comparing.
IQ_RMS_TO_PEAK = math.sqrt(2.0)

# Trace signal kind -> model signal (sim_core._kernel.SIGNALS), in order of preference.
MEASURED: Mapping[str, tuple[SignalKind, ...]] = {
    "x_L": (SignalKind.POSITION_ACTUAL_2,),
    "x_M": (SignalKind.POSITION_ACTUAL_1,),
    "e": (SignalKind.FOLLOWING_ERROR, SignalKind.CONTROL_DEVIATION),
    "v_L": (SignalKind.VELOCITY_ACTUAL,),
    "w_M": (SignalKind.MOTOR_SPEED,),
    "i_q": (SignalKind.IQ,),
    "tau_ref": (SignalKind.TORQUE_SETPOINT,),
}


@dataclass
class TraceInput:
    """A trace reduced to what the model needs, on one time grid (the setpoint's)."""

    t: np.ndarray
    x_ref: np.ndarray
    measured: dict[str, np.ndarray]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def trace_input(trace: list[TraceSignal], axis_name: str) -> TraceInput:
    """Pick the setpoint and the measured signals of ``axis_name`` from a parsed trace."""
    mine = [s for s in trace if s.axis_name in (axis_name, None)]
    setpoint = _first(mine, (SignalKind.POSITION_SETPOINT,))
    if setpoint is None:
        found = ", ".join(sorted({str(s.kind) for s in trace})) or "none"
        raise ValueError(
            f"the trace has no position setpoint for axis {axis_name} (signal kinds: {found}); "
            "the model needs the recorded set position to be driven"
        )
    t = setpoint.time - setpoint.time[0]
    measured = {}
    for name, kinds in MEASURED.items():
        sig = _first(mine, kinds)
        if sig is not None and sig.value.size >= 2:
            scale = IQ_RMS_TO_PEAK if name == "i_q" else 1.0
            measured[name] = scale * np.interp(setpoint.time, sig.time, sig.value)
    if not measured:
        raise ValueError(f"the trace has no measured signal of axis {axis_name} to compare")
    return TraceInput(t, setpoint.value.copy(), measured)


def _first(sigs: list[TraceSignal], kinds: tuple[SignalKind, ...]) -> TraceSignal | None:
    for kind in kinds:
        for s in sigs:
            if s.kind == kind:
                return s
    return None


def load_trace_input(session: Session, upload: Upload) -> tuple[Axis, TraceInput]:
    if upload.axis is None:
        raise ValueError(f"upload {upload.id} names no axis; upload it with the form field 'axis'")
    return upload.axis, trace_input(signals.load_signals(session, upload.id), upload.axis.name)


@dataclass
class Run:
    """One comparison: the metrics payload, the replayed model and the series behind it."""

    payload: dict[str, Any]
    data: TraceInput
    result: SimulationResult
    model: machines.Axis


def run(
    data: TraceInput, model: machines.Axis, axis_name: str, parameter_set_id: int | None
) -> Run:
    """Drive ``model`` with the trace's setpoint and compare it with the measurement."""
    x_meas = data.measured.get("x_L", data.x_ref)
    if data.t[-1] - data.t[0] > long_traces.MAX_WINDOW_S:  # windows from standstills
        result = long_traces.replay_long(model, data.t, data.x_ref, x_meas=x_meas)
    else:
        result = residuals.replay(model, data.t, data.x_ref, x_start=float(x_meas[0]))
    comparison = residuals.compare(data.t, data.measured, result)
    payload = {
        "axis": axis_name,
        "parameter_set_id": parameter_set_id,
        "duration_s": data.duration_s,
        **comparison.to_payload(),
    }
    return Run(payload, data, result, model)


def series(r: Run) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``{signal: {"measured"|"model"|"residual"|"demand": (t, v)}}``, full resolution."""
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    t = r.data.t
    for name, measured in r.data.measured.items():
        model = np.interp(t, r.result.t, r.result.signal(name))
        out[name] = {
            "measured": (t, measured),
            "model": (t, model),
            "residual": (t, measured - model),
        }
    out["x_ref"] = {"demand": (t, r.data.x_ref)}
    return out


def run_compare_job(ctx: JobContext) -> None:
    """Job handler ``compare``: against the axis's reference model; stored with the duty."""
    with ctx.db.read() as session:
        upload = session.get_one(Upload, ctx.upload_id)
        axis, data = load_trace_input(session, upload)
        model, pset = models.model_for(session, axis)
        pset_id = pset.id if pset else None
    ctx.progress(0.05, f"simulating {data.duration_s:.1f} s of {axis.name}")
    r = run(data, model, axis.name, pset_id)
    ctx.progress(0.8, "storing residuals")
    store_result(ctx.db, ctx.upload_id, COMPARISON, r.payload, _pack(r))
    train = model.params.train
    if isinstance(train, LinearTrainParams):  # the ballscrew's duty: what its life is spent on
        store_result(
            ctx.db, ctx.upload_id, life.DUTY, life.duty_payload(r.result, train.lead), None
        )


def _pack(r: Run) -> bytes:
    """The series of a run, each min/max-reduced to STORED_POINTS, as one npz blob."""
    arrays: dict[str, np.ndarray] = {}
    for name, labels in series(r).items():
        for label, (t, v) in labels.items():
            t_d, v_d = minmax(t, v, STORED_POINTS)
            arrays[f"{name}.{label}.t"], arrays[f"{name}.{label}.v"] = t_d, v_d
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def unpack(blob: bytes) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``{signal: {"measured"|"model"|"residual"|"demand": (t, v)}}`` from a stored blob."""
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as npz:
        for key in npz.files:
            name, label, axis = key.rsplit(".", 2)
            if axis == "t":
                out.setdefault(name, {})[label] = (npz[key], npz[f"{name}.{label}.v"])
    return out


def store_result(
    db: Database, upload_id: int, kind: str, payload: dict[str, Any], data: bytes | None
) -> None:
    """Replace an upload's result of ``kind`` (a re-run supersedes the earlier one)."""
    with db.write() as session:
        session.execute(delete(Result).where(Result.upload_id == upload_id, Result.kind == kind))
        session.add(Result(upload_id=upload_id, kind=kind, payload=payload, data=data))


def get_result(session: Session, upload_id: int, kind: str) -> Result | None:
    return session.scalar(select(Result).where(Result.upload_id == upload_id, Result.kind == kind))


def residual_limits(session: Session, axis_id: int, units: Mapping[str, str]) -> dict[str, Any]:
    """The limits the alarm rules hold residuals to, for drawing them with the residuals.

    The ``residual`` rule (``alarms.DEFAULT_RULES``, per-axis overrides) raises when the rms
    of one signal's residual exceeds ``factor`` x that signal's residual rms in the axis's
    reference calibration (the noise level). Returns ``{"signals": {name: {"rms_limit",
    "reference_rms", "factor", "unit"}}, "rule": {...}, "reference_set_id", "why"}``; the
    dict of signals is empty, and ``why`` says so, while there is no limit (rule disabled,
    no reference calibration, or no residual rms of that signal in it). Values in the
    signal's SI unit.
    """
    # alarms imports this module (COMPARISON): imported here, when the limits are asked for
    from backend.services import alarms

    rule = alarms.rules_for(session, axis_id)["residual"]
    reference = models.reference_set(session, axis_id)
    signal = rule["signal"]
    out: dict[str, Any] = {
        "rule": {k: rule[k] for k in ("enabled", "signal", "factor", "severity")},
        "reference_set_id": reference.id if reference else None,
        "signals": {},
        "why": None,
    }
    noise = ((reference.fit or {}).get("residual_rms") or {}).get(signal) if reference else None
    if not rule["enabled"]:
        out["why"] = "the residual alarm rule is disabled"
    elif reference is None:
        out["why"] = "no reference calibration yet: calibrate a healthy trace to set the limit"
    elif not noise:
        out["why"] = f"the reference calibration has no residual rms of {signal}"
    else:
        out["signals"][signal] = {
            "rms_limit": rule["factor"] * float(noise),
            "reference_rms": float(noise),
            "factor": rule["factor"],
            "unit": units.get(signal, "SI"),
        }
    return out
