"""Plant capacity: what each kind of work costs here, and what a plant of N machines needs.

Run: ``.venv/bin/python benchmarks/plant_capacity.py [--machines 10 100 1000] [--axes 5]
[--traces-per-axis-day 4] [--trace-s 10] [--calibrations-per-axis-week 1]
[--ae-per-axis-day 4] [--ae-samples 131072] [--peak 3] [--years 1]``
(PostgreSQL on 127.0.0.1, as the tests use; about a minute here).

Measured in this process, through the code paths the server runs, on a fresh PostgreSQL
database ``axiswatch_bench_<pid>`` (dropped at the end) with the demo machine (GEISS):

- **trace upload**: ``services.uploads.store_bytes`` of a simulated SINUMERIK trace of
  ``--trace-s`` (Y1, 2 ms servo signals; ``backend.demo_traces``): full parse, signals
  and file written, jobs queued — the app process's work per upload;
- **comparison**: the ``compare`` job every trace upload queues (full-model replay);
- **calibration**: a full-model ``calibrate`` job on the same trace (``reference: false``);
- **AE capture**: ``store_bytes`` of a TiePie CSV capture of ``--ae-samples`` at 1 MHz
  (``backend.demo_ae``, the format the demo uses) and its ``ae_features`` job;
- **storage**: growth of ``pg_database_size`` per upload of each kind (file bytes, signals,
  features, results, indexes), and the file's size (what crosses the network).

Each cost is the mean CPU time (user + system) of this process and its children (the AE
reader runs in a sandboxed child) over ``--repeats``: on a shared machine CPU time, unlike
wall time, does not grow with the others' load (both are printed, with the load).
PostgreSQL's own CPU is not counted (its server is no child of this process). Then, for
each plant size:

- work per day = machines x axes x (traces, AE captures) per day, calibrations per week / 7;
- processes = ceil(peak x average CPU demand), one core each: ``--peak`` (default 3) is
  the peak-hour load over the day's average (work comes in shifts, and a backlog must
  clear); app processes take the uploads, workers the jobs; at least 1 of each;
- database per year = stored bytes per upload x uploads per year (no deletion, PostgreSQL);
- network = file bytes per day (into the app; nginx adds no volume), and the average and
  peak Mbit/s.

Prints a table and ``RESULT`` with the measured costs and, for the largest plant size,
the workers, app processes, database GB per year and network GB per day.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per process, as in the model
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from scale_out import bench_database  # this directory is on sys.path (run as a script)
from sqlalchemy import select, text

from backend import demo, migrations
from backend.app import job_handlers, warm_up
from backend.db import Database
from backend.demo_ae import ae_capture_csv
from backend.demo_traces import simulated_trace_xml
from backend.jobs.runner import JobRunner
from backend.models import Job
from backend.services import uploads
from backend.settings import Settings
from backend.states import JobKind


def tree_cpu_s() -> float:
    """CPU time (user + system, s) of this process and all its descendants, the reaped ones
    included (the AE reader and feature children are the forkserver's): /proc, Linux."""
    ticks, stack = 0, [os.getpid()]
    while stack:
        pid = stack.pop()
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            ticks += sum(int(f) for f in stat[stat.rindex(")") + 2 :].split()[11:15])
            for task in os.listdir(f"/proc/{pid}/task"):
                kids = Path(f"/proc/{pid}/task/{task}/children").read_text().split()
                stack.extend(int(k) for k in kids)
        except (FileNotFoundError, ProcessLookupError):
            continue  # ended meanwhile: its time is in its parent's reaped children's
    return ticks / os.sysconf("SC_CLK_TCK")


class Meter:
    """Wall and CPU time (this process tree) of repeated runs of one kind of work."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def __enter__(self) -> Meter:
        self._t, self._c = time.perf_counter(), tree_cpu_s()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall.append(time.perf_counter() - self._t)
        self.cpu.append(tree_cpu_s() - self._c)

    @property
    def cpu_s(self) -> float:
        """Mean CPU time of one run, s (what the sizing uses)."""
        return sum(self.cpu) / len(self.cpu)

    @property
    def wall_s(self) -> float:
        return min(self.wall)


FEED_MM_MIN = 10000.0  # the demo's AE feed level (Table 7-3's 10000 mm/min)


@dataclass
class Costs:
    """Measured cost of each kind of work: CPU s (this process tree), wall s, bytes."""

    trace_upload: Meter
    trace_file_bytes: int
    trace_db_bytes: float
    compare: Meter
    calibrate: Meter
    ae_upload: Meter
    ae_file_bytes: int
    ae_db_bytes: float
    ae_features: Meter


def measure(url: str, args: argparse.Namespace, tmp: Path) -> Costs:
    settings = Settings.model_validate(
        {"database_url": url, "data_dir": tmp / "data", "demo_uploads": False}
    )
    db = Database(url)
    migrations.upgrade(db.engine)
    demo.install(db, settings, background=False)
    runner = JobRunner(db, job_handlers())
    warm_up()

    def db_bytes() -> int:
        with db.engine.connect() as conn:
            return int(
                conn.execute(text("SELECT pg_database_size(current_database())")).scalar_one()
            )

    def store(content: bytes, name: str, axis: str, feed: float | None = None) -> int:
        meta = uploads.UploadMeta(
            machine=demo.MACHINE_NAME,
            axis=axis,
            feed_m_s=None if feed is None else feed / 60e3,
        )
        stored = uploads.store_bytes(
            db, settings.spool_dir, content, name, meta, chunk_bytes=settings.blob_chunk_bytes
        )
        return stored.upload_id

    def run_jobs(meter: Meter) -> None:
        with meter:
            if runner.run_pending() < 1:
                raise RuntimeError("no job ran")

    def queued(upload_id: int) -> list[str]:
        with db.read() as session:
            return list(
                session.scalars(
                    select(Job.kind).where(Job.upload_id == upload_id, Job.status == "queued")
                )
            )

    # Traces: upload (parse + store), then its compare job, each timed alone.
    trace_up, compare, calibrate = Meter(), Meter(), Meter()
    trace_db: list[int] = []
    trace = b""
    uid = 0
    for i in range(args.repeats):
        trace = simulated_trace_xml("Y1", duration_s=args.trace_s, seed=10 + i)
        before = db_bytes()
        with trace_up:
            uid = store(trace, f"capacity_trace_{i}.xml", "Y1")
        if queued(uid) != [JobKind.COMPARE]:
            raise RuntimeError(f"a trace upload queued {queued(uid)}, expected one compare")
        run_jobs(compare)
        trace_db.append(db_bytes() - before)
    # Calibration of the last trace (not the reference: the same work each time).
    for _ in range(max(1, args.repeats - 1)):
        with db.write() as session:
            session.add(
                Job(
                    upload_id=uid,
                    kind=JobKind.CALIBRATE,
                    args={"reference": False, "method": "full"},
                )
            )
        run_jobs(calibrate)
    # AE captures: upload, then the features job.
    ae_up, features = Meter(), Meter()
    ae_db: list[int] = []
    capture = b""
    for i in range(args.repeats):
        capture = ae_capture_csv(FEED_MM_MIN, 100 + i, n=args.ae_samples)
        before = db_bytes()
        with ae_up:
            uid = store(capture, f"capacity_ae_{i}.csv", "Y1", FEED_MM_MIN)
        if JobKind.AE_FEATURES not in queued(uid):
            raise RuntimeError(f"an AE upload queued {queued(uid)}, expected ae_features")
        run_jobs(features)
        ae_db.append(db_bytes() - before)
    db.dispose()
    return Costs(
        trace_upload=trace_up,
        trace_file_bytes=len(trace),
        trace_db_bytes=sorted(trace_db)[len(trace_db) // 2],
        compare=compare,
        calibrate=calibrate,
        ae_upload=ae_up,
        ae_file_bytes=len(capture),
        ae_db_bytes=sorted(ae_db)[len(ae_db) // 2],
        ae_features=features,
    )


@dataclass
class Plant:
    machines: int
    app_processes: int
    workers: int
    db_gb_year: float
    network_gb_day: float
    mbit_s_avg: float
    mbit_s_peak: float
    uploads_day: float


def size(costs: Costs, machines: int, args: argparse.Namespace) -> Plant:
    axes = machines * args.axes
    traces = axes * args.traces_per_axis_day  # per day
    captures = axes * args.ae_per_axis_day
    calibrations = axes * args.calibrations_per_axis_week / 7.0
    day = 86400.0
    app_cores = (traces * costs.trace_upload.cpu_s + captures * costs.ae_upload.cpu_s) / day
    worker_cores = (
        traces * costs.compare.cpu_s
        + calibrations * costs.calibrate.cpu_s
        + captures * costs.ae_features.cpu_s
    ) / day
    stored = traces * costs.trace_db_bytes + captures * costs.ae_db_bytes  # per day
    sent = traces * costs.trace_file_bytes + captures * costs.ae_file_bytes
    mbit_avg = sent * 8 / day / 1e6
    return Plant(
        machines=machines,
        app_processes=max(1, math.ceil(args.peak * app_cores)),
        workers=max(1, math.ceil(args.peak * worker_cores)),
        db_gb_year=stored * 365 * args.years / 1e9,
        network_gb_day=sent / 1e9,
        mbit_s_avg=mbit_avg,
        mbit_s_peak=mbit_avg * args.peak,
        uploads_day=traces + captures,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--machines", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--axes", type=int, default=5, help="feed axes per machine (GEISS: 5)")
    ap.add_argument(
        "--traces-per-axis-day", type=float, default=4.0, help="one test move per shift, +1"
    )
    ap.add_argument("--trace-s", type=float, default=10.0, help="length of one trace, s")
    ap.add_argument("--calibrations-per-axis-week", type=float, default=1.0)
    ap.add_argument("--ae-per-axis-day", type=float, default=4.0, help="AE captures per axis")
    ap.add_argument("--ae-samples", type=int, default=131072, help="samples per AE capture")
    ap.add_argument("--peak", type=float, default=3.0, help="peak-hour load / daily average")
    ap.add_argument("--years", type=float, default=1.0, help="retention for the DB size")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    load = _uptime()
    with bench_database() as url, tempfile.TemporaryDirectory() as tmp:
        costs = measure(url, args, Path(tmp))
    print(f"load: {load}")
    print("cost of one (CPU s of this process tree, the sizing's figure; fastest wall s):")
    for name, m in (
        (f"trace upload+parse ({costs.trace_file_bytes / 1e6:.2f} MB)", costs.trace_upload),
        ("comparison job", costs.compare),
        ("calibration job (full model)", costs.calibrate),
        (f"AE capture upload+parse ({costs.ae_file_bytes / 1e6:.2f} MB)", costs.ae_upload),
        ("AE features job", costs.ae_features),
    ):
        print(f"  {name:<40} CPU {m.cpu_s:7.3f} s   wall {m.wall_s:7.3f} s")
    print(
        f"stored per trace {costs.trace_db_bytes / 1e6:.2f} MB "
        f"({costs.trace_db_bytes / costs.trace_file_bytes:.2f}x the file), per AE capture "
        f"{costs.ae_db_bytes / 1e6:.2f} MB ({costs.ae_db_bytes / costs.ae_file_bytes:.2f}x)"
    )
    print(
        f"plant: {args.axes} axes/machine, {args.traces_per_axis_day:g} traces and "
        f"{args.ae_per_axis_day:g} AE captures per axis-day, "
        f"{args.calibrations_per_axis_week:g} calibration per axis-week, peak x{args.peak:g}"
    )
    print(
        f"{'machines':>9} {'uploads/day':>12} {'app procs':>10} {'workers':>8} "
        f"{'DB GB/yr':>9} {'net GB/day':>11} {'Mbit/s avg':>11} {'peak':>7}"
    )
    plants = [size(costs, m, args) for m in args.machines]
    for p in plants:
        print(
            f"{p.machines:>9} {p.uploads_day:>12.0f} {p.app_processes:>10} {p.workers:>8} "
            f"{p.db_gb_year:>9.1f} {p.network_gb_day:>11.2f} {p.mbit_s_avg:>11.2f} "
            f"{p.mbit_s_peak:>7.2f}"
        )
    big = plants[-1]
    print(
        f"RESULT trace_upload_cpu_s={costs.trace_upload.cpu_s:.3f} "
        f"compare_cpu_s={costs.compare.cpu_s:.2f} calibrate_cpu_s={costs.calibrate.cpu_s:.2f} "
        f"ae_upload_cpu_s={costs.ae_upload.cpu_s:.3f} "
        f"ae_features_cpu_s={costs.ae_features.cpu_s:.3f} "
        f"trace_db_mb={costs.trace_db_bytes / 1e6:.2f} ae_db_mb={costs.ae_db_bytes / 1e6:.2f} "
        f"machines={big.machines} workers={big.workers} app_processes={big.app_processes} "
        f"db_gb_year={big.db_gb_year:.0f} network_gb_day={big.network_gb_day:.1f}"
    )
    return 0


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


if __name__ == "__main__":
    raise SystemExit(main())
