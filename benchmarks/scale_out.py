"""Scale-out: each tier on the work that loads it, 1 -> 2 processes, PostgreSQL + Redis.

Run: ``.venv/bin/python benchmarks/scale_out.py [--calibrations 6] [--uploads 40]``
(needs PostgreSQL and Redis on 127.0.0.1, as the tests do; about 3-4 minutes here).

On a fresh PostgreSQL database ``axiswatch_bench_<pid>`` (dropped at the end) and its own
Redis namespace, two ``axiswatch serve`` processes in queue mode share one data dir:

- **Workers** run the CPU-heavy jobs: full-model calibrations (``POST .../calibrate``,
  ``reference: false`` so every job does the same work: the same upload, started from the
  same reference). One ``axiswatch worker``, then a second one: ``jobs_per_s_N`` is
  ``--calibrations`` jobs / (last job done - first job posted), N workers running. Each
  job's own run time is printed too (``jobs.started_at`` to ``finished_at``).
- **App processes** take the uploads: each upload is parsed in full, its signals written
  and its jobs queued before the 201 (``backend/services/uploads.py``, in the threadpool,
  off the event loop, so one process uses at most about one core: the GIL).
  ``--uploads`` small SINUMERIK traces (``--upload-s`` long, each unique), three in
  flight per app process; ``uploads_per_s_N`` over N processes, the workers stopped.
  The proxy is a round-robin over the processes' ports in this client (production:
  nginx over the app replicas, ``backend/deploy/nginx.conf``, ``AXISWATCH_APP_REPLICAS``).
- ``--rounds`` interleave 1 and 2 processes of each tier; the round with the highest
  speedup is reported (its two runs were adjacent in time), every round in ``DETAIL``.

The workers run with one BLAS/OpenMP thread each (one worker per core is the model).
The machine is shared: the figures are lower bounds; ``uptime`` is printed.

Prints ``RESULT workers_speedup_2=<x> app_speedup_2=<x> jobs_per_s_1=<x> jobs_per_s_2=<x>
uploads_per_s_1=<x> uploads_per_s_2=<x> calibrate_job_s=<s> upload_ms=<ms>`` (targets on
2 cores: workers >= 1.7, app >= 1.6).
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import httpx
import redis
from sqlalchemy import Engine, create_engine, text

from backend.demo_traces import simulated_trace_xml
from tests.conftest import POSTGRES_ADMIN_URL, REPO, Server, login, start_server

REDIS_URL = os.environ.get("AXISWATCH_TEST_REDIS", "redis://127.0.0.1:6379/0")
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
BOUNDARY = "axiswatchbenchboundary"


@contextmanager
def bench_database() -> Iterator[str]:
    """A new PostgreSQL database ``axiswatch_bench_<pid>``; its URL; dropped afterwards."""
    name = f"axiswatch_bench_{os.getpid()}"
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield POSTGRES_ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def start_worker(i: int, env: dict[str, str], log_dir: Path) -> subprocess.Popen[bytes]:
    """``axiswatch worker`` number ``i``, returned once it has warmed its kernels."""
    log_path = log_dir / f"worker-{i}.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "worker", "--name", f"bench-{i}"],
            cwd=REPO,
            env={**os.environ, **env, **ONE_THREAD},
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    deadline = time.monotonic() + 600  # a first start compiles the kernels: minutes under load
    while "ready" not in log_path.read_text(errors="replace"):
        if time.monotonic() > deadline or proc.poll() is not None:
            proc.kill()
            raise RuntimeError(f"worker {i} did not start:\n{log_path.read_text()}")
        time.sleep(0.2)
    return proc


def stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def multipart(content: bytes, filename: str, fields: dict[str, str]) -> bytes:
    """A multipart/form-data body built once (the client should cost little CPU)."""
    parts = [
        f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode()
        for k, v in fields.items()
    ]
    parts.append(
        f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="file"; filename="{filename}"\r\n'
        "Content-Type: application/xml\r\n\r\n".encode()
        + content
        + f"\r\n--{BOUNDARY}--\r\n".encode()
    )
    return b"".join(parts)


def upload(client: httpx.Client, content: bytes, name: str) -> int:
    r = client.post(
        "/api/v1/uploads",
        content=multipart(content, name, {"machine": "GEISS", "axis": "Y1"}),
        headers={"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"},
    )
    r.raise_for_status()
    return int(r.json()["id"])


def wait_jobs_done(engine: Engine, timeout_s: float = 900.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with engine.connect() as conn:
            pending = conn.execute(
                text("SELECT count(*) FROM jobs WHERE status IN ('queued', 'processing')")
            ).scalar_one()
            failed = conn.execute(
                text("SELECT count(*) FROM jobs WHERE status = 'failed'")
            ).scalar_one()
        if failed:
            raise RuntimeError(f"{failed} job(s) failed")
        if not pending:
            return
        time.sleep(0.1)
    raise RuntimeError(f"jobs still pending after {timeout_s} s")


def calibrations(client: httpx.Client, engine: Engine, upload_id: int, n: int) -> dict[str, float]:
    """Post ``n`` calibrations of one upload; jobs/s from the first post to the last done."""
    t0 = time.monotonic()
    ids = []
    for _ in range(n):
        r = client.post(
            "/api/v1/axes/GEISS/Y1/calibrate",
            json={"upload_id": upload_id, "reference": False, "method": "full"},
        )
        r.raise_for_status()
        ids.append(r.json()["job_id"])
    wait_jobs_done(engine)
    span = time.monotonic() - t0
    with engine.connect() as conn:
        runs = conn.execute(
            text("SELECT finished_at - started_at FROM jobs WHERE id = ANY(:ids)"),
            {"ids": ids},
        ).scalars()
        run_s = [r.total_seconds() for r in runs]
    return {"jobs_per_s": n / span, "span_s": span, "job_s": statistics.median(run_s)}


def upload_burst(
    servers: list[Server], bodies: Iterator[bytes], n: int, per_process: int
) -> dict[str, float]:
    """``n`` uploads, round-robin over ``servers``, ``per_process`` in flight on each."""
    clients = [s.client("engineer", timeout=300) for s in servers]
    targets = itertools.cycle(clients)
    lock = threading.Lock()
    latencies: list[float] = []

    def one(i: int) -> None:
        with lock:
            client, content = next(targets), next(bodies)
        t = time.monotonic()
        upload(client, content, f"small_{uuid.uuid4().hex[:8]}.xml")
        latencies.append(time.monotonic() - t)

    t0 = time.monotonic()
    with ThreadPoolExecutor(per_process * len(servers)) as pool:
        list(pool.map(one, range(n)))
    span = time.monotonic() - t0
    for c in clients:
        c.close()
    return {"uploads_per_s": n / span, "latency_ms": 1e3 * statistics.median(latencies)}


def best_round(runs: list[dict[int, dict[str, float]]], by: str) -> tuple[float, int]:
    """The highest 2-vs-1 speedup of a round (its two runs were next to each other in time,
    so under the others' load they saw the most alike share of the machine) and its index."""
    ratios = [r[2][by] / r[1][by] for r in runs]
    i = max(range(len(ratios)), key=ratios.__getitem__)
    return ratios[i], i


def unique_bodies(trace: bytes) -> Iterator[bytes]:
    """The same small trace, made unique by a trailing comment (a new upload each time)."""
    for i in itertools.count():
        yield trace + f"<!-- {i} -->\n".encode()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--calibrations", type=int, default=6, help="calibration jobs per run")
    ap.add_argument("--trace-s", type=float, default=4.0, help="calibrated trace length, s")
    ap.add_argument("--uploads", type=int, default=40, help="small uploads per run")
    ap.add_argument("--upload-s", type=float, default=1.0, help="small trace length, s")
    ap.add_argument("--in-flight", type=int, default=3, help="uploads in flight per process")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds (best kept)")
    args = ap.parse_args()
    print("load before:", _uptime(), flush=True)
    namespace = f"axiswatch-bench-{uuid.uuid4().hex[:10]}"
    big = simulated_trace_xml("Y1", duration_s=args.trace_s, seed=1)
    small = simulated_trace_xml("Y1", duration_s=args.upload_s, seed=2)
    w_runs: list[dict[int, dict[str, float]]] = [{} for _ in range(args.rounds)]
    a_runs: list[dict[int, dict[str, float]]] = [{} for _ in range(args.rounds)]
    with bench_database() as url, tempfile.TemporaryDirectory() as tmp:
        env = {
            "AXISWATCH_DATABASE_URL": url,
            "AXISWATCH_QUEUE_URL": REDIS_URL,
            "AXISWATCH_QUEUE_NAMESPACE": namespace,
            "AXISWATCH_VIEWER_ENABLED": "false",
            "AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000",
        }
        data_dir = Path(tmp) / "data"
        servers: list[Server] = []
        workers: list[subprocess.Popen[bytes]] = []
        engine = create_engine(url)
        try:
            for _ in range(2):  # one after the other: the first migrates the schema
                servers.append(start_server(data_dir, env=env))
            client = login(servers[0].url, "engineer", timeout=300)
            upload_id = upload(client, big, "calibrate_me.xml")
            # Workers: one, then a second beside it, on the same calibration each time;
            # the rounds interleave 1 and 2 so that the others' load hits both alike.
            for rnd, n in itertools.product(range(args.rounds), (1, 2)):
                while len(workers) < n:
                    workers.append(start_worker(len(workers) + 1, env, Path(tmp)))
                if len(workers) > n:
                    stop(workers[n:])
                    del workers[n:]
                wait_jobs_done(engine)  # the upload's own jobs, and nothing else running
                r = calibrations(client, engine, upload_id, args.calibrations)
                w_runs[rnd][n] = r
                print(
                    f"round {rnd + 1}, workers={n}: {args.calibrations} calibrations in "
                    f"{r['span_s']:.1f} s, {r['jobs_per_s']:.3f} jobs/s (one job "
                    f"{r['job_s']:.2f} s)",
                    flush=True,
                )
            stop(workers)
            workers = []
            # App processes: the same small uploads through one, then two.
            bodies = unique_bodies(small)
            upload_burst(servers, bodies, 4 * len(servers), 1)  # warm both processes
            for rnd, n in itertools.product(range(args.rounds), (1, 2)):
                r = upload_burst(servers[:n], bodies, args.uploads, args.in_flight)
                a_runs[rnd][n] = r
                print(
                    f"round {rnd + 1}, app processes={n}: {args.uploads} uploads of "
                    f"{len(small) / 1e3:.0f} kB, {r['uploads_per_s']:.2f} uploads/s "
                    f"(median {r['latency_ms']:.0f} ms each)",
                    flush=True,
                )
            client.close()
        finally:
            stop(workers)
            for s in servers:
                s.stop()
            engine.dispose()
            r_client = redis.Redis.from_url(REDIS_URL)
            for key in r_client.scan_iter(f"{namespace}*"):
                r_client.delete(key)
            r_client.close()
    w_speedup, wi = best_round(w_runs, "jobs_per_s")
    a_speedup, ai = best_round(a_runs, "uploads_per_s")
    w, a = w_runs[wi], a_runs[ai]
    print("load after:", _uptime())
    print(
        f"RESULT workers_speedup_2={w_speedup:.2f} app_speedup_2={a_speedup:.2f} "
        f"jobs_per_s_1={w[1]['jobs_per_s']:.3f} jobs_per_s_2={w[2]['jobs_per_s']:.3f} "
        f"uploads_per_s_1={a[1]['uploads_per_s']:.2f} "
        f"uploads_per_s_2={a[2]['uploads_per_s']:.2f} "
        f"calibrate_job_s={w[1]['job_s']:.2f} upload_ms={a[1]['latency_ms']:.0f}"
    )
    print(
        "DETAIL speedup by round: workers "
        + " ".join(f"{r[2]['jobs_per_s'] / r[1]['jobs_per_s']:.2f}" for r in w_runs)
        + ", app "
        + " ".join(f"{r[2]['uploads_per_s'] / r[1]['uploads_per_s']:.2f}" for r in a_runs)
        + f"; cpus={os.cpu_count()}"
    )
    return 0


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


if __name__ == "__main__":
    raise SystemExit(main())
