"""Traces of the GEISS X axis made by sim_core itself with known truth, for calibration tests
and benchmarks (``benchmarks/calibration_coverage.py``, ``benchmarks/calibration_speed.py``).

The "machine" is the X preset with friction and motor inertia off the preset's values
(:data:`TRUTH`); a worn machine has Coulomb, Stribeck and viscous friction raised by
:data:`WEAR`. A trace is what a SINUMERIK would record at 2 ms: the linear-scale position
rounded to its resolution, the following error (quantised inside the loop already: the
position loop sees the scale), noisy current and motor speed.
"""

from __future__ import annotations

import numpy as np

from sim_core import GEISS_AXES, Axis, Trapezoid, with_overrides
from sim_core.calibration import parameter_values
from sim_core.residuals import replay

X = GEISS_AXES["X"]
TRUTH = {"F_c": 46.0, "F_s": 46.0 * 1.3, "sigma": 170.0, "J_M": 3.0e-3}
"""The healthy machine: friction and inertia off the preset's (the start model's) values."""
WEAR = 1.3  # friction of the worn machine: Coulomb, Stribeck and viscous all +30 %
WORN = ("F_c", "F_s", "sigma")
NOISE_IQ = 0.05  # A, current noise added to the trace
NOISE_W = 0.2  # rad/s, speed noise
Q_L = 1e-8  # m, linear-scale step the recorded position is rounded to
DT = 2e-3  # s, trace period

LEGS = ((0.15, 0.2, 0.15), (0.13, 0.02, 0.12), (0.17, 0.1, 0.12), (0.10, 0.25, 0.15))
"""(target m, feed m/s, dwell s): fast, slow, medium, fast back: 2.7 s in all."""


def healthy() -> Axis:
    return with_overrides(X, TRUTH)


def worn(factor: float = WEAR) -> Axis:
    return with_overrides(healthy(), {p: factor * TRUTH[p] for p in WORN})


def truth(axis: Axis) -> dict[str, float]:
    """Every flat parameter of ``axis`` (the truth behind its traces)."""
    return parameter_values(axis)


def setpoint(duration_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The four rest-to-rest moves of :data:`LEGS` with dwells, repeated (with the feeds
    scaled 1, 0.8, 1.2, ...) until ``duration_s`` is reached (once when 0)."""
    t_now, x_now, profiles = 0.05, 0.10, []
    k = 0
    while True:
        scale = (1.0, 0.8, 1.2)[k % 3]
        for target, v, dwell in LEGS:
            p = Trapezoid(target, v * scale, 3.0, x_now, t_now)
            profiles.append(p)
            t_now, x_now = p.t_end + dwell, target
        k += 1
        if t_now >= duration_s:
            break
    t = np.arange(0.0, t_now + DT / 2, DT)
    x = np.full(t.size, 0.10)
    for p in profiles:
        x = np.where(t >= p.t0, p.sample(t)[0], x)
    return t, x


def trace(
    machine: Axis, seed: int, duration_s: float = 0.0, *, shift: bool = True
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """``(t, x_ref, measured)`` of ``machine`` on :func:`setpoint`, noise from ``seed``.

    With ``shift`` the whole setpoint is moved by a random 0 ... 1 mm (from ``seed``): the
    moves start at another phase of the scale's grating, so the quantisation error left in
    the trace differs from trace to trace as on a machine (without, every seed's following
    error would be the same, noise-free sequence).
    """
    rng = np.random.default_rng(seed)
    t, x = setpoint(duration_s)
    if shift:
        x = x + rng.uniform(0.0, 1e-3)
    r = replay(machine, t, x)
    measured = {
        "x_L": np.round(r.x_L / Q_L) * Q_L,
        "e": r.e,
        "i_q": r.i_q + rng.normal(0.0, NOISE_IQ, t.size),
        "w_M": r.w_M + rng.normal(0.0, NOISE_W, t.size),
    }
    return t, x, measured


def gentle_trace(
    machine: Axis, seed: int, duration_s: float = 8.0
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The backend's demo trace (``backend.demo_traces``): one move of 0.3 m out at 10 % of
    the duration and back at 55 %, 10 m/min at 1 m/s^2, the scale read with 0.1 um noise
    and rounded to 50 nm, the following error from it, noisy current. Gentle moves excite
    the belt and screw resonance little: motor and load inertia act as one."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, DT)
    x0 = machine.x_min + 0.1
    out = Trapezoid(x0 + 0.3, 10.0 / 60.0, 1.0, x0, 0.1 * duration_s)
    back = Trapezoid(x0, 10.0 / 60.0, 1.0, x0 + 0.3, 0.55 * duration_s)
    x = np.where(t >= back.t0, back.sample(t)[0], out.sample(t)[0])
    r = replay(machine, t, x)
    x_L = np.round((r.x_L + rng.normal(0.0, 0.1e-6, t.size)) / 50e-9) * 50e-9
    measured = {
        "x_L": x_L,
        # the model's own following error with the scale's reading error: the same
        # measurement as x_L, at the instants the model reports e
        "e": r.e - (x_L - r.x_L),
        "i_q": r.i_q + rng.normal(0.0, NOISE_IQ, t.size),
    }
    return t, x, measured
