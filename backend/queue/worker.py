"""A queue worker process: runs ``axiswatch_process_job`` messages from the broker.

Each message names a job row; the worker takes the row's advisory lock, claims the row if it
is still queued, runs the handler (the same code as the in-process runner) and records the
outcome. Every few seconds it also re-queues (and re-sends) jobs whose worker was lost, so
recovery does not depend on the app being up.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import time
from dataclasses import dataclass
from types import FrameType

import dramatiq
from sqlalchemy import select

from backend.db import Database
from backend.jobs.runner import JobRunner
from backend.models import Job
from backend.queue import broker as broker_mod
from backend.queue.leases import claim, job_lock, reap, require_postgres
from backend.settings import Settings
from backend.states import JobStatus

log = logging.getLogger(__name__)

REAP_INTERVAL_S = 5.0
LOCK_TRIES = 20
LOCK_RETRY_S = 0.1


@dataclass
class _State:
    db: Database
    runner: JobRunner
    name: str


_state: _State | None = None


def process_job(job_id: int) -> None:
    """The actor: run job ``job_id`` unless another worker has it or it is no longer queued."""
    if _state is None:
        raise RuntimeError("process_job runs only inside axiswatch worker")
    # A busy lock on a *queued* row is a reaper's momentary check, not an owner: try again
    # shortly rather than drop the message (the dispatcher would re-send it only minutes later).
    for _ in range(LOCK_TRIES):
        with job_lock(_state.db, job_id) as locked:
            if locked:
                ctx = claim(_state.db, job_id, _state.name)
                if ctx is None:
                    log.info("job %d is no longer queued; skipped (duplicate message)", job_id)
                else:
                    _state.runner.run_claimed(ctx)
                return
        if not _is_queued(_state.db, job_id):
            log.info("job %d is held by another worker; skipped", job_id)
            return
        time.sleep(LOCK_RETRY_S)
    log.warning("job %d stayed locked while queued; left for the dispatcher to re-send", job_id)


def _is_queued(db: Database, job_id: int) -> bool:
    with db.read() as session:
        return session.scalar(select(Job.status).where(Job.id == job_id)) == JobStatus.QUEUED


def run(settings: Settings, *, threads: int = 1, name: str | None = None) -> int:
    """Run a worker until SIGTERM/SIGINT; return the exit status."""
    global _state
    if not settings.queue_url:
        raise ValueError("axiswatch worker needs AXISWATCH_QUEUE_URL (redis:// or amqp://)")
    from backend.app import job_handlers, warm_up

    db = Database(settings.resolved_database_url)
    require_postgres(db)
    broker = broker_mod.make_broker(settings.queue_url, settings.queue_namespace)
    worker_name = name or f"{socket.gethostname()}:{os.getpid()}"
    _state = _State(db, JobRunner(db, job_handlers()), worker_name)
    actor = broker_mod.make_actor(broker, process_job)

    stop = threading.Event()

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        log.info("worker %s: signal %d, finishing the job in hand", worker_name, signum)
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)

    from backend.observability.memory import return_freed_memory

    return_freed_memory()  # large AE records' buffers go back to the OS after each job
    warm_up()  # compile (or load the cache of) the jitted kernels before taking work
    worker = dramatiq.Worker(broker, worker_threads=threads, worker_timeout=500)
    # No buffering beyond the threads: a prefetched message would wait behind a long job
    # while another worker idles.
    worker.queue_prefetch = threads
    worker.start()
    log.info("worker %s ready (%d thread(s))", worker_name, threads)
    try:
        while not stop.is_set():
            try:
                for job_id in reap(db):
                    actor.send(job_id)
            except Exception:
                log.exception("worker %s: re-queue sweep failed; retrying", worker_name)
            stop.wait(REAP_INTERVAL_S)
    finally:
        worker.stop(timeout=30_000)
        broker.close()
        db.dispose()
        _state = None
    return 0
