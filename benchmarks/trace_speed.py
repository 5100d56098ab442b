"""Trace ingest speed: SINUMERIK XML parse time per MB, against a naive baseline.

Run: ``.venv/bin/python benchmarks/trace_speed.py [--mb 8] [--repeats 7]``

Writes a SINUMERIK trace session of several MB with the project's own writer (in a temp
dir; five 2 ms servo signals and two 4 ms IPO signals of a back-and-forth trapezoid move,
noisy where real signals are noisy, so value-on-change and row omission both occur),
then times, in one process:

- ``parse_sinumerik`` (expat streaming the file, the jitted row reader reading the rec
  rows), median of repeats;
- the same parser with the row reader off (expat's callbacks read every row, which is
  what the parser did before the row reader, at about the same speed);
- a naive baseline: ``ElementTree.parse`` of the whole document, then Python loops that
  forward-fill each signal into lists (what a first attempt looks like);
- peak Python heap (tracemalloc) of both, against the file size.

Prints ``RESULT parse_ms_per_mb=<ms>`` (wall median, target <= 40) and
``parse_cpu_ms_per_mb`` (this process's CPU time per MB, which the others' load inflates
less). The model comparison's real-time
factor (``compare_rtf``, target >= 100) comes from :func:`compare_rtf`.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import tracemalloc
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

from backend.ingest import sinumerik_xml
from backend.ingest.csv_trace import parse_csv_trace
from backend.ingest.sinumerik import parse_sinumerik
from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from backend.ingest.trace import TraceSignal

T_SERVO = 0.002  # s, servo cycle
T_IPO = 0.004  # s, IPO cycle
# Bytes of XML per second of trace for the signal set below (measured once, only used
# to size the file; the benchmark reports the real size).
_BYTES_PER_S = 45_000.0


def make_signals(duration: float, seed: int = 1) -> list[TraceSignal]:
    """Seven signals of axis 2 (Y1): a 100 mm back-and-forth trapezoid, SI units."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration / T_SERVO)) * T_SERVO
    period, stroke, v_max = 3.0, 0.1, 10.0 / 60.0  # s, m, m/s (10 m/min)
    phase = (t % period) / period
    # triangle 0 -> stroke -> 0, clipped into a trapezoid: setpoint of a ramped move
    tri = np.where(phase < 0.5, 2 * phase, 2 - 2 * phase) * 1.25 - 0.125
    x_set = stroke * np.clip(tri, 0.0, 1.0)
    v_set = np.gradient(x_set, T_SERVO).clip(-v_max, v_max)
    lag = v_set / 16.0  # Kv = 16 1/s
    x_act = x_set - lag + rng.normal(0.0, 3e-8, t.size)
    i_q = 2.0 * np.sign(v_set) + 0.5 * np.gradient(v_set, T_SERVO) + rng.normal(0, 0.02, t.size)
    status = np.where(np.abs(v_set) > 0, 4.0, 0.0)[::2]
    name = "/Nck/!SD/{} [u1, 2]"
    return [
        sinumerik_signal(name.format("nckServoDataCmdPos2ndEnc64"), x_set, T_SERVO),
        sinumerik_signal(name.format("nckServoDataActPos1stEnc64"), x_act, T_SERVO),
        sinumerik_signal(name.format("nckServoDataCmdVelCtrlIn64"), v_set, T_SERVO),
        sinumerik_signal(name.format("nckServoDataCtrlDev64"), x_set - x_act, T_SERVO),
        sinumerik_signal(name.format("nckServoDataActCurr32"), i_q, T_SERVO),
        sinumerik_signal("/Nck/!SEMA/measPos1 [u1, 2]", x_act[::2], T_IPO),
        sinumerik_signal("/Channel/!SEMA/aaStat [u1, 2]", status, T_IPO),
    ]


def naive_parse(path: Path) -> dict[str, list[float]]:
    """Baseline: whole tree in memory, then plain Python forward-fill per signal."""
    root = ET.parse(path).getroot()
    frame = root.find("traceData/dataFrame")
    assert frame is not None
    out: dict[str, list[float]] = {}
    for sig in frame.iter("dataSignal"):
        sid, interval = sig.get("id", ""), float(sig.get("interval", "0"))
        n = int(sig.get("datapointCount", "0"))
        writes = [
            (float(rec.get("time", "0")), float(rec.get(sid, "0")))
            for rec in frame.iter("rec")
            if sid in rec.attrib
        ]
        values: list[float] = []
        w, last = 0, float("nan")
        for j in range(n):
            while w < len(writes) and writes[w][0] <= j * interval + 1e-9:
                last = writes[w][1]
                w += 1
            values.append(last)
        out[sid] = values
    return out


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median and fastest wall time of ``fn`` over ``repeats`` runs, s."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def peak_memory(fn: Callable[[], object]) -> int:
    """Peak traced Python heap while ``fn`` runs, bytes."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def compare_rtf(duration_s: float = 60.0, repeats: int = 3) -> float:
    """Real-time factor of the full model comparison of one axis (traced s / wall s).

    A Y1 trace made by the model (``backend.demo_traces``, 2 ms servo rate, five signals) is
    parsed once; then, timed: picking the setpoint and measured signals, replaying the
    reference model (full cascade, 16 kHz current loop) on the setpoint and computing every
    residual and move metric — what the ``compare`` job does. Median after a warm-up run.
    """
    from backend.demo_traces import simulated_trace_xml
    from backend.services import comparison, references
    from sim_core import machines

    xml = simulated_trace_xml("Y1", duration_s=duration_s, distance=0.5)
    trace = list(parse_sinumerik(xml, axis_names={2: "Y1"}))
    model = references.Reference("full", None, full=machines.GEISS_AXES["Y1"])

    def once() -> None:
        data = comparison.trace_input(trace, "Y1")
        comparison.run(data, model, "Y1")

    once()  # JIT warm-up
    wall, fastest = timed(once, repeats)
    print(
        f"comparison (Y1, {duration_s:.0f} s traced): {wall:6.2f} s wall, "
        f"{duration_s / wall:6.0f}x real time (fastest {duration_s / fastest:.0f}x)"
    )
    return duration_s / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=8.0, help="approximate file size, MB")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats (median reported)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_trace.xml"
        duration = args.mb * 1e6 / _BYTES_PER_S
        signals = make_signals(duration)
        t0 = time.perf_counter()
        n_bytes = write_sinumerik(path, signals)
        t_write = time.perf_counter() - t0
        mb = n_bytes / 1e6
        trace = parse_sinumerik(path)
        n_values = sum(len(s) for s in trace)
        n_recs = path.read_bytes().count(b"<rec ")
        print(
            f"file: {mb:.2f} MB, {duration:.0f} s of trace, {len(trace)} signals, "
            f"{n_recs} rec rows, {n_values} samples after forward-fill; "
            f"written in {t_write:.2f} s"
        )

        c0 = time.process_time()
        t_ours, t_ours_min = timed(lambda: parse_sinumerik(path), args.repeats)
        cpu_ours = (time.process_time() - c0) / args.repeats  # load-proof: this process's CPU
        sinumerik_xml.FAST_ROWS = False
        t_callbacks = timed(lambda: parse_sinumerik(path), max(1, args.repeats // 2))[0]
        sinumerik_xml.FAST_ROWS = True
        t_naive = timed(lambda: naive_parse(path), max(1, args.repeats // 2))[0]
        t_tree = timed(lambda: ET.parse(path), max(1, args.repeats // 2))[0]
        mem_ours = peak_memory(lambda: parse_sinumerik(path))
        mem_naive = peak_memory(lambda: naive_parse(path))
        out_bytes = sum(s.time.nbytes + s.value.nbytes for s in trace)

        print(
            f"parse_sinumerik      : {t_ours * 1e3:8.1f} ms  {t_ours * 1e3 / mb:6.1f} ms/MB"
            f"  (fastest {t_ours_min * 1e3 / mb:.1f} ms/MB, CPU {cpu_ours * 1e3 / mb:.1f} ms/MB; "
            "the machine is shared)"
        )
        print(
            f"expat callbacks only : {t_callbacks * 1e3:8.1f} ms  "
            f"{t_callbacks * 1e3 / mb:6.1f} ms/MB  ({t_callbacks / t_ours:.1f}x slower)"
        )
        print(f"ElementTree.parse    : {t_tree * 1e3:8.1f} ms  {t_tree * 1e3 / mb:6.1f} ms/MB")
        print(
            f"naive parse+loops    : {t_naive * 1e3:8.1f} ms  {t_naive * 1e3 / mb:6.1f} ms/MB"
            f"  ({t_naive / t_ours:.1f}x slower)"
        )
        print(
            f"peak heap, ours      : {mem_ours / 1e6:8.1f} MB  ({mem_ours / n_bytes:.2f}x file; "
            f"result arrays alone {out_bytes / 1e6:.1f} MB)"
        )
        print(
            f"peak heap, naive     : {mem_naive / 1e6:8.1f} MB  ({mem_naive / n_bytes:.2f}x file)"
        )

        # For reference: the generic CSV import on the servo-rate signals of the same trace.
        servo = [s for s in trace if s.interval == T_SERVO]
        csv_path = Path(tmp) / "bench_trace.csv"
        table = np.column_stack([servo[0].time] + [s.value for s in servo])
        header = ";".join(["time"] + [s.id for s in servo])
        np.savetxt(csv_path, table, delimiter=";", header=header, comments="", fmt="%.9g")
        csv_mb = csv_path.stat().st_size / 1e6
        t_csv = timed(lambda: parse_csv_trace(csv_path), max(1, args.repeats // 2))[0]
        print(
            f"parse_csv_trace      : {t_csv * 1e3:8.1f} ms  {t_csv * 1e3 / csv_mb:6.1f} ms/MB "
            f"({csv_mb:.1f} MB CSV)"
        )

    result = f"RESULT parse_ms_per_mb={t_ours * 1e3 / mb:.1f}"
    result += f" parse_cpu_ms_per_mb={cpu_ours * 1e3 / mb:.1f}"
    result += f" compare_rtf={compare_rtf():.0f}"
    print(result)


if __name__ == "__main__":
    main()
