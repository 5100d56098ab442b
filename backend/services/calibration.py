"""The calibration job: fit the wear-sensitive model parameters of an axis to a trace."""

from __future__ import annotations

from sqlalchemy import select

from backend.jobs.runner import JobContext
from backend.models import Job, ParameterSet, Upload
from backend.services import models
from backend.services.comparison import load_trace_input
from sim_core import calibration


def run_calibrate_job(ctx: JobContext) -> None:
    """Job handler ``calibrate``; ``args``: ``params`` (names, optional), ``reference``
    (bool: the result becomes the axis's reference model), ``name``."""
    with ctx.db.read() as session:
        job = session.get_one(Job, ctx.job_id)
        args = dict(job.args or {})
        upload = session.get_one(Upload, ctx.upload_id)
        axis, data = load_trace_input(session, upload)
        # A drift fit starts from the reference model; the first fit from the preset.
        model, start = models.model_for(session, axis)
        axis_id, start_id = axis.id, start.id if start else None
    x_start = float(data.measured.get("x_L", data.x_ref)[0])
    fit = calibration.calibrate(
        model,
        data.t,
        data.x_ref,
        data.measured,
        params=args.get("params"),
        x_start=x_start,
        progress=lambda f, msg: ctx.progress(0.95 * f, msg),
    )
    reference = bool(args.get("reference", True))
    with ctx.db.write() as session:
        session.add(
            ParameterSet(
                axis_id=axis_id,
                name=args.get("name") or f"calibration of upload {ctx.upload_id}",
                source="calibration",
                is_reference=reference,
                upload_id=ctx.upload_id,
                model_version=fit.model_version,
                # What with_overrides takes for the calibrated model (incl. tied values).
                values={k: float(v) for k, v in fit.overrides.items()},
                ci={k: [float(lo), float(hi)] for k, (lo, hi) in fit.ci95.items()},
                fit={**fit.to_payload(), "started_from_parameter_set": start_id},
            )
        )
        if reference:
            # The trace's own comparison now runs against the model just fitted.
            pending = session.scalar(
                select(Job.id).where(
                    Job.upload_id == ctx.upload_id,
                    Job.kind == "compare",
                    Job.status.in_(("queued", "processing")),
                )
            )
            if pending is None:
                session.add(Job(upload_id=ctx.upload_id, kind="compare"))
