"""The comparison job: drive an axis's model with a trace's setpoint, store the residuals.

Measured signals are taken by kind from the parsed trace (SINUMERIK meas. system 1 is the
motor encoder, meas. system 2 the direct linear scale on the GEISS linear axes), put on
the setpoint's time grid, and held against the model by :func:`sim_core.residuals.compare`.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from backend import units
from backend.db import Database
from backend.ingest.axes import MEASURED  # trace signal kind -> model signal
from backend.ingest.trace import SignalKind, TraceSignal
from backend.jobs.runner import JobContext
from backend.models import Axis, Upload
from backend.payloads.comparison import Action, ComparisonDone, ComparisonNoReference
from backend.services import life, references, signals
from backend.services.downsample import minmax
from backend.storage import results
from backend.storage.results import ResultKind
from sim_core import long_traces, reduced_gantry, residuals
from sim_core.mechanics import LinearTrainParams
from sim_core.results import SimulationResult

STORED_POINTS = 20_000  # per signal kept for charts; metrics use every sample
# SINAMICS reports currents as rms values (r0078, the trace's ActCurr); the model's i_q is the
# peak of the phase current (amplitude-invariant dq): measured rms -> peak before comparing.
IQ_RMS_TO_PEAK = math.sqrt(2.0)


@dataclass
class TraceInput:
    """A trace reduced to what the model needs, on one time grid (the setpoint's)."""

    t: np.ndarray
    x_ref: np.ndarray
    measured: dict[str, np.ndarray]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def trace_input(trace: list[TraceSignal], axis_name: str, kind: str = "linear") -> TraceInput:
    """Pick the setpoint and the measured signals of ``axis_name`` from a parsed trace.

    Positions stay in the trace's own coordinates (machine coordinates, offsets, negative
    values). A rotary axis traced as a modulo axis (0 ... 360 deg, jumping back at the wrap)
    is unwrapped: the setpoint by its own jumps, each measured position by its difference
    to the setpoint taken modulo one turn, so setpoint and actual stay one turn together.
    """
    mine = [s for s in trace if s.axis_name in (axis_name, None)]
    setpoint = _first(mine, (SignalKind.POSITION_SETPOINT,))
    if setpoint is None:
        found = ", ".join(sorted({str(s.kind) for s in mine})) or "none"
        axes = sorted({s.axis_name for s in trace if s.axis_name})
        raise ValueError(
            f"the trace has no position setpoint for axis {axis_name} (signal kinds of "
            f"{axis_name}: {found}; axes in the trace: {', '.join(axes) or 'none named'}); "
            "the model needs the recorded set position to be driven"
        )
    t = setpoint.time - setpoint.time[0]
    x_ref = setpoint.value.copy()
    rotary = kind == "rotary"
    if rotary:
        x_ref = np.unwrap(x_ref, period=2.0 * math.pi)
    measured = {}
    for name, kinds in MEASURED.items():
        sig = _first(mine, kinds)
        if sig is not None and sig.value.size >= 2:
            scale = IQ_RMS_TO_PEAK if name == "i_q" else 1.0
            values = scale * np.interp(setpoint.time, sig.time, sig.value)
            if rotary and name in ("x_L", "x_M"):  # one turn together with the setpoint
                values = x_ref - _wrap(x_ref - values)
            measured[name] = values
    if not measured:
        raise ValueError(f"the trace has no measured signal of axis {axis_name} to compare")
    return TraceInput(t, x_ref, measured)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """An angle difference into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _first(sigs: list[TraceSignal], kinds: tuple[SignalKind, ...]) -> TraceSignal | None:
    for kind in kinds:
        for s in sigs:
            if s.kind == kind:
                return s
    return None


def trace_of(session: Session, upload: Upload) -> tuple[Axis, list[TraceSignal]]:
    """The axis of a trace upload and its parsed signals."""
    if upload.axis is None:
        raise ValueError(f"upload {upload.id} names no axis; upload it with the form field 'axis'")
    return upload.axis, signals.load_signals(session, upload.source_upload_id or upload.id)


def load_trace_input(session: Session, upload: Upload) -> tuple[Axis, TraceInput]:
    axis, trace = trace_of(session, upload)
    return axis, trace_input(trace, axis.name, axis.kind)


@dataclass
class Run:
    """One comparison: the metrics payload, the replayed model and the series behind it."""

    payload: ComparisonDone
    data: TraceInput
    result: SimulationResult
    reference: references.Reference
    comparison: residuals.Comparison
    extra: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)


def run(
    data: TraceInput,
    reference: references.Reference,
    axis_name: str,
    result: SimulationResult | None = None,
) -> Run:
    """Drive the reference model with the trace's setpoint and compare it with the
    measurement (``result``: the replay already made, e.g. one side of a coupled gantry)."""
    x_meas = first_position(data)
    if result is not None:
        pass
    elif reference.full is not None and data.t[-1] - data.t[0] > long_traces.MAX_WINDOW_S:
        result = long_traces.replay_long(reference.full, data.t, data.x_ref, x_meas=x_meas)
    else:  # the reduced model replays a trace of any length in one go
        result = reference.replay(data.t, data.x_ref, float(x_meas[0]))
    comparison = residuals.compare(data.t, data.measured, result)
    payload = ComparisonDone.model_validate(
        {
            "status": "done",
            "axis": axis_name,
            "model": reference.kind,
            "parameter_set_id": reference.parameter_set_id,
            **comparison.to_payload(),
        }
    )
    return Run(payload, data, result, reference, comparison)


def first_position(data: TraceInput) -> np.ndarray:
    """The measured position (linear scale, else motor encoder), else the setpoint."""
    return data.measured.get("x_L", data.measured.get("x_M", data.x_ref))


def coupled(
    this: tuple[Axis, TraceInput, references.Reference],
    other: tuple[Axis, TraceInput, references.Reference],
) -> tuple[Run, Run] | None:
    """Both sides of a gantry replayed through the coupled gantry model: the master's set
    position drives both and the beam couples the carriages. Full models: the master's
    scale closes both loops (:func:`sim_core.residuals.replay` of the pair); identified
    reduced models: each its own loop, the beam acting through the PI speed loops
    (:func:`sim_core.reduced_gantry.replay_reduced_pair`). None when one side is full and
    the other reduced, or a full-model trace is longer than one replay window."""
    (ax, data, ref), (ax_o, _, ref_o) = this, other
    master, slave = (this, other) if ax_o.master_axis == ax.name else (other, this)
    gantry = references.gantry_params(master[0])
    x0 = [float(np.interp(data.t[0], d.t, first_position(d))) for _, d, _ in (master, slave)]
    x_ref = np.interp(data.t, master[1].t, master[1].x_ref)
    names = (master[0].name, slave[0].name)
    if master[2].reduced is not None and slave[2].reduced is not None:
        pair = reduced_gantry.replay_reduced_pair(
            master[2].reduced,
            slave[2].reduced,
            gantry,
            data.t,
            x_ref,
            x_start=(x0[0], x0[1]),
            names=names,
        )
    elif ref.full is None or ref_o.full is None or data.duration_s > long_traces.MAX_WINDOW_S:
        return None
    else:
        pair = residuals.replay(
            [master[2].full, slave[2].full],  # type: ignore[list-item]
            data.t,
            x_ref,
            x_start=x0,
            gantry=gantry,
        )
    sides = []
    for a, (row, d, rf) in enumerate((this, other)):
        i = names.index(row.name)
        one = SimulationResult(
            t=pair.t, data=pair.data[:, i : i + 1, :], axes=(row.name,), kinds=(pair.kinds[i],)
        )
        d_here = d if a == 0 else _on_grid(d, data.t)
        sides.append(run(d_here, rf, row.name, one))
    return sides[0], sides[1]


def _on_grid(data: TraceInput, t: np.ndarray) -> TraceInput:
    """``data`` interpolated onto another trace grid of the same recording."""
    return TraceInput(
        t,
        np.interp(t, data.t, data.x_ref),
        {k: np.interp(t, data.t, v) for k, v in data.measured.items()},
    )


def add_skew(r: Run, other: Run, partner: str, how: str = "independent") -> None:
    """The gantry's skew (this side minus the partner side, SI) as one more residual signal.

    ``r`` and ``other`` are the two sides' runs (``how``: through the coupled gantry model,
    or each side on its own); the measured skew is the difference of the two measured
    positions on this trace's grid, the model's the difference of the two replayed
    positions. A skew the model does not explain is misalignment or a side that drags.
    """
    pos = r.comparison.position_signal
    pos_o = other.comparison.position_signal
    if pos not in ("x_L", "x_M") or pos_o not in ("x_L", "x_M"):
        return
    t = r.data.t
    meas = r.comparison.measured[pos] - np.interp(t, other.data.t, other.comparison.measured[pos_o])
    model = r.comparison.model[pos] - np.interp(t, other.data.t, other.comparison.model[pos_o])
    res = meas - model
    r.payload.signals.append("skew")
    r.payload.units["skew"] = "m" if r.comparison.kind == "linear" else "rad"
    r.payload.metrics["skew"] = residuals.json_safe(residuals.explained_metrics(res, meas))
    r.payload.skew_partner = partner
    r.payload.skew_model = how
    r.extra["skew"] = {"measured": (t, meas), "model": (t, model), "residual": (t, res)}


def travel_check(axis: Axis, data: TraceInput) -> tuple[list[str], tuple[float, float]]:
    """Warnings when the trace leaves the axis's given travel, and the span it covers (SI).

    A travel is a check that warns, never a refusal: what the machine did is what it did.
    """
    positions = [data.x_ref, *(v for k, v in data.measured.items() if k in ("x_L", "x_M"))]
    lo = min(float(np.min(p)) for p in positions)
    hi = max(float(np.max(p)) for p in positions)
    warnings = []
    if (
        axis.travel_min is not None
        and axis.travel_max is not None
        and axis.travel_source != "learned"
    ):
        span = 1e-6 * (axis.travel_max - axis.travel_min)
        if lo < axis.travel_min - span or hi > axis.travel_max + span:
            fmt = units.position_text(axis.kind)
            warnings.append(
                f"the trace spans {fmt(lo)} ... {fmt(hi)}, outside the travel given for axis "
                f"{axis.name} ({fmt(axis.travel_min)} ... {fmt(axis.travel_max)}): check the "
                "travel (machine coordinates?) or the axis mapping"
            )
    return warnings, (lo, hi)


def series(r: Run) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``{signal: {"measured"|"model"|"residual"|"demand": (t, v)}}``, full resolution."""
    c = r.comparison
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for name in c.residuals:
        out[name] = {
            "measured": (c.t, c.measured[name]),
            "model": (c.t, c.model[name]),
            "residual": (c.t, c.residuals[name]),
        }
    out.update(r.extra)
    out["x_ref"] = {"demand": (c.t, c.x_ref)}
    return out


def gantry_partner(axis: Axis) -> Axis | None:
    """The other side of a gantry pair the machine defines (a slave names its master)."""
    for other in axis.machine.axes:
        if other.id != axis.id and (
            other.master_axis == axis.name or axis.master_axis == other.name
        ):
            return other
    return None


def run_compare_job(ctx: JobContext) -> None:
    """Job handler ``compare``: against the axis's reference model; stored with the duty.

    An axis without a reference model gets a result that says so and how to make one (the
    trace is stored and plotted; it is not a failed upload). A trace that also holds the
    other side of a gantry pair gets the skew between the sides as a residual.
    """
    partner: tuple[Axis, TraceInput, references.Reference] | None = None
    with ctx.db.read() as session:
        upload = session.get_one(Upload, ctx.upload_id)
        axis, trace = trace_of(session, upload)
        data = trace_input(trace, axis.name, axis.kind)
        warnings, span = travel_check(axis, data)
        machine_name, axis_id = upload.machine.name, axis.id
        try:
            reference: references.Reference | None = references.model_for(session, axis)
        except references.NoReferenceError:
            reference = None
        other = gantry_partner(axis)
        if (
            reference is not None
            and other is not None
            and any(s.axis_name == other.name for s in trace)
        ):
            try:
                partner = (
                    other,
                    trace_input(trace, other.name, other.kind),
                    references.model_for(session, other),
                )
            except ValueError as exc:  # no setpoint of the partner, or no reference of it
                warnings.append(f"no skew with {other.name}: {exc}")
    learn_travel(ctx.db, axis_id, span)
    if reference is None:
        payload = no_reference_payload(machine_name, axis.name, ctx.upload_id, warnings)
        results.store(ctx.db, ctx.upload_id, ResultKind.COMPARISON, stored(payload), None)
        return
    ctx.progress(0.05, f"simulating {data.duration_s:.1f} s of {axis.name}")
    pair = coupled((axis, data, reference), partner) if partner is not None else None
    if pair is not None:
        r, other_run = pair
        add_skew(r, other_run, other_run.payload.axis, "coupled gantry model")
    else:
        r = run(data, reference, axis.name)
        if partner is not None:
            name = partner[0].name
            add_skew(r, run(partner[1], partner[2], name), name, "each side on its own")
    r.payload.warnings = warnings
    ctx.progress(0.8, "storing residuals")
    results.store(ctx.db, ctx.upload_id, ResultKind.COMPARISON, stored(r.payload), _pack(r))
    train = reference.full.params.train if reference.full is not None else None
    if isinstance(train, LinearTrainParams):  # the ballscrew's duty: what its life is spent on
        duty = life.duty_payload(r.result, train.lead)
        results.store(ctx.db, ctx.upload_id, ResultKind.DUTY, duty.model_dump(mode="json"), None)


def no_reference_payload(
    machine: str, axis: str, upload_id: int, warnings: list[str]
) -> ComparisonNoReference:
    """The comparison of a trace whose axis has no reference model: what to do instead."""
    return ComparisonNoReference(
        status="no_reference",
        axis=axis,
        message=f"axis {axis}: {references.NO_REFERENCE}",
        action=Action(
            label="identify the reference model from this trace",
            method="POST",
            path=f"/api/v1/axes/{machine}/{axis}/calibrate",
            body={"upload_id": upload_id, "reference": True},
        ),
        warnings=warnings,
    )


def stored(payload: ComparisonDone | ComparisonNoReference) -> dict[str, Any]:
    """A comparison as it is stored: the fields it has (no ``skew_partner`` without one)."""
    return payload.model_dump(mode="json", exclude_unset=True)


def learn_travel(db: Database, axis_id: int, span: tuple[float, float]) -> None:
    """An axis whose travel nobody gave learns it from the traces (the span they cover)."""
    with db.write() as session:
        axis = session.get_one(Axis, axis_id)
        if axis.travel_source not in (None, "", "unknown", "learned"):
            return
        lo = span[0] if axis.travel_min is None else min(axis.travel_min, span[0])
        hi = span[1] if axis.travel_max is None else max(axis.travel_max, span[1])
        if (lo, hi) != (axis.travel_min, axis.travel_max):
            axis.travel_min, axis.travel_max, axis.travel_source = lo, hi, "learned"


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
