"""Queue mode: the app enqueues after commit, `axiswatch worker` processes run the jobs, and a
worker SIGKILLed mid-job costs a retry, never a lost or doubled result.

Needs PostgreSQL and Redis on 127.0.0.1 (skips without them unless
``AXISWATCH_REQUIRE_POSTGRES=1``). Each run uses its own database and Redis key namespace and
removes both.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, create_engine, text

from backend.demo_traces import simulated_trace_xml
from tests.conftest import REPO, Server, postgres_database, start_server

REDIS_URL = os.environ.get("AXISWATCH_TEST_REDIS", "redis://127.0.0.1:6379/0")


@pytest.fixture(scope="module")
def redis_namespace() -> Iterator[str]:
    redis = pytest.importorskip("redis")
    client = redis.Redis.from_url(REDIS_URL)
    try:
        client.ping()
    except Exception as exc:
        if os.environ.get("AXISWATCH_REQUIRE_POSTGRES") == "1":
            pytest.fail(f"Redis not reachable at {REDIS_URL}: {exc}")
        pytest.skip(f"Redis not reachable at {REDIS_URL} ({type(exc).__name__})")
    namespace = f"axiswatch-test-{uuid.uuid4().hex[:12]}"
    yield namespace
    for key in client.scan_iter(f"{namespace}*"):
        client.delete(key)
    client.close()


@pytest.fixture(scope="module")
def queue_env(redis_namespace: str) -> Iterator[dict[str, str]]:
    with postgres_database() as url:
        yield {
            "AXISWATCH_DATABASE_URL": url,
            "AXISWATCH_QUEUE_URL": REDIS_URL,
            "AXISWATCH_QUEUE_NAMESPACE": redis_namespace,
            "AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000",
        }


@pytest.fixture(scope="module")
def queue_server(tmp_path_factory: pytest.TempPathFactory, queue_env: dict) -> Iterator[Server]:
    srv = start_server(tmp_path_factory.mktemp("queue") / "data", env=queue_env)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def engine(queue_env: dict) -> Iterator[Engine]:
    eng = create_engine(queue_env["AXISWATCH_DATABASE_URL"])
    yield eng
    eng.dispose()


def start_worker(env: dict[str, str], log_path: Path) -> subprocess.Popen[bytes]:
    with log_path.open("ab") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "worker"],
            cwd=REPO,
            env={**os.environ, **env},
            stdout=log,
            stderr=subprocess.STDOUT,
        )


def job_rows(engine: Engine, upload_id: int) -> list[tuple[int, str, str, int]]:
    with engine.connect() as conn:
        return [
            (int(r[0]), str(r[1]), str(r[2]), int(r[3]))
            for r in conn.execute(
                text(
                    "SELECT id, kind, status, attempts FROM jobs WHERE upload_id = :u ORDER BY id"
                ),
                {"u": upload_id},
            )
        ]


def wait_for(predicate, timeout_s: float, what: str, poll_s: float = 0.02):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def upload_trace(server: Server, seed: int, duration_s: float) -> int:
    xml = simulated_trace_xml("Y1", duration_s=duration_s, seed=seed)
    with server.client("engineer") as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "axis": "Y1"},
            files={"file": (f"q{seed}.xml", xml)},
        )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def test_jobs_wait_for_a_worker_then_run_once(
    queue_server: Server, queue_env: dict, engine: Engine, tmp_path: Path
) -> None:
    upload_id = upload_trace(queue_server, seed=11, duration_s=1.0)
    time.sleep(1.5)
    jobs = job_rows(engine, upload_id)
    assert jobs and all(status == "queued" for _, _, status, _ in jobs), jobs  # no runner here
    worker = start_worker(queue_env, tmp_path / "worker.log")
    try:
        wait_for(
            lambda: all(s == "done" for _, _, s, _ in job_rows(engine, upload_id)),
            180,
            "the worker to finish the job",
            poll_s=0.2,
        )
    finally:
        worker.terminate()
        assert worker.wait(60) == 0, (tmp_path / "worker.log").read_text()
    assert [a for *_, a in job_rows(engine, upload_id)] == [1] * len(jobs)


def test_a_worker_killed_mid_job_costs_a_retry_not_a_result(
    queue_server: Server, queue_env: dict, engine: Engine, tmp_path: Path
) -> None:
    log_path = tmp_path / "workers.log"
    first = start_worker(queue_env, log_path)
    second: subprocess.Popen[bytes] | None = None
    try:
        # A long trace, so the job is still running when it is killed.
        upload_id = upload_trace(queue_server, seed=12, duration_s=8.0)
        wait_for(
            lambda: any(s == "processing" for _, _, s, _ in job_rows(engine, upload_id)),
            180,
            "the first worker to claim the job",
        )
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        (_, _, status, attempts) = job_rows(engine, upload_id)[0]
        assert (status, attempts) == ("processing", 1), "the job finished before the kill"

        second = start_worker(queue_env, log_path)
        wait_for(
            lambda: job_rows(engine, upload_id)[0][2] == "done",
            240,
            "the second worker to finish the re-queued job",
            poll_s=0.2,
        )
        (_, _, status, attempts) = job_rows(engine, upload_id)[0]
        assert (status, attempts) == ("done", 2)
        with engine.connect() as conn:
            results = conn.execute(
                text("SELECT kind, count(*) FROM results WHERE upload_id = :u GROUP BY kind"),
                {"u": upload_id},
            ).all()
            upload_status = conn.execute(
                text("SELECT status FROM uploads WHERE id = :u"), {"u": upload_id}
            ).scalar_one()
        assert results and all(n == 1 for _, n in results), results
        assert upload_status == "done"
        assert "worker was lost" in queue_server.log() or "re-queued" in log_path.read_text()
    finally:
        for proc in (first, second):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(60)


def test_readiness_checks_database_and_queue(queue_server: Server) -> None:
    import httpx

    body = httpx.get(queue_server.url + "/api/v1/health/ready", timeout=10).json()
    assert body["database"] == "ok" and body["queue"] == "ok", body


def test_queue_mode_refuses_sqlite(tmp_path: Path) -> None:
    from backend.settings import get_settings

    with pytest.raises(ValueError, match="needs AXISWATCH_DATABASE_URL on PostgreSQL"):
        get_settings(data_dir=tmp_path, queue_url="redis://127.0.0.1:6379/0")


def test_unknown_queue_scheme_is_refused() -> None:
    from backend.queue.broker import make_broker

    with pytest.raises(ValueError, match=r"redis://\.\.\. or amqp://"):
        make_broker("kafka://127.0.0.1:9092")


def test_worker_without_a_queue_url_exits_2(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli", "worker"],
        cwd=REPO,
        env={k: v for k, v in os.environ.items() if not k.startswith("AXISWATCH_")},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert "AXISWATCH_QUEUE_URL" in result.stderr


def test_rabbitmq_url_builds_a_broker_that_answers() -> None:
    """amqp:// works too (RabbitMQ on 127.0.0.1 here); only a connection, no queue declared."""
    from backend.queue.broker import make_broker, ping

    broker = make_broker(
        os.environ.get("AXISWATCH_TEST_AMQP", "amqp://guest:guest@127.0.0.1:5672/")
    )
    try:
        ping(broker)
    except Exception as exc:  # optional: CI requires PostgreSQL and Redis, not RabbitMQ
        pytest.skip(f"RabbitMQ not reachable ({type(exc).__name__})")
    finally:
        broker.close()
