"""Prometheus metrics (text format at ``GET /metrics``).

Counted where they happen: request latency by route template, request bytes of uploads, job
durations in the process that runs the job (the app with the in-process runner; each
``axiswatch worker --metrics-port`` otherwise). Read from the database at scrape time, so
every app replica reports the same plant-wide values: jobs by status (the queue depth) and
alarms raised by severity.
"""

from __future__ import annotations

from collections.abc import Iterator

# The metrics below live in the default registry (which also carries the process and
# platform collectors); /metrics renders it together with a per-app database collector.
from prometheus_client import REGISTRY, CollectorRegistry, Counter, Histogram
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.registry import Collector
from sqlalchemy import func, select

from backend.db import Database
from backend.models import Alarm, Job, Upload
from backend.states import JobStatus

REQUEST_SECONDS = Histogram(
    "axiswatch_http_request_duration_seconds",
    "HTTP request latency by route template",
    ["method", "route"],
    buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0),
)
REQUESTS = Counter(
    "axiswatch_http_requests",
    "HTTP requests by route template and status",
    ["method", "route", "status"],
)
UPLOAD_BYTES = Counter(
    "axiswatch_upload_request_bytes", "Request body bytes received by the upload routes"
)
JOB_SECONDS = Histogram(
    "axiswatch_job_duration_seconds",
    "Job run time in this process, by kind and outcome",
    ["kind", "outcome"],
    buckets=(0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 900.0, 3600.0),
)

JOB_STATES = tuple(JobStatus)


def observe_job(kind: str, seconds: float, *, ok: bool) -> None:
    outcome = JobStatus.DONE if ok else JobStatus.FAILED
    JOB_SECONDS.labels(kind=kind, outcome=outcome).observe(seconds)


class DatabaseCollector(Collector):
    """Plant-wide values read from the database at each scrape."""

    def __init__(self, db: Database, broker_depth: object = None) -> None:
        self.db = db
        self.broker_depth = broker_depth  # a callable returning int | None, or None

    def collect(self) -> Iterator[GaugeMetricFamily | CounterMetricFamily]:
        jobs = GaugeMetricFamily("axiswatch_jobs", "Job rows by status", labels=["status"])
        alarms = CounterMetricFamily(
            "axiswatch_alarms_raised",
            "Alarms raised (rows in the alarms table)",
            labels=["severity"],
        )
        stored = GaugeMetricFamily("axiswatch_upload_stored_bytes", "Bytes of stored uploads")
        with self.db.read() as session:
            counts = dict(
                session.execute(select(Job.status, func.count()).group_by(Job.status)).all()
            )
            for status in JOB_STATES:
                jobs.add_metric([status], float(counts.get(status, 0)))
            for severity, n in session.execute(
                select(Alarm.severity, func.count()).group_by(Alarm.severity)
            ).all():
                alarms.add_metric([str(severity)], float(n))
            stored.add_metric(
                [],
                float(session.scalar(select(func.coalesce(func.sum(Upload.size_bytes), 0))) or 0),
            )
        yield jobs
        yield alarms
        yield stored
        if callable(self.broker_depth):
            depth = self.broker_depth()
            if depth is not None:
                broker = GaugeMetricFamily(
                    "axiswatch_queue_messages", "Messages waiting in the broker queue"
                )
                broker.add_metric([], float(depth))
                yield broker


def app_registry(db: Database, broker_depth: object = None) -> CollectorRegistry:
    """The registry ``/metrics`` renders: the process's metrics plus this app's database."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(_Forward(REGISTRY))
    registry.register(DatabaseCollector(db, broker_depth))
    return registry


class _Forward(Collector):
    """Expose another registry's metrics through this one."""

    def __init__(self, source: CollectorRegistry) -> None:
        self.source = source

    def collect(self) -> Iterator[object]:  # type: ignore[override]
        yield from self.source.collect()
