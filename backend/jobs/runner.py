"""The in-process job runner: one thread that claims queued jobs from the database.

Jobs are rows (``jobs`` table), inserted in the same transaction as their upload, so an
acknowledged upload always has its processing queued. A job left ``processing`` by a
crash is queued again at start. A failed job keeps its error until retried. Handlers
report progress (0..1 and a message) that the API shows while they run.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from backend.db import Database
from backend.ingest.errors import IngestError
from backend.models import Job, Upload, utcnow
from backend.observability import metrics
from backend.states import UNFINISHED_JOB, JobKind, JobStatus, UploadStatus

log = logging.getLogger(__name__)

# Errors whose message is meant for the user (bad data, a diverging model): shown as is.
EXPECTED_ERRORS: tuple[type[BaseException], ...] = (IngestError, ValueError)


@dataclass
class JobContext:
    db: Database
    job_id: int
    upload_id: int
    kind: str
    _last_report: float = 0.0

    def progress(self, fraction: float, message: str = "") -> None:
        """Record progress (throttled to 5 writes per second)."""
        now = time.monotonic()
        if now - self._last_report < 0.2 and fraction < 1.0:
            return
        self._last_report = now
        with self.db.write() as session:
            session.execute(
                update(Job)
                .where(Job.id == self.job_id)
                .values(progress=max(0.0, min(1.0, fraction)), message=message)
            )


Handler = Callable[[JobContext], None]


class JobRunner:
    """Runs queued jobs one at a time in a background thread."""

    def __init__(
        self,
        db: Database,
        handlers: Mapping[str, Handler],
        *,
        poll_s: float = 2.0,
        warm_up: Callable[[], None] | None = None,
    ) -> None:
        self.db = db
        self.handlers = dict(handlers)
        self.poll_s = poll_s
        self.warm_up = warm_up
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self.recover()
        self._thread = threading.Thread(target=self._loop, name="axiswatch-jobs", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 30.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    def wake(self) -> None:
        """Look for new work now (called after an upload commits)."""
        self._wake.set()

    def recover(self) -> int:
        """Queue again what a crash left ``processing``; return how many."""
        with self.db.write() as session:
            result = session.execute(
                update(Job)
                .where(Job.status == JobStatus.PROCESSING)
                .values(status=JobStatus.QUEUED, message="re-queued after a restart")
            )
            return int(result.rowcount or 0)  # type: ignore[attr-defined]

    def run_pending(self) -> int:
        """Run queued jobs until none is left (the thread's loop body; tests call it)."""
        ran = 0
        while not self._stop.is_set() and (ctx := self._claim()) is not None:
            self._run(ctx)
            ran += 1
        return ran

    def _loop(self) -> None:
        if self.warm_up is not None:
            started = time.monotonic()
            try:
                self.warm_up()  # compile (or load the cache of) the jitted kernels once
                log.info("JIT warm-up took %.1f s", time.monotonic() - started)
            except Exception:
                log.exception("JIT warm-up failed; kernels compile on first use")
        while not self._stop.is_set():
            try:
                self.run_pending()
            except Exception:  # the runner must survive a database hiccup
                log.exception("job runner loop failed; retrying")
            self._wake.wait(self.poll_s)
            self._wake.clear()

    def _claim(self) -> JobContext | None:
        return claim(self.db)

    def run_claimed(self, ctx: JobContext) -> None:
        """Run a job claimed elsewhere (a queue worker) and record its outcome."""
        self._run(ctx)

    def _run(self, ctx: JobContext) -> None:
        handler = self.handlers.get(ctx.kind)
        started = time.monotonic()
        error: str | None = None
        try:
            if handler is None:
                raise ValueError(f"no handler for job kind {ctx.kind!r}")
            handler(ctx)
        except EXPECTED_ERRORS as exc:
            error = str(exc)
        except Exception as exc:
            log.error("job %d (%s) crashed:\n%s", ctx.job_id, ctx.kind, traceback.format_exc())
            error = f"{type(exc).__name__}: {exc}"
        self._finish(ctx, error)
        metrics.observe_job(ctx.kind, time.monotonic() - started, ok=error is None)
        log.info(
            "job %d %s for upload %d %s in %.2f s",
            ctx.job_id,
            ctx.kind,
            ctx.upload_id,
            "failed" if error else "done",
            time.monotonic() - started,
        )

    def _finish(self, ctx: JobContext, error: str | None) -> None:
        with self.db.write() as session:
            job = session.get_one(Job, ctx.job_id)
            job.status = JobStatus.FAILED if error else JobStatus.DONE
            job.error = error
            job.finished_at = utcnow()
            if not error:
                job.progress = 1.0
                job.message = "done"
            upload = session.get_one(Upload, ctx.upload_id)
            jobs = session.execute(
                select(Job.kind, Job.status).where(Job.upload_id == ctx.upload_id)
            ).all()
            # A calibration that the trace cannot support is the calibration's failure (its
            # job says why and which move to record), not the upload's: its data stay good.
            states = [
                st for kind, st in jobs if not (kind in OWN_FAILURE and st == JobStatus.FAILED)
            ]
            upload.status = _upload_status(states)
            if not (error and ctx.kind in OWN_FAILURE):
                upload.error = error


def claim(db: Database, job_id: int | None = None, worker: str | None = None) -> JobContext | None:
    """Mark a queued job processing and return its context: job ``job_id`` if it is still
    queued, else the oldest queued job; ``None`` when there is none.

    The one claim of a job, for the in-process runner and for queue workers (who call it
    while holding the job's lock). SKIP LOCKED: several claimants on PostgreSQL never wait
    on, or take, the same row (SQLite ignores it; BEGIN IMMEDIATE serialises writers).
    """
    with db.write() as session:
        query = select(Job).where(Job.status == JobStatus.QUEUED)
        query = query.where(Job.id == job_id) if job_id is not None else query.order_by(Job.id)
        job = session.scalar(query.limit(1).with_for_update(skip_locked=True))
        if job is None:
            return None
        job.status = JobStatus.PROCESSING
        job.attempts += 1
        job.started_at = utcnow()
        job.progress = 0.0
        job.error = None
        if worker is not None:
            job.message = f"running on {worker}"
        session.get_one(Upload, job.upload_id).status = UploadStatus.PROCESSING
        return JobContext(db, job.id, job.upload_id, job.kind)


OWN_FAILURE = (JobKind.CALIBRATE,)
"""Job kinds whose failure leaves the upload's status alone (shown on the job only)."""


def _upload_status(job_states: list[str]) -> UploadStatus:
    """The upload's status from its jobs': the first of failed, processing, queued, else done."""
    for state in (JobStatus.FAILED, JobStatus.PROCESSING, JobStatus.QUEUED):
        if state in job_states:
            return UploadStatus(state.value)
    return UploadStatus.DONE


def enqueue(
    session: Session, upload_id: int, kind: JobKind, args: dict[str, Any] | None = None
) -> Job:
    """Add a queued job of ``kind`` for an upload inside the caller's transaction (the
    runner or a queue worker takes it once that commits)."""
    job = Job(upload_id=upload_id, kind=kind, args=dict(args or {}))
    session.add(job)
    return job


def pending(session: Session, upload_id: int, kind: JobKind) -> bool:
    """Whether the upload has a job of ``kind`` still queued or running."""
    found = session.scalar(
        select(Job.id).where(
            Job.upload_id == upload_id, Job.kind == kind, Job.status.in_(UNFINISHED_JOB)
        )
    )
    return found is not None


def requeue(
    session: Session,
    upload_id: int,
    message: str,
    *,
    status: JobStatus | None = None,
    kinds: Sequence[str] | None = None,
) -> int:
    """Queue an upload's jobs again (those in ``status`` and of ``kinds``, each when given)
    inside the caller's transaction; the upload is queued when any was. Returns how many."""
    query = update(Job).where(Job.upload_id == upload_id)
    if status is not None:
        query = query.where(Job.status == status)
    if kinds is not None:
        query = query.where(Job.kind.in_(kinds))
    values = {"status": JobStatus.QUEUED, "error": None, "progress": 0.0, "message": message}
    count = int(session.execute(query.values(**values)).rowcount or 0)  # type: ignore[attr-defined]
    if count:
        session.execute(
            update(Upload)
            .where(Upload.id == upload_id)
            .values(status=UploadStatus.QUEUED, error=None)
        )
    return count


def retry(db: Database, upload_id: int) -> int:
    """Queue the failed jobs of an upload again; return how many."""
    with db.write() as session:
        return requeue(session, upload_id, "retry requested", status=JobStatus.FAILED)
