"""The job handlers: each processing step, then the health evaluation it feeds."""

from __future__ import annotations

from backend.jobs.runner import Handler, JobContext
from backend.models import Upload
from backend.services import alarms, health
from backend.services.ae_features import run_features_job
from backend.services.calibration import run_calibrate_job
from backend.services.comparison import run_compare_job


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
    if (axis_id := _axis_id(ctx)) is not None:
        alarms.evaluate(ctx.db, axis_id)


HANDLERS: dict[str, Handler] = {
    "ae_features": ae_features,
    "compare": compare,
    "calibrate": calibrate,
}
