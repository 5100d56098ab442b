"""Real-time factor of the drive model (simulated seconds per wall-clock second).

(a) one linear axis (Y1), full cascade, 16 kHz current loop, 8 kHz speed, 1 kHz position;
(b) the whole machine in one kernel call: X, coupled Y1/Y2, Z, B, C;
(c) the baseline in the same process: a hand-written semi-implicit Euler ``@njit`` loop of
the same cascade for the same Y1 axis and setpoint (``benchmarks/_reference_kernel.py``;
no energies, loads, play, field weakening or screw stiffness along the travel).
Medians of repeats after JIT warm-up; plus the same kernel as plain Python (``.py_func``) on
a short window, for the ratio. Prints
``RESULT rtf_axis=<x> rtf_machine=<x> rtf_reference_euler=<x> axis_over_reference=<x>``.

Run: ``.venv/bin/python benchmarks/sim_speed.py [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import sim_core
from sim_core import GEISS_AXES, GEISS_GANTRY, G01Moves, SolverConfig, simulate
from sim_core._pack import pack_axes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _reference_kernel import euler_axis, params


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


def _reference_run(axis, sp, duration: float):
    """The reference loop's inputs for ``axis`` on ``sp`` (as :func:`simulate` samples the
    setpoint) and a function that runs it."""
    solver = SolverConfig()
    n_steps = round(duration / solver.T_c)
    t_pos = np.arange(n_steps // solver.n_position + 2) * solver.T_x
    x_ref = sp.sample(t_pos)[0]
    P = pack_axes([axis], solver, None, ("Y1", "Y2"), False)
    prm = params(P, 0, float(sp.x0))
    n_dec = round(solver.T_rec / solver.T_c)
    return lambda: euler_axis(prm, x_ref, solver.T_c, n_steps, n_dec)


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

    ref = _reference_run(axis, sp, T)
    ref()  # compile (or load the cache)
    rtf_ref = _rtf(ref, T, args.repeats, "reference")
    # the same cascade: the two loops' load positions agree to the discretisation
    dx = float(np.abs(ref()[:, 0] - simulate(axis, sp, T).x_L).max())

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
    print(
        f"reference: hand-written semi-implicit Euler loop, same axis: {rtf_ref:.0f}x real time "
        f"(load positions within {dx * 1e6:.2f} um of the kernel's)"
    )
    print(
        f"by CPU time (process_time): axis {CPU['axis']:.0f}x, machine {CPU['machine']:.0f}x, "
        f"reference {CPU['reference']:.0f}x"
    )
    print(
        f"RESULT rtf_axis={rtf_axis:.1f} rtf_machine={rtf_machine:.1f} "
        f"rtf_reference_euler={rtf_ref:.1f} axis_over_reference={rtf_axis / rtf_ref:.2f}"
    )


if __name__ == "__main__":
    main()
