"""The job runner on a real SQLite file: claim, progress, failure, retry, crash recovery."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import select

from backend import migrations
from backend.db import Database
from backend.jobs.runner import JobContext, JobRunner, retry
from backend.models import Job, Machine, Upload


@pytest.fixture()
def db(tmp_path: Path) -> Database:
    database = Database(f"sqlite:///{tmp_path / 'jobs.db'}")
    migrations.upgrade(database.engine)
    with database.write() as session:
        machine = Machine(name="M")
        session.add(machine)
        session.flush()
        for i in range(3):
            session.add(
                Upload(
                    machine_id=machine.id,
                    kind="npy",
                    size_bytes=1,
                    sha256=f"{i:064d}",
                    status="queued",
                )
            )
    return database


def add_job(db: Database, upload_id: int, kind: str) -> int:
    with db.write() as session:
        job = Job(upload_id=upload_id, kind=kind)
        session.add(job)
        session.flush()
        return job.id


def state(db: Database, job_id: int) -> tuple[str, str | None, float, int]:
    with db.read() as session:
        job = session.get_one(Job, job_id)
        return job.status, job.error, job.progress, job.attempts


def upload_status(db: Database, upload_id: int) -> tuple[str, str | None]:
    with db.read() as session:
        upload = session.get_one(Upload, upload_id)
        return upload.status, upload.error


def test_jobs_run_in_order_and_report_progress(db: Database) -> None:
    seen: list[tuple[int, str]] = []
    progress_inside: list[float] = []

    def ok(ctx: JobContext) -> None:
        seen.append((ctx.upload_id, ctx.kind))
        ctx.progress(0.5, "half way")
        with ctx.db.read() as session:
            progress_inside.append(session.get_one(Job, ctx.job_id).progress)

    first, second = add_job(db, 1, "ok"), add_job(db, 2, "ok")
    assert JobRunner(db, {"ok": ok}).run_pending() == 2
    assert seen == [(1, "ok"), (2, "ok")]
    assert progress_inside == [0.5, 0.5]
    assert state(db, first) == ("done", None, 1.0, 1)
    assert state(db, second)[0] == "done"
    assert upload_status(db, 1) == ("done", None)


def test_a_failing_job_keeps_its_error_and_can_be_retried(db: Database) -> None:
    calls = {"n": 0}

    def flaky(ctx: JobContext) -> None:
        calls["n"] += 1
        if calls["n"] == 1:
            raise ValueError("the trace has no position setpoint for axis Y1")

    job = add_job(db, 1, "flaky")
    runner = JobRunner(db, {"flaky": flaky})
    runner.run_pending()
    status, error, _, attempts = state(db, job)
    assert (status, attempts) == ("failed", 1)
    assert error == "the trace has no position setpoint for axis Y1"
    assert upload_status(db, 1) == ("failed", error)

    assert retry(db, 1) == 1
    assert upload_status(db, 1)[0] == "queued"
    runner.run_pending()
    assert state(db, job)[:2] == ("done", None)
    assert state(db, job)[3] == 2
    assert upload_status(db, 1) == ("done", None)
    assert retry(db, 1) == 0  # nothing failed any more


def test_an_unexpected_crash_is_reported_with_its_type(db: Database) -> None:
    def crash(ctx: JobContext) -> None:
        raise ZeroDivisionError("division by zero")

    job = add_job(db, 1, "crash")
    JobRunner(db, {"crash": crash}).run_pending()
    assert state(db, job)[:2] == ("failed", "ZeroDivisionError: division by zero")


def test_unknown_job_kind_fails_with_a_message(db: Database) -> None:
    job = add_job(db, 1, "nonesuch")
    JobRunner(db, {}).run_pending()
    assert state(db, job)[:2] == ("failed", "no handler for job kind 'nonesuch'")


def test_jobs_left_processing_by_a_crash_run_again(db: Database) -> None:
    job = add_job(db, 3, "ok")
    with db.write() as session:
        session.get_one(Job, job).status = "processing"  # as a killed process leaves it
    runner = JobRunner(db, {"ok": lambda ctx: None})
    assert runner.recover() == 1
    assert runner.run_pending() == 1
    assert state(db, job)[0] == "done"


def test_background_thread_runs_a_job_when_woken(db: Database) -> None:
    import threading

    done = threading.Event()
    runner = JobRunner(db, {"ok": lambda ctx: done.set()}, poll_s=60)
    runner.start()
    try:
        add_job(db, 2, "ok")
        runner.wake()
        assert done.wait(10), "the woken runner did not run the job"
    finally:
        runner.stop()
    with db.read() as session:
        statuses = session.scalars(select(Job.status)).all()
    assert "queued" not in statuses
