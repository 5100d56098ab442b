"""Feed axes unlike the GEISS, and servo traces of them recorded from the FULL drive model.

``linear_axis``: a direct-coupled 10 mm-lead ballscrew (i_belt = 1) with a 120 kg table, Kv 2
(m/min)/mm and full speed feedforward (``speed_feedforward=0`` for the case without);
``rotary_axis``: a torque-motor rotary table (the GEISS C actuator with i_g = 1, speed gains
for the 50x larger reflected load), feedforward on too. ``record`` samples a full-model
replay (position loop at the speed-loop rate, as with DSC) at 2 ms like a SINUMERIK servo
trace, with encoder quantisation and current noise, in machine coordinates. ``truth`` gives the
reduced-model equivalents of the full model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_core import (
    GEISS_AXES,
    Axis,
    G01Moves,
    SolverConfig,
    kv_from_siemens,
    simulate,
    with_overrides,
)

DT = 0.002  # s: SINUMERIK servo trace at 2 servo cycles of 1 ms
N_POSITION = 2
"""Position-loop period in current periods: the speed-controller rate (8 kHz), as an 840D sl
with DSC (dynamic servo control) runs it: the position controller in the drive on the speed
loop's clock. With the NC's 1 kHz loop (SolverConfig's default 16) and no feedforward the
speed setpoint is a staircase the speed PI answers with a torque spike in every 1 ms cycle;
a current sampled once per cycle is then not the cycle's mean and the inertia came out 21 %
low (a sampling artefact of the generated trace, not of the identification)."""
LINEAR_X0 = -0.8  # m: machine coordinates of the test moves (-0.8 .. -0.3 m)
ROTARY_X0 = 8.0  # rad: beyond 2 pi on purpose

LINEAR = {
    "lead": 0.010,  # m
    "i_belt": 1.0,  # direct coupled
    "kv": kv_from_siemens(2.0),  # 33.3 1/s
    "speed_feedforward": 1,  # MD32620 FFW_MODE on, as real 840D sl axes run
    "m_L": 120.0,  # kg
    "F_c": 80.0,  # N
    "F_s": 104.0,  # N, 1.3 F_c as the presets
    "sigma": 400.0,  # N s/m
    "K_p_w": 6.0,  # N m s/rad: ~700 rad/s on J_1 = 8.5e-3 kg m^2
    "K_i_w": 60.0,  # N m/rad: Tn = 100 ms
    "f_lp": 0.0,  # speed actual value unsmoothed (SINAMICS p1441 default 0 ms)
}

ROTARY = {
    "i_g": 1.0,  # torque motor: direct drive
    "J_L": 0.1,  # kg m^2 at the table
    "K_p_w": 30.0,  # N m s/rad: 300 rad/s on J = 0.102 kg m^2
    "K_i_w": 1500.0,  # N m/rad: Tn = 20 ms
    "tau_max": 15.0,  # N m, below k_T i_max of the FHA-40 motor
    "kv": kv_from_siemens(1.5),
    "speed_feedforward": 1,
    "f_lp": 0.0,  # speed actual value unsmoothed (SINAMICS p1441 default 0 ms)
    # motor-bearing sticking band: the GEISS C's 0.5 rad/s is at the motor of a 1:50 gear
    # (0.01 rad/s at the table); a torque motor's bearing sits at the table, so the table
    # band of machines B/C (1e-3 rad/s) applies
    "w_eps": 1e-3,
}


def linear_axis(**more: float) -> Axis:
    """The non-GEISS linear axis, travel widened to machine coordinates -1.5 .. 0.5 m."""
    ax = with_overrides(GEISS_AXES["X"], {**LINEAR, **more})
    return ax.replace(x_min=-1.5, x_max=0.5)


def rotary_axis(**more: float) -> Axis:
    """The torque-motor rotary table, travel 0 .. 20 rad."""
    ax = with_overrides(GEISS_AXES["C"], {**ROTARY, **more})
    return ax.replace(x_min=0.0, x_max=20.0)


def linear_moves(x0: float = LINEAR_X0, both: bool = True, fresh: bool = False) -> G01Moves:
    """Out and back at two feeds (0.05 and 0.15 m/s, 2 m/s^2); ``both=False`` only forward;
    ``fresh`` other distances and feeds (0.08, 0.12 m/s)."""
    if fresh:
        pts = ((x0 + 0.35, 0.12), (x0 + 0.1, 0.08), (x0 + 0.45, 0.08), (x0 + 0.05, 0.12))
        return G01Moves(pts, 1.5, x0, 0.2)
    if not both:
        pts = ((x0 + 0.1, 0.05), (x0 + 0.25, 0.15), (x0 + 0.35, 0.05), (x0 + 0.5, 0.15))
        return G01Moves(pts, 2.0, x0, 0.2)
    pts = ((x0 + 0.2, 0.05), (x0 + 0.5, 0.15), (x0 + 0.3, 0.05), (x0, 0.15))
    return G01Moves(pts, 2.0, x0, 0.2)


def rotary_moves(x0: float = ROTARY_X0, fresh: bool = False) -> G01Moves:
    """Rotary out and back at 1 and 3 rad/s, 10 rad/s^2 (``fresh``: 2 and 2.5 rad/s)."""
    if fresh:
        pts = ((x0 + 5.0, 2.5), (x0 + 1.0, 2.0), (x0 + 4.0, 2.0), (x0, 2.5))
        return G01Moves(pts, 8.0, x0, 0.2)
    pts = ((x0 + 2.0, 1.0), (x0 + 8.0, 3.0), (x0 + 6.0, 1.0), (x0, 3.0))
    return G01Moves(pts, 10.0, x0, 0.2)


@dataclass(frozen=True)
class Trace:
    """A recorded servo trace (SI) and the axis it came from."""

    t: np.ndarray
    x_ref: np.ndarray
    measured: dict[str, np.ndarray]
    kind: str
    r: float
    k_T: float


def record(
    axis: Axis, moves: G01Moves, seed: int = 0, t0: float = 12.5, n_position: int = N_POSITION
) -> Trace:
    """Full-model run of ``moves`` sampled at ``DT`` like a servo trace, time stamps from
    ``t0``: position quantised (10 nm scale | 22-bit encoder), speed with 2 um/s | 2e-4 rad/s
    white noise, i_q with 1 % of its peak white noise.

    The setpoint drives the model directly (the NC's interpolator gives the feedforward speed
    in step with the position setpoint), not through a replay of the 2 ms samples, whose
    finite-difference feedforward would lead the position setpoint by half a sample.
    Every signal is taken at the position-controller tick ``k T_x``: record ``k - 1`` (the
    kernel records ``e = x_ref - x_meas`` at its own time, like the states).
    """
    rng = np.random.default_rng(seed)
    base = SolverConfig()
    solver = SolverConfig(n_position=n_position, T_rec=base.T_c * n_position)
    duration = moves.t_end + 0.5
    res = simulate(axis, moves, duration, solver=solver)
    T_x = solver.T_x
    n_skip = round(DT / T_x)
    k = np.arange(n_skip, res.t.size, n_skip)  # ticks k T_x with k >= 1
    tau = k * T_x
    x_ref = moves.sample(tau)[0]
    q = 1e-8 if axis.kind == "linear" else 2.0 * math.pi / 2**22
    i_q = res.i_q[k - 1]
    i_q = i_q + rng.normal(0.0, 0.01 * float(np.max(np.abs(i_q))), i_q.size)
    v_noise = 2e-6 if axis.kind == "linear" else 2e-4
    measured = {
        "x_L": q * np.round(res.x_L[k - 1] / q),
        "e": res.e[k - 1],  # from the quantised measurement already
        "v_L": res.v_L[k - 1] + rng.normal(0.0, v_noise, tau.size),
        "i_q": i_q,
    }
    m = axis.params.motor
    tm = axis.params.two_mass()
    return Trace(tau + t0, x_ref, measured, axis.kind, tm.r, 1.5 * m.p * m.psi_f)


def truth(axis: Axis) -> dict[str, float]:
    """Reduced-model equivalents of the full model: ``m_eq = J_1 / r^2 + m_2``; Coulomb at
    the load ``F_c + guideway F_0 + T_f / r``; viscous ``sigma + c_gw + B_M / r^2``."""
    P = axis.params
    tm = P.two_mass()
    F_0 = P.guideway.F_0 if P.guideway is not None else 0.0
    c_gw = P.guideway.c_gw if P.guideway is not None else 0.0
    return {
        "kv": axis.config.position.kv,
        "ff": float(axis.config.position.speed_feedforward),
        "m_eq": tm.J_1 / tm.r**2 + tm.m_2,
        "F_c": P.friction.F_c + F_0 + P.bearing.T_f / tm.r,
        "sigma": P.friction.sigma + c_gw + P.bearing.B_M / tm.r**2,
    }
