"""Generic CSV trace ingest speed: ms per MB of a multi-axis mill export, against baselines.

Run: ``.venv/bin/python benchmarks/csv_speed.py [--mb 10] [--repeats 5]``

Writes (in a temp dir) a CSV laid out like the U. Michigan SMART lab mill exports: the axes
X1, Y1, Z1 and the spindle S1 with eleven columns each (``X1_ActualPosition`` ...
``X1_OutputPower``), three ``M1_`` columns and the text column ``Machining_Process``, no time
column (100 ms period), numbers written with 0-4 decimals or 3 significant digits as such
exports do. Then times, in one process, median of repeats:

- ``parse_csv_trace`` (pandas' C reader for the data block, then SI signals);
- ``pandas.read_csv`` of the same file alone (the floor of the above);
- the csv module with ``float()`` per cell: the old reader's cell-by-cell path, the one it
  took for any file with empty cells or text (it refused text columns outright);
- ``np.loadtxt`` and ``np.genfromtxt`` on the numeric columns (``usecols``): the old reader's
  fast path, and numpy's tolerant reader.

The values ``parse_csv_trace`` returns are checked equal to the csv-module baseline's.
Prints ``RESULT csv_ms_per_mb=<ms>`` and one ``RESULT`` line per baseline.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from backend.ingest.csv_trace import UNITS, parse_csv_trace

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the tests' column names
from tests.backend.ingest.mill_columns import AXES
from tests.backend.ingest.mill_columns import MILL_COLUMNS as COLUMNS

T_S = 0.1  # s, sample period of the exports
_BYTES_PER_ROW = 270.0  # measured once for the values below; only used to size the file


def write_mill_csv(path: Path, mb: float, seed: int = 1) -> int:
    """Write the mill-style CSV of about ``mb`` MB; returns its row count."""
    rng = np.random.default_rng(seed)
    n = round(mb * 1e6 / _BYTES_PER_ROW)
    t = np.arange(n) * T_S
    columns: list[list[str]] = []
    for k, _ in enumerate(AXES):
        x = -150.0 + 40.0 * (k + 1) * np.sin(2 * np.pi * t / (60.0 + 7 * k))  # mm
        v = np.gradient(x, T_S)  # mm/s
        a = np.gradient(v, T_S)
        x_act = x - v * 0.02 + rng.normal(0, 2e-3, n)
        cells = [
            np.round(x_act, 3),
            np.round(v + rng.normal(0, 0.05, n), 2),
            np.round(a, 1),
            np.round(x, 3),
            np.round(v, 2),
            np.round(a, 1),
            np.round(0.3 * a + rng.normal(0, 0.5, n), 3),
            np.round(0.0207 + rng.normal(0, 1e-4, n), 4),
            rng.integers(300, 330, n),
            np.round(np.abs(rng.normal(1.0, 0.5, n)), 2),
        ]
        columns += [
            [repr(float(c)) if c.dtype.kind == "f" else str(c) for c in col] for col in cells
        ]
        columns.append([f"{p:.3g}" for p in np.abs(rng.normal(0, 1e-5, n))])
    columns.append(["1"] * n)
    columns.append([str(i) for i in range(n)])
    columns.append(["6" if i % 500 else "50" for i in range(n)])
    phases = ("Prep", "Layer 1 Up", "Layer 1 Down", "Layer 2 Up", "Layer 2 Down", "end")
    columns.append([phases[(i // 2000) % len(phases)] for i in range(n)])
    with open(path, "w", newline="") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in zip(*columns, strict=True):
            f.write(",".join(row) + "\n")
    return n


def csv_module_read(path: Path) -> dict[str, np.ndarray]:
    """Baseline: csv module, ``float()`` per cell (text columns found and skipped)."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        try:
            float(rows[0][j])
        except ValueError:
            continue  # a text column
        out[name] = np.array([float(r[j]) for r in rows])
    return out


def timed(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` runs, s."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=10.0, help="approximate file size, MB")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mill.csv"
        n = write_mill_csv(path, args.mb)
        mb = path.stat().st_size / 1e6
        numeric = list(range(len(COLUMNS) - 1))
        trace = parse_csv_trace(path, sample_period_s=T_S)
        print(
            f"file: {mb:.2f} MB, {n} rows x {len(COLUMNS)} columns (one text), "
            f"{len(trace)} signals, axes {sorted({s.axis_name for s in trace if s.axis_name})}"
        )

        reference = csv_module_read(path)
        same = all(np.array_equal(s.value, reference[s.id] * UNITS[s.file_unit][1]) for s in trace)

        results = {
            "csv_ms_per_mb": timed(
                lambda: parse_csv_trace(path, sample_period_s=T_S), args.repeats
            ),
            "pandas_read_csv_ms_per_mb": timed(lambda: pd.read_csv(path, engine="c"), args.repeats),
            "csv_module_ms_per_mb": timed(lambda: csv_module_read(path), max(1, args.repeats // 2)),
            "loadtxt_ms_per_mb": timed(
                lambda: np.loadtxt(path, delimiter=",", skiprows=1, usecols=numeric),
                max(1, args.repeats // 2),
            ),
            "genfromtxt_ms_per_mb": timed(
                lambda: np.genfromtxt(path, delimiter=",", skip_header=1, usecols=numeric),
                max(1, args.repeats // 2),
            ),
        }
        ours = results["csv_ms_per_mb"]
        for name, seconds in results.items():
            label = "parse_csv_trace" if seconds is ours else name.removesuffix("_ms_per_mb")
            ratio = "" if seconds is ours else f"  ({seconds / ours:5.1f}x parse_csv_trace)"
            print(f"{label:22s}: {seconds * 1e3:8.1f} ms  {seconds * 1e3 / mb:6.1f} ms/MB{ratio}")
        for name, seconds in results.items():
            print(f"RESULT {name}={seconds * 1e3 / mb:.2f}")
        print(f"RESULT speedup_vs_csv_module={results['csv_module_ms_per_mb'] / ours:.1f}")
        print(f"RESULT speedup_vs_loadtxt={results['loadtxt_ms_per_mb'] / ours:.1f}")
        print(f"RESULT values_equal_csv_module={int(same)}")


if __name__ == "__main__":
    main()
