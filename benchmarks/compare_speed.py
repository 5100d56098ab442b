"""Model comparison speed: replay + compare of one axis on a trace of tens of seconds.

Run: ``.venv/bin/python benchmarks/compare_speed.py [--duration 30] [--repeats 5]``

Builds a Y1 (gantry master) trace at the 2 ms servo cycle: back-and-forth moves between
100 and 400 mm at 5, 10 and 20 m/min with dwells, recorded by the model itself with noise on
current and speed and the position rounded to the 10 nm scale step. Times, after one
warm-up run (JIT cache load), the full comparison a trace upload gets:
``replay(axis, t, x_ref, x_start=...)`` (the reference model driven by the recorded
setpoint, results resampled onto the trace grid) plus ``compare(t, measured, model)``
(residuals, metrics, move metrics of measured and model), median of the repeats.

Prints ``RESULT compare_rtf=<traced seconds per wall second>`` (target >= 100);
:func:`compare_rtf` returns the number for other benchmarks.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sim_core import GEISS_AXES, Trapezoid
from sim_core.residuals import compare, replay

DT = 2e-3  # s, servo-cycle trace period


def make_trace(duration: float, seed: int = 1) -> tuple[np.ndarray, np.ndarray, dict]:
    """Setpoint and measured signals (SI) of a Y1 trace of about ``duration`` s."""
    axis = GEISS_AXES["Y1"]
    feeds = (5.0 / 60.0, 10.0 / 60.0, 20.0 / 60.0)  # m/s
    t_now, x_now, k, profiles = 0.05, 0.10, 0, []
    while t_now < duration - 1.0:
        target = 0.40 if x_now < 0.25 else 0.10
        p = Trapezoid(target, feeds[k % 3], 2.0, x_now, t_now)
        profiles.append(p)
        t_now, x_now, k = p.t_end + 0.3, target, k + 1
    t = np.arange(0.0, duration, DT)
    x = np.full(t.size, 0.10)
    for p in profiles:
        x = np.where(t >= p.t0, p.sample(t)[0], x)
    r = replay(axis, t, x)
    rng = np.random.default_rng(seed)
    measured = {
        "x_L": np.round(r.x_L / 1e-8) * 1e-8,
        "e": r.e,
        "w_M": r.w_M + rng.normal(0.0, 0.2, t.size),
        "i_q": r.i_q + rng.normal(0.0, 0.05, t.size),
        "tau_ref": r.signal("tau_ref") + rng.normal(0.0, 0.05, t.size),
    }
    return t, x, measured


def compare_rtf(duration: float = 30.0, repeats: int = 5) -> float:
    """Traced seconds per wall second of ``replay`` + ``compare`` (median of ``repeats``)."""
    axis = GEISS_AXES["Y1"]
    t, x, measured = make_trace(duration)

    def once() -> float:
        t0 = time.perf_counter()
        model = replay(axis, t, x, x_start=float(measured["x_L"][0]))
        compare(t, measured, model)
        return time.perf_counter() - t0

    once()  # warm-up: numba cache load, first-touch allocations
    wall = statistics.median(once() for _ in range(repeats))
    return float(t[-1] - t[0]) / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="traced duration, s")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported)")
    args = ap.parse_args()
    rtf = compare_rtf(args.duration, args.repeats)
    print(f"Y1 trace of {args.duration:g} s at {DT * 1e3:g} ms: replay + compare")
    print(f"RESULT compare_rtf={rtf:.0f}")


if __name__ == "__main__":
    main()
