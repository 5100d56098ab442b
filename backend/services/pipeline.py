"""The job handlers: each processing step, then the health evaluation it feeds."""

from __future__ import annotations

from backend.jobs import runner
from backend.jobs.runner import Handler, JobContext
from backend.models import Job, Upload
from backend.services import alarms, baselines, health
from backend.services.ae_features import run_features_job
from backend.services.calibration import run_calibrate_job
from backend.services.comparison import run_compare_job
from backend.states import JobKind


def _axis_id(ctx: JobContext) -> int | None:
    with ctx.db.read() as session:
        return session.get_one(Upload, ctx.upload_id).axis_id


def ae_features(ctx: JobContext) -> None:
    run_features_job(ctx)
    health.evaluate_upload(ctx.db, ctx.upload_id)
    if (axis_id := _axis_id(ctx)) is not None:
        alarms.evaluate(ctx.db, axis_id)


def compare(ctx: JobContext) -> None:
    run_compare_job(ctx)
    if (axis_id := _axis_id(ctx)) is not None:
        alarms.evaluate(ctx.db, axis_id)


def calibrate(ctx: JobContext) -> None:
    run_calibrate_job(ctx)
    with ctx.db.write() as session:
        made_reference = bool(session.get_one(Job, ctx.job_id).args.get("reference", True))
        if made_reference and not runner.pending(session, ctx.upload_id, JobKind.COMPARE):
            # the trace's own comparison now runs against the model just fitted
            runner.enqueue(session, ctx.upload_id, JobKind.COMPARE)
    if (axis_id := _axis_id(ctx)) is not None:
        alarms.evaluate(ctx.db, axis_id)


def baseline(ctx: JobContext) -> None:
    """Make an AE baseline from ``args.upload_ids`` (their features done), re-assess."""
    with ctx.db.write() as session:
        job = session.get_one(Job, ctx.job_id)
        upload = session.get_one(Upload, ctx.upload_id)
        if upload.axis is None:
            raise ValueError(f"upload {ctx.upload_id} names no axis")
        made = baselines.create(
            session,
            upload.axis,
            list(job.args.get("upload_ids", [])),
            job.args.get("feature", "rms"),
        )
        axis_id = made.axis_id
    health.reassess_axis(ctx.db, axis_id)
    alarms.evaluate(ctx.db, axis_id)


HANDLERS: dict[str, Handler] = {
    JobKind.BASELINE: baseline,
    JobKind.AE_FEATURES: ae_features,
    JobKind.COMPARE: compare,
    JobKind.CALIBRATE: calibrate,
}
