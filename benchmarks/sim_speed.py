"""Real-time factor of the drive model (simulated seconds per wall-clock second).

(a) one linear axis (Y1), full cascade, 16 kHz current loop, 8 kHz speed, 1 kHz position;
(b) the whole machine in one kernel call: X, coupled Y1/Y2, Z, B, C.
Medians of repeats after JIT warm-up; plus the same kernel as plain Python (``.py_func``) on
a short window, for the ratio. Prints ``RESULT rtf_axis=<x> rtf_machine=<x>``.

Run: ``.venv/bin/python benchmarks/sim_speed.py [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import sim_core
from sim_core import GEISS_AXES, GEISS_GANTRY, G01Moves, simulate


def _moves(axis: str, span: float, feed: float, a_max: float, n: int = 6) -> G01Moves:
    lo = GEISS_AXES[axis].x_min if GEISS_AXES[axis].kind == "linear" else 0.0
    pts = tuple((lo + (span if i % 2 == 0 else 0.1 * span), feed) for i in range(n))
    return G01Moves(pts, a_max, lo, 0.01)


SETPOINTS = {
    "X": _moves("X", 1.0, 0.5, 2.0),
    "Y1": _moves("Y1", 1.0, 0.5, 2.0),
    "Y2": _moves("Y1", 1.0, 0.5, 2.0),
    "Z": _moves("Z", 0.5, 0.3, 2.0),
    "B": _moves("B", 1.0, 2.0, 20.0),
    "C": _moves("C", 3.0, 4.0, 20.0),
}


CPU: dict[str, float] = {}


def _rtf(fn, duration: float, repeats: int, key: str = "") -> float:
    """Median wall-clock real-time factor; the CPU-time one is kept in ``CPU[key]`` (less
    sensitive to other work on a shared machine)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if key:
        CPU[key] = duration / statistics.median(cpu)
    return duration / statistics.median(wall)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s per run")
    args = ap.parse_args()
    t0 = time.perf_counter()
    sim_core.warm_up()
    print(f"warm-up (compile or load cache): {time.perf_counter() - t0:.2f} s")

    T = args.duration
    axis = GEISS_AXES["Y1"]
    sp = SETPOINTS["Y1"]
    rtf_axis = _rtf(lambda: simulate(axis, sp, T), T, args.repeats, "axis")

    machine = [GEISS_AXES[n] for n in ("X", "Y1", "Y2", "Z", "B", "C")]
    rtf_machine = _rtf(
        lambda: simulate(machine, SETPOINTS, T, gantry=GEISS_GANTRY), T, args.repeats, "machine"
    )

    T_pwm = 0.5
    pwm = sim_core.SolverConfig(pwm=True)
    rtf_pwm = _rtf(lambda: simulate(axis, sp, T_pwm, solver=pwm), T_pwm, 3)

    T_py = 0.05
    rtf_py = _rtf(lambda: simulate(axis, sp, T_py, py_func=True), T_py, 3)
    rtf_axis_short = _rtf(lambda: simulate(axis, sp, T_py), T_py, args.repeats)

    print(f"one axis, {T:g} s simulated: {rtf_axis:.0f}x real time")
    print(f"machine (X, Y1+Y2 coupled, Z, B, C), {T:g} s: {rtf_machine:.0f}x real time")
    print(f"one axis with 2 kHz triangle-carrier PWM (32 sub-steps): {rtf_pwm:.0f}x real time")
    print(
        f"plain Python kernel (.py_func), {T_py:g} s window: {rtf_py:.2f}x real time; "
        f"jit on the same window {rtf_axis_short:.0f}x -> jit/python = "
        f"{rtf_axis_short / rtf_py:.0f}"
    )
    print(f"by CPU time (process_time): axis {CPU['axis']:.0f}x, machine {CPU['machine']:.0f}x")
    print(f"RESULT rtf_axis={rtf_axis:.1f} rtf_machine={rtf_machine:.1f}")


if __name__ == "__main__":
    main()
