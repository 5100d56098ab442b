"""The app side of queue mode: send a message for every queued job row, after its commit.

It stands in for the in-process :class:`~backend.jobs.runner.JobRunner` (same ``start``,
``stop``, ``wake``): routes call ``wake()`` after the upload's transaction commits, and this
thread reads the queued rows and sends one message per queued episode of a job (its id and
attempt count), so nothing is sent for a row that might still roll back. A periodic sweep
re-queues jobs of lost workers and sends again what waited longer than ``redispatch_s``
(a broker restarted without persistence loses messages; the rows are still there).
"""

from __future__ import annotations

import logging
import threading
import time

import dramatiq
from sqlalchemy import select

from backend.db import Database
from backend.models import Job
from backend.queue import broker as broker_mod
from backend.queue.leases import reap, require_postgres
from backend.states import JobStatus

log = logging.getLogger(__name__)


def _sent_from_the_app(job_id: int) -> None:  # pragma: no cover - runs only in workers
    raise RuntimeError("the app only sends axiswatch_process_job; workers run it")


class QueueDispatcher:
    """Sends queued jobs to the broker; re-queues jobs whose worker was lost."""

    def __init__(
        self,
        db: Database,
        broker: dramatiq.Broker,
        *,
        poll_s: float = 2.0,
        redispatch_s: float = 300.0,
    ) -> None:
        self.db = db
        self.broker = broker
        self.actor = broker_mod.make_actor(broker, _sent_from_the_app)
        self.poll_s = poll_s
        self.redispatch_s = redispatch_s
        self._sent: dict[tuple[int, int], float] = {}
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        require_postgres(self.db)
        self._thread = threading.Thread(target=self._loop, name="axiswatch-dispatch", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self.broker.close()

    def wake(self) -> None:
        """Send what is queued now (called after an upload commits)."""
        self._wake.set()

    def check(self) -> None:
        """Raise unless the broker answers (readiness)."""
        broker_mod.ping(self.broker)

    def dispatch_pending(self) -> int:
        """Send a message for each queued job not sent yet in this episode; return how many."""
        with self.db.read() as session:
            rows = session.execute(
                select(Job.id, Job.attempts).where(Job.status == JobStatus.QUEUED).order_by(Job.id)
            ).all()
        now = time.monotonic()
        queued = {(int(job_id), int(attempts)) for job_id, attempts in rows}
        sent = 0
        for key in sorted(queued):
            last = self._sent.get(key)
            if last is not None and now - last < self.redispatch_s:
                continue
            self.actor.send(key[0])
            self._sent[key] = now
            sent += 1
        for key in [k for k in self._sent if k not in queued]:
            del self._sent[key]  # claimed (or finished): its episode is over
        return sent

    def _loop(self) -> None:
        next_sweep = 0.0
        while not self._stop.is_set():
            try:
                if time.monotonic() >= next_sweep:
                    reap(self.db)
                    next_sweep = time.monotonic() + self.poll_s
                self.dispatch_pending()
            except Exception:  # a broker or database hiccup: try again on the next round
                log.exception("queue dispatch failed; retrying")
            self._wake.wait(self.poll_s)
            self._wake.clear()
