"""The calibration job: fit an axis's reference model to a trace, or re-fit it for drift.

Two methods. An axis with a full preset (the GEISS demo axes) is calibrated as before: the
wear-sensitive parameters of the full drive model (:mod:`sim_core.calibration`). Any other
axis — one with nothing but a drive template — gets the reduced closed-loop model that a
2-4 ms trace can support, identified from the trace (:mod:`sim_core.identification`);
values that machine data or the user gave (Kv, feedforward, speed-loop time) are fixed
there, not fitted. A later trace is fitted from the reference, so the fitted values drift as
the drive wears; the full method reports whether its fit converged, which candidates the
trace could not inform (kept fixed, with the reason) and the whole inertia where it could not
tell motor from load (``fit.combined``). The drift alarm compares values against both
calibrations' uncertainties (``backend.services.alarms``).
"""

from __future__ import annotations

from typing import Any

from backend.jobs.runner import JobContext
from backend.models import Axis, Job, ParameterSet, Upload
from backend.services import references
from backend.services.comparison import TraceInput, load_trace_input
from sim_core import calibration, identification

FIXED_BY_MACHINE = ("kv", "ff")
"""Reduced-model values an axis's parameters (machine data, user) fix instead of the fit.
MD32810 EQUIV_SPEEDCTRL_TIME (``T_v`` from machine data) is not among them: it is the NC's
1st-order stand-in for the speed loop, used to balance the feedforward, not the loop itself
(the identified loop may be a PI of 2nd order)."""


def run_calibrate_job(ctx: JobContext) -> None:
    """Job handler ``calibrate``; ``args``: ``params`` (names, optional), ``reference``
    (bool: the result becomes the axis's reference model), ``name``, ``method``
    (``auto`` | ``full`` | ``reduced``; auto: full for a preset axis, else reduced)."""
    with ctx.db.read() as session:
        job = session.get_one(Job, ctx.job_id)
        args = dict(job.args or {})
        upload = session.get_one(Upload, ctx.upload_id)
        axis, data = load_trace_input(session, upload)
        reference = bool(args.get("reference", True))
        ref_set = references.reference_set(session, axis.id)
        method = choose_method(axis, ref_set, args.get("method") or "auto")
        if method == "full":
            start = references.model_for(session, axis)
            row = _full(ctx, start, data, args)
        else:
            row = _reduced(ctx, session, axis, data, None if reference else ref_set)
        axis_id = axis.id
        start_id = ref_set.id if ref_set is not None and not reference else None
    with ctx.db.write() as session:
        session.add(
            ParameterSet(
                axis_id=axis_id,
                name=args.get("name") or f"calibration of upload {ctx.upload_id}",
                source="calibration",
                is_reference=reference,
                upload_id=ctx.upload_id,
                model_version=row["model_version"],
                values=row["values"],
                ci=row["ci"],
                fit={**row["fit"], "started_from_parameter_set": start_id, "method": method},
            )
        )


def choose_method(axis: Axis, ref_set: ParameterSet | None, asked: str) -> str:
    """``full`` for an axis with a preset whose reference is not a reduced model, else
    ``reduced``; an explicit ``full`` needs a preset or template model (ValueError)."""
    if asked not in ("auto", "full", "reduced"):
        raise ValueError(f"method {asked!r}: must be auto, full or reduced")
    if asked != "auto":
        return asked
    return "full" if axis.preset and not references.is_reduced(ref_set) else "reduced"


def _full(
    ctx: JobContext, start: references.Reference, data: TraceInput, args: dict[str, Any]
) -> dict[str, Any]:
    assert start.full is not None
    x_start = float(data.measured.get("x_L", data.x_ref)[0])
    fit = calibration.calibrate(
        start.full,
        data.t,
        data.x_ref,
        data.measured,
        params=args.get("params"),
        x_start=x_start,
        progress=lambda f, msg: ctx.progress(0.95 * f, msg),
    )
    ci = {k: [float(lo), float(hi)] for k, (lo, hi) in fit.ci95.items()}
    # the whole inertia also when J_M and m_L were fitted apart: the drift rule compares it
    ci.update({k: [float(v) for v in c["ci95"]] for k, c in fit.combined.items() if k not in ci})
    if not fit.converged:
        ctx.progress(0.96, f"calibration did not converge: {fit.message}")
    return {
        "model_version": fit.model_version,
        # What with_overrides takes for the calibrated model (incl. tied values; an inertia
        # pair fitted as one, J_total, as its two members with their split kept).
        "values": {k: float(v) for k, v in fit.overrides.items()},
        "ci": ci,
        "fit": fit.to_payload(),
    }


def _reduced(
    ctx: JobContext, session: Any, axis: Axis, data: TraceInput, drift_of: ParameterSet | None
) -> dict[str, Any]:
    """Identify the reduced closed-loop model; a drift re-fit (``drift_of`` the reference)
    starts from the reference and keeps fixed what the reference fixed."""
    r, k_T, why = references.force_scale(axis)
    given = {k: float(v) for k, v in (axis.parameters or {}).items() if k in FIXED_BY_MACHINE}
    sources = dict(axis.parameter_sources or {})
    start = None
    fixed = dict(given)
    if drift_of is not None and references.is_reduced(drift_of):
        start = references.reduced_params(axis, drift_of.values)
        for name in (drift_of.fit or {}).get("fixed", {}):
            if name in drift_of.values and name not in ("r", "k_T"):
                fixed[name] = float(drift_of.values[name])
    ident = identification.identify(
        data.t,
        data.x_ref,
        data.measured,
        kind="rotary" if axis.kind == "rotary" else "linear",
        r=r,
        k_T=k_T,
        fixed=fixed,
        start=start,
        progress=lambda f, msg: ctx.progress(0.95 * f, msg),
    )
    payload = ident.to_payload()
    payload["force_scale"] = why
    payload["given"] = {k: sources.get(k, "axis parameters") for k in given}
    return {
        "model_version": ident.model_version,
        "values": {k: float(v) for k, v in ident.values.items()},
        "ci": {k: [float(lo), float(hi)] for k, (lo, hi) in ident.ci95.items()},
        "fit": payload,
    }
