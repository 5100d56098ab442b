"""Scale-out: the ingest load through PostgreSQL + Redis with 1, 2 and 4 worker processes.

Run: ``.venv/bin/python benchmarks/scale_out.py [--uploads 24] [--workers 1 2 4]``
(needs PostgreSQL and Redis on 127.0.0.1, as the tests do).

For each worker count, on a fresh PostgreSQL database and Redis namespace: start
``axiswatch serve`` in queue mode (loopback, demo machine), start the workers and wait until
each has warmed its kernels, then upload ``--uploads`` SINUMERIK traces (simulated by
``backend.demo_traces``, each unique, so each one's compare job is real work) from four
concurrent uploaders with an engineer session, and wait for every job to finish.

- ``jobs_per_s_N``: jobs finished / (last job's finish - first upload sent), N workers;
- ``p99_job_latency_s``: 99th percentile of upload-commit-to-job-done (``jobs.created_at`` to
  ``jobs.finished_at``) in the run with the most workers; the DETAIL line has every run's
  p50/p99 latency and the median run time of one job.

Prints ``RESULT jobs_per_s_1=<x> jobs_per_s_2=<x> jobs_per_s_4=<x> p99_job_latency_s=<s>``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import redis
from sqlalchemy import Engine, create_engine, text

from backend.demo_traces import simulated_trace_xml
from tests.conftest import REPO, postgres_database, start_server

REDIS_URL = os.environ.get("AXISWATCH_TEST_REDIS", "redis://127.0.0.1:6379/0")


def p(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))]


def start_workers(
    n: int, env: dict[str, str], log_dir: Path
) -> list[tuple[subprocess.Popen[bytes], Path]]:
    workers = []
    for i in range(n):
        log_path = log_dir / f"worker-{i}.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "backend.cli", "worker", "--name", f"bench-{i}"],
                cwd=REPO,
                env={**os.environ, **env},
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        workers.append((proc, log_path))
    deadline = time.monotonic() + 180
    while not all("ready" in path.read_text(errors="replace") for _, path in workers):
        if time.monotonic() > deadline or any(proc.poll() is not None for proc, _ in workers):
            raise RuntimeError("workers did not start: " + workers[0][1].read_text())
        time.sleep(0.2)
    return workers


def one_run(n_workers: int, traces: list[bytes], uploads: int, live: int) -> dict[str, float]:
    namespace = f"axiswatch-bench-{uuid.uuid4().hex[:10]}"
    with postgres_database() as url, tempfile.TemporaryDirectory() as tmp:
        env = {
            "AXISWATCH_DATABASE_URL": url,
            "AXISWATCH_QUEUE_URL": REDIS_URL,
            "AXISWATCH_QUEUE_NAMESPACE": namespace,
            "AXISWATCH_VIEWER_ENABLED": "false",
            "AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000",
        }
        server = start_server(Path(tmp) / "data", env=env)
        engine = create_engine(url)
        workers: list[tuple[subprocess.Popen[bytes], Path]] = []
        try:
            client = server.client("engineer", timeout=300)

            def send(i: int, prefix: str) -> None:
                content = traces[i % len(traces)] + b"\n" * (i + 1)  # unique, still valid
                r = client.post(
                    "/api/v1/uploads",
                    data={"machine": "GEISS", "axis": "Y1"},
                    files={"file": (f"{prefix}{i}.xml", content)},
                )
                r.raise_for_status()

            # Phase 1, throughput: a backlog of uploads, then N workers drain it (the app
            # parses each upload as it arrives, ~2x a compare job's time: measured apart).
            with ThreadPoolExecutor(4) as pool:
                list(pool.map(lambda i: send(i, "bench_"), range(uploads)))
            workers = start_workers(n_workers, env, Path(tmp))
            _wait_done(engine, timeout_s=1800)
            drained = _rows(engine, "bench_")
            first = min(r[3] for r in drained).timestamp()
            last = max(r[4] for r in drained).timestamp()
            # Phase 2, latency: uploads arriving while the workers run (commit to done).
            with ThreadPoolExecutor(4) as pool:
                list(pool.map(lambda i: send(uploads + i, "live_"), range(live)))
            _wait_done(engine, timeout_s=1800)
            lived = _rows(engine, "live_")
            latency = [(r[4] - r[2]).total_seconds() for r in lived]
            run_s = [(r[4] - r[3]).total_seconds() for r in drained + lived]
            return {
                "jobs": len(drained),
                "jobs_per_s": len(drained) / (last - first),
                "p50_latency_s": p(latency, 50),
                "p99_latency_s": p(latency, 99),
                "run_s": statistics.median(run_s),
                "retries": sum(r[5] - 1 for r in drained + lived),
            }
        finally:
            for proc, _ in workers:
                proc.terminate()
            for proc, _ in workers:
                proc.wait(60)
            server.stop()
            engine.dispose()
            client_redis = redis.Redis.from_url(REDIS_URL)
            for key in client_redis.scan_iter(f"{namespace}*"):
                client_redis.delete(key)
            client_redis.close()


def _rows(engine: Engine, prefix: str) -> list:  # type: ignore[type-arg]
    with engine.connect() as conn:
        rows = conn.execute(
            text(
                "SELECT j.id, j.status, j.created_at, j.started_at, j.finished_at, j.attempts "
                "FROM jobs j JOIN uploads u ON u.id = j.upload_id "
                "WHERE u.original_filename LIKE :prefix"
            ),
            {"prefix": prefix + "%"},
        ).all()
    failed = [r for r in rows if r[1] != "done"]
    if failed or not rows:
        raise RuntimeError(f"{len(failed)} of {len(rows)} job(s) not done: {failed[:3]}")
    return list(rows)


def _wait_done(engine: Engine, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with engine.connect() as conn:
            pending = conn.execute(
                text("SELECT count(*) FROM jobs WHERE status IN ('queued', 'processing')")
            ).scalar_one()
        if not pending:
            return
        time.sleep(0.1)
    raise RuntimeError(f"jobs still pending after {timeout_s} s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--uploads", type=int, default=24, help="trace uploads per run")
    ap.add_argument("--live", type=int, default=12, help="uploads of the latency phase")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--trace-s", type=float, default=8.0, help="simulated trace length, s")
    args = ap.parse_args()
    print(f"simulating {min(args.uploads, 4)} trace(s) of {args.trace_s} s ...", flush=True)
    traces = [
        simulated_trace_xml("Y1", duration_s=args.trace_s, seed=s)
        for s in range(min(args.uploads, 4))
    ]
    results = {}
    for n in args.workers:
        results[n] = one_run(n, traces, args.uploads, args.live)
        r = results[n]
        print(
            f"workers={n}: {r['jobs']} jobs, {r['jobs_per_s']:.2f} jobs/s, latency p50 "
            f"{r['p50_latency_s']:.1f} s p99 {r['p99_latency_s']:.1f} s, "
            f"one job {r['run_s']:.2f} s, retries {r['retries']}",
            flush=True,
        )
    most = max(args.workers)
    print(
        "RESULT "
        + " ".join(f"jobs_per_s_{n}={results[n]['jobs_per_s']:.2f}" for n in args.workers)
        + f" p99_job_latency_s={results[most]['p99_latency_s']:.2f}"
    )
    print(
        "DETAIL "
        + " ".join(
            f"w{n}:p50={r['p50_latency_s']:.1f}s,p99={r['p99_latency_s']:.1f}s,job={r['run_s']:.2f}s"
            for n, r in results.items()
        )
        + f" cpus={os.cpu_count()}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
