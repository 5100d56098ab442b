"""Job ownership on PostgreSQL: claim a row under an advisory lock, re-queue lost ones.

The lock is session-level (``pg_try_advisory_lock``) on a connection the worker keeps for
the whole job: it outlives the claim's transaction and is released by PostgreSQL the moment
that connection ends, whether the worker finished, crashed or was SIGKILLed. Order matters:
the worker takes the lock *before* it commits ``processing`` and drops it *after* it commits
the outcome, so a ``processing`` row whose lock anyone else can take has no live owner.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy import Connection, select, text, update

from backend.db import Database
from backend.jobs import runner
from backend.jobs.runner import JobContext
from backend.models import Job
from backend.states import JobStatus

log = logging.getLogger(__name__)

# First key of the two-int advisory lock: "AW" (other users of advisory locks pick others).
LOCK_NAMESPACE = 0x4157
_TRY_LOCK = text("SELECT pg_try_advisory_lock(:ns, :job_id)")
_UNLOCK = text("SELECT pg_advisory_unlock(:ns, :job_id)")


def require_postgres(db: Database) -> None:
    """Queue mode needs a database every worker host can reach, with advisory locks."""
    if db.engine.dialect.name != "postgresql":
        raise ValueError(
            "AXISWATCH_QUEUE_URL needs AXISWATCH_DATABASE_URL on PostgreSQL "
            f"(workers on other hosts share it); this database is {db.engine.dialect.name}"
        )


@contextmanager
def job_lock(db: Database, job_id: int) -> Iterator[bool]:
    """Hold the job's advisory lock on a dedicated connection; yields whether it was taken."""
    conn = db.engine.connect().execution_options(isolation_level="AUTOCOMMIT")
    params = {"ns": LOCK_NAMESPACE, "job_id": job_id}
    ok = False
    try:
        got = bool(conn.execute(_TRY_LOCK, params).scalar())
        yield got
        if got:
            conn.execute(_UNLOCK, params)
        ok = True
    finally:
        if not ok:
            # Never hand a pooled connection back still holding (or unsure of) the lock.
            conn.invalidate()
        conn.close()


def claim(db: Database, job_id: int, worker: str) -> JobContext | None:
    """Mark job ``job_id`` processing if it is still queued (call while holding its lock)."""
    return runner.claim(db, job_id, worker)


def reap(db: Database) -> list[int]:
    """Queue again every ``processing`` job whose worker is gone; return their ids."""
    with db.read() as session:
        candidates = list(session.scalars(select(Job.id).where(Job.status == JobStatus.PROCESSING)))
    if not candidates:
        return []
    requeued: list[int] = []
    with db.engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        for job_id in candidates:
            if _requeue_if_orphaned(conn, job_id):
                requeued.append(job_id)
    if requeued:
        log.warning("re-queued job(s) %s: their worker was lost", requeued)
    return requeued


def _requeue_if_orphaned(conn: Connection, job_id: int) -> bool:
    params = {"ns": LOCK_NAMESPACE, "job_id": job_id}
    if not conn.execute(_TRY_LOCK, params).scalar():
        return False  # a live worker holds it
    try:
        # Re-checked under the lock: the owner may have finished since the candidates query.
        result = conn.execute(
            update(Job)
            .where(Job.id == job_id, Job.status == JobStatus.PROCESSING)
            .values(status=JobStatus.QUEUED, message="re-queued: its worker was lost")
        )
        return bool(result.rowcount)
    finally:
        conn.execute(_UNLOCK, params)
