"""Time of a full-model calibration (:func:`sim_core.calibration.calibrate`) of a 60 s trace.

The trace is the GEISS X axis with known truth (``tests/sim_core/_calibration_cases.py``:
friction and motor inertia off the preset, quantised scale, noisy current and speed) on the
four-move setpoint repeated to 60 s at 2 ms; the calibration starts from the preset and
selects its parameters itself. After JIT warm-up; generation not timed. Prints
``RESULT calibrate_s_60s_trace=<s> evaluations=<n> converged=<0|1>`` and, for scale, the
time of one replay of the trace.

Run: ``.venv/bin/python benchmarks/calibration_speed.py [--duration S] [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import sim_core  # noqa: E402
from sim_core.calibration import calibrate  # noqa: E402
from sim_core.residuals import replay  # noqa: E402
from tests.sim_core._calibration_cases import X, healthy, trace, truth  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="trace length, s")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    sim_core.warm_up()
    machine = healthy()
    t, x, measured = trace(machine, seed=1, duration_s=args.duration)
    print(f"trace: {t[-1]:.1f} s at 2 ms, {t.size} samples")
    t_rep = statistics.median([_time(lambda: replay(X, t, x)) for _ in range(3)])
    out = {}

    def run() -> None:
        out["fit"] = calibrate(X, t, x, measured)

    t_cal = statistics.median([_time(run) for _ in range(args.repeats)])
    fit = out["fit"]
    true = truth(machine)
    for p in fit.params:
        if p in true:
            lo, hi = fit.ci95[p]
            print(f"  {p}: {fit.values[p]:.5g} (truth {true[p]:.5g}, 95 % [{lo:.5g}, {hi:.5g}])")
    conv = getattr(fit, "converged", fit.success)
    print(f"calibrate: {t_cal:.2f} s, {fit.n_evaluations} replays ({t_rep:.3f} s each)")
    print(
        f"RESULT calibrate_s_60s_trace={t_cal:.2f} evaluations={fit.n_evaluations} "
        f"converged={int(bool(conv))} replay_s={t_rep:.3f}"
    )


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
