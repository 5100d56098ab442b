"""The one jitted multi-rate loop: the axes of a run, stepped together where they are coupled.

Private: :func:`sim_core.simulation.simulate` validates and packs the inputs. Rates: plant and
current control every ``T_c`` (with ``n_sub`` plant sub-steps), speed control every
``n_speed`` periods, position control every ``n_position`` periods. Integration: d/q currents
by the trapezoidal rule (the 2x2 system solved exactly, so the electrical energy balance holds
per step), mechanics by semi-implicit Euler with spring, friction and the gantry coupling
from the start of the step; friction enters through its secant ``F(v) / v``, implicitly.

The loop only sequences and stores: each equation is a step function of its subsystem
(:mod:`sim_core.pmsm`, :mod:`sim_core.control`, :mod:`sim_core._plant` over
:mod:`sim_core.mechanics` and :mod:`sim_core.friction`), each axis's mechanics chosen by its
``kind`` code (``RIGID``, ``TWO_MASS``, ``FOUR_MASS``), each signal stored through its
``SIG_*`` column.

Speed: axes interact only through the gantry beam and the shared position measurement, so
:func:`run` steps each uncoupled axis on its own and each gantry pair together
(:func:`_run_group`). Inside a group the parameters are scalars (:class:`~sim_core._pack.
AxisConst`) and the states are tuples of scalars, i.e. registers, not arrays; the rates and
the recording decimation are counters (no integer division per step), the load tables are
read with a cursor that only moves forward (not at all when they hold one value). Two
shortcuts skip work whose result is known to the bit: the Stribeck ``exp`` where the curve
is flat (``AxisConst.u_flat``) and the current PI's ``sqrt`` and anti-windup division inside
the voltage circle (``AxisConst.u_lin2``). So the arithmetic is the same, operation for
operation, as the all-axes loop it replaced: ``tests/sim_core/test_kernel_equivalence.py``
holds it bit for bit, ``tests/sim_core/test_kernel_fast_paths.py`` the shortcuts.

numba's on-disk cache (``cache=True``) is keyed on this file's modification time only, not
on the jitted helpers it calls from other modules (nor the constants it reads); so that an
edited helper is never run from a stale compiled kernel, importing this module bumps this
file's time when a helper module is newer (:func:`_invalidate_stale_cache`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numba import njit

from ._arrays import (
    DIV_I_D,
    DIV_I_Q,
    DIV_SPRING,
    DIV_V_L,
    DIV_W_M,
    DIVERGED_STATES,
    FOUR_MASS,
    N_SIG,
    SIG_E,
    SIG_E_CU,
    SIG_E_EL,
    SIG_E_EXT,
    SIG_E_LOSS,
    SIG_E_STORED,
    SIG_F_A,
    SIG_F_C,
    SIG_F_F,
    SIG_I_D,
    SIG_I_Q,
    SIG_TAU_F,
    SIG_TAU_M,
    SIG_TAU_REF,
    SIG_U_D,
    SIG_U_Q,
    SIG_V_L,
    SIG_W_M,
    SIG_W_MEAS,
    SIG_W_REF,
    SIG_X_L,
    SIG_X_M,
    SIG_X_REF,
    SIGNALS,
    AxisArrays,
    SolverArrays,
)
from ._pack import AxisConst, axis_const
from ._plant import coupling_force, mechanics_substep, stored_energy, train_forces
from .control import current_references, current_step, pi_step
from .friction import gms_advance, gms_force
from .pmsm import electrical_step, pwm_voltages, torque

__all__ = ["DIVERGED_STATES", "N_SIG", "SIGNALS", "AxisArrays", "SolverArrays", "run"]

_HELPERS = (
    "_arrays.py",
    "_pack.py",
    "_plant.py",
    "control.py",
    "friction.py",
    "mechanics.py",
    "pmsm.py",
    "transforms.py",
)


def _invalidate_stale_cache() -> None:
    """Make numba recompile the kernel when a module it calls into changed after it."""
    here = Path(__file__)
    try:
        newest = max((here.parent / name).stat().st_mtime for name in _HELPERS)
        if newest > here.stat().st_mtime:
            os.utime(here, (newest, newest))
    except OSError:
        pass  # read-only install: caches there are built from one consistent source


_invalidate_stale_cache()

# Per-axis state tuples (floats) that the group loop carries:
#   mech (_plant.mechanics_substep): theta_M, w_M, x_L, v_L, y_2, y_3, v_2, v_3
#   ctl: i_d, i_q, I_d, I_q, I_w, w_f, th_prev, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, u_d, u_q
#   sub (what the last sub-step applied): k_now, F_a, F_m, F_23, F_cp, F_f, tau_f, tau_M,
#        u_d, u_q (as applied: PWM), E_el, E_cu, E_loss, E_ext
# (i_d, i_q: currents; I_*: integrators; w_f: filtered speed; th_prev: last quantised angle;
# w_pos: position-controller output; w_r: ramped speed setpoint; y_2.., v_2..: four-mass chain)


@njit(cache=True, inline="always")
def _quantise(x: float, q: float) -> float:
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@njit(cache=True, inline="always")
def _measured_position(c: AxisConst, theta_M: float, x_L: float) -> float:
    """Position the loop closes on: the linear scale (resolution ``q_L``) if ``direct``,
    else the motor encoder (``q_M``) seen at the load, m | rad."""
    if c.direct > 0.0:
        return _quantise(x_L, c.q_L)
    return c.r * _quantise(theta_M, c.q_M)


@njit(cache=True, inline="always")
def _table(t: float, tt: np.ndarray, vv: np.ndarray, j: int) -> tuple[float, int]:
    """Piecewise-linear breakpoint table, held beyond its ends (duplicate times = steps);
    ``j`` is a cursor (``tt[j] <= t``) for times that never decrease. Returns the value and
    the cursor."""
    n = tt.shape[0]
    if t <= tt[0]:
        return vv[0], j
    if t >= tt[n - 1]:
        return vv[n - 1], j
    while tt[j + 1] <= t:
        j += 1
    h = tt[j + 1] - tt[j]
    if h <= 0.0:
        return vv[j + 1], j
    return vv[j] + (vv[j + 1] - vv[j]) * (t - tt[j]) / h, j


@njit(cache=True, inline="always")
def _ctl_init(c: AxisConst, theta_M: float) -> tuple:
    z = 0.0
    return (z, z, z, z, z, z, _quantise(theta_M, c.q_M), z, z, z, z, z, z, z)


@njit(cache=True, inline="always")
def _speed_control(
    c: AxisConst, ctl: tuple, theta_M: float, w_pos: float, v_ff: float, a_ff: float,
    exc: float, first: bool, T_w: float,
) -> tuple:  # fmt: skip
    """Speed PI with the setpoint ramp, measurement low-pass and feedforward, then the
    current references (:func:`~sim_core.control.pi_step`,
    :func:`~sim_core.control.current_references`); returns the updated ``ctl``."""
    i_d, i_q, I_d, I_q, I_w, w_f, th_prev, _, w_r, _, _, _, u_d, u_q = ctl
    w_cmd = w_pos + c.ff_v * v_ff / c.r
    w_cmd = min(max(w_cmd, -c.w_max), c.w_max)
    tau_ff = c.ff_t * c.J_eq * a_ff / c.r
    thq = _quantise(theta_M, c.q_M)
    w_raw = 0.0 if first else (thq - th_prev) / T_w
    w_f += c.a_lp * (w_raw - w_f)
    dw = c.a_ramp * T_w
    w_r = min(max(w_cmd, w_r - dw), w_r + dw)
    lim = c.tau_max
    tau_ref, I_w = pi_step(w_r - w_f, I_w + tau_ff + exc, c.K_p_w, c.K_i_w, T_w, -lim, lim)
    I_w -= tau_ff + exc
    i_d_ref, i_q_ref = current_references(
        tau_ref, c.p * w_f, c.psi_f, c.L_d, c.L_q, c.p, c.u_max, c.i_max, c.fw
    )
    return (i_d, i_q, I_d, I_q, I_w, w_f, thq, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, u_d, u_q)


@njit(cache=True, inline="always")
def _current_control(c: AxisConst, ctl: tuple, T_c: float) -> tuple:
    """d/q current PI (:func:`~sim_core.control.current_step`); returns the updated ``ctl``.

    ``tests/sim_core/test_kernel_fast_paths.py`` holds the linear branch to ``current_step``."""
    i_d, i_q, I_d, I_q, I_w, w_f, th_prev, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, _, _ = ctl
    w_e = c.p * w_f
    # inside the voltage circle (with a margin for the rounding of the squares) the PI is
    # linear: current_step's own arithmetic there, without its sqrt and the anti-windup
    # division (it adds exactly 0 then), so the result is the same to the bit
    kp_d = c.alpha_c * c.L_d
    kp_q = c.alpha_c * c.L_q
    k_i = c.alpha_c * c.R_s
    e_d = i_d_ref - i_d
    e_q = i_q_ref - i_q
    vd = kp_d * e_d + I_d - w_e * c.L_q * i_q
    vq = kp_q * e_q + I_q + w_e * (c.L_d * i_d + c.psi_f)
    if vd * vd + vq * vq < c.u_lin2:
        u_d = vd
        u_q = vq
        I_d += T_c * k_i * (e_d + 0.0)
        I_q += T_c * k_i * (e_q + 0.0)
    else:
        u_d, u_q, I_d, I_q = current_step(
            i_d_ref, i_q_ref, i_d, i_q, I_d, I_q, w_e, c.R_s, c.L_d, c.L_q, c.psi_f,
            c.alpha_c, c.u_max, T_c,
        )  # fmt: skip
    return (i_d, i_q, I_d, I_q, I_w, w_f, th_prev, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, u_d, u_q)


@njit(cache=True, inline="always")
def _electrical(
    c: AxisConst, ctl: tuple, sub: tuple, mech: tuple, ts: float, h: float, pwm: bool,
    f_pwm: float,
) -> tuple[tuple, tuple]:  # fmt: skip
    """The inverter's voltage (averaged or PWM at ``ts``), one trapezoidal current step
    (:func:`~sim_core.pmsm.electrical_step`) and the torque of the mid-step currents; then
    the drive-train forces from the states at the start of the sub-step
    (:func:`~sim_core._plant.train_forces`). Returns ``(ctl, sub)``."""
    i_d, i_q, I_d, I_q, I_w, w_f, th_prev, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, u_d, u_q = ctl
    k_now, _, _, _, F_cp, Ff, tf, _, _, _, E_el, E_cu, E_loss, E_ext = sub
    th, w, x, v, y_2, y_3, v_2, v_3 = mech
    ud = u_d
    uq = u_q
    if pwm:
        ud, uq = pwm_voltages(ud, uq, c.p * th, c.u_dc, ts, f_pwm)
    i_d, i_q, id_m, iq_m = electrical_step(
        i_d, i_q, ud, uq, c.p * w, c.R_s, c.L_d, c.L_q, c.psi_f, h
    )
    tau = torque(id_m, iq_m, c.psi_f, c.L_d, c.L_q, c.p)
    E_el += h * 1.5 * (ud * id_m + uq * iq_m)
    E_cu += h * 1.5 * c.R_s * (id_m**2 + iq_m**2)
    k_now, F_a, F_m, F_23 = train_forces(c, th, w, x, v, y_2, y_3, v_2, v_3, k_now)
    ctl = (i_d, i_q, I_d, I_q, I_w, w_f, th_prev, w_pos, w_r, tau_ref, i_d_ref, i_q_ref, u_d, u_q)
    sub = (k_now, F_a, F_m, F_23, F_cp, Ff, tf, tau, ud, uq, E_el, E_cu, E_loss, E_ext)
    return ctl, sub


@njit(cache=True, inline="always")
def _mechanics(
    c: AxisConst, g: tuple, mech: tuple, sub: tuple, tau_L: float, F_L: float, F_cp: float,
    v_q: float, h: float,
) -> tuple[tuple, tuple]:  # fmt: skip
    """:func:`~sim_core._plant.mechanics_substep` on the state tuples, with the Maxwell-slip
    elements ``g = (F_el, stick, k, alpha)`` if the axis has them; returns ``(mech, sub)``."""
    k_now, F_a, F_m, F_23, _, _, _, tau, ud, uq, E_el, E_cu, E_loss, E_ext = sub
    v_old = mech[3]
    n_g = c.gms_n
    F_g = 0.0
    if n_g > 0:
        F_g = gms_force(g[0], n_g)
    mech, tf, Ff, E_loss, E_ext = mechanics_substep(
        c, F_g, mech, tau, tau_L, F_L, F_a, F_m, F_23, F_cp, v_q, E_loss, E_ext, h
    )
    if n_g > 0:
        # the elements follow the new speed (nothing in the step reads them after F_g)
        gms_advance(
            g[0], g[1], g[2], g[3], n_g, mech[3], v_old, c.F_c, c.F_s, c.v_s, c.delta,
            c.gms_C, h,
        )  # fmt: skip
    return mech, (k_now, F_a, F_m, F_23, F_cp, Ff, tf, tau, ud, uq, E_el, E_cu, E_loss, E_ext)


@njit(cache=True, inline="always")
def _diverged(c: AxisConst, ctl: tuple, mech: tuple) -> int:
    """Code of the first state beyond its bound (``DIVERGED_STATES``), 0 if none."""
    i_d = ctl[0]
    i_q = ctl[1]
    th, w, x, v = mech[0], mech[1], mech[2], mech[3]
    if not abs(i_d) < c.i_lim:
        return DIV_I_D
    if not abs(i_q) < c.i_lim:
        return DIV_I_Q
    if not abs(w) < c.w_lim:
        return DIV_W_M
    if not abs(v) < c.v_lim:
        return DIV_V_L
    if not abs(c.r * th - x) < 0.1:
        return DIV_SPRING
    return 0


@njit(cache=True, inline="always")
def _record(
    o: np.ndarray, c: AxisConst, ctl: tuple, mech: tuple, sub: tuple, g: tuple,
    x_ref_now: float, x_meas: float, x_q: float,
) -> None:  # fmt: skip
    """Write one record of one axis into ``o`` (its ``N_SIG`` row): the states now, the
    setpoint ``x_ref_now`` and the following error against the measurement ``x_meas`` that
    closes its loop; ``x_q`` is the gantry partner's position (beam energy)."""
    i_d, i_q, _, _, _, w_f, _, _, w_r, tau_ref, _, _, _, _ = ctl
    k_now, F_a, _, _, F_cp, Ff, tf, tau, ud, uq, E_el, E_cu, E_loss, E_ext = sub
    th, w, x, v = mech[0], mech[1], mech[2], mech[3]
    o[SIG_X_REF] = x_ref_now
    o[SIG_X_L] = x
    o[SIG_X_M] = c.r * th
    o[SIG_E] = x_ref_now - x_meas
    o[SIG_W_M] = w
    o[SIG_V_L] = v
    o[SIG_I_D] = i_d
    o[SIG_I_Q] = i_q
    o[SIG_U_D] = ud
    o[SIG_U_Q] = uq
    o[SIG_TAU_M] = tau
    o[SIG_TAU_REF] = tau_ref
    o[SIG_W_REF] = w_r
    o[SIG_W_MEAS] = w_f
    o[SIG_F_F] = Ff
    o[SIG_TAU_F] = tf
    o[SIG_F_A] = F_a
    o[SIG_F_C] = F_cp
    o[SIG_E_EL] = E_el
    o[SIG_E_CU] = E_cu
    o[SIG_E_LOSS] = E_loss
    o[SIG_E_EXT] = E_ext
    e_mech = stored_energy(c, mech, k_now)
    # half the coupling spring energy on each side
    e_c = 0.25 * c.k_cpl * (x - x_q) ** 2 if c.coupled else 0.0
    o[SIG_E_STORED] = e_mech + e_c + 0.75 * (c.L_d * i_d**2 + c.L_q * i_q**2)
    gF, _, g_k, _ = g
    for i in range(c.gms_n):
        # elastic energy held in the sticking Maxwell-slip elements
        o[SIG_E_STORED] += 0.5 * gF[i] ** 2 / g_k[i]


@njit(cache=True)
def _run_group(
    P: AxisArrays,
    Sv: SolverArrays,
    a0: int,
    a1: int,
    kk_stop: int,
    x_ref: np.ndarray,
    v_ref: np.ndarray,
    a_ref: np.ndarray,
    tabM_t: np.ndarray,
    tabM_v: np.ndarray,
    tabL_t: np.ndarray,
    tabL_v: np.ndarray,
    tau_exc: np.ndarray,
    theta0: np.ndarray,
    x0: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int, int]:
    """Step axis ``a0`` alone (``a1 = -1``) or the gantry pair ``a0 < a1`` over periods
    ``0 .. min(n_steps, kk_stop + 1) - 1``; fill their columns of ``out``. Returns
    ``(step, axis, state code)`` of the first divergence, ``(-1, -1, 0)`` if none."""
    pair = a1 >= 0
    b1 = a1 if pair else a0  # slot 1's arrays (unused without a pair)
    c0 = axis_const(P, a0)
    c1 = axis_const(P, b1)
    src0 = P.coupling.pos_src[a0]
    src1 = P.coupling.pos_src[b1]
    T_c = Sv.T_c
    n_sub = Sv.n_sub
    h = T_c / n_sub
    T_w = T_c * Sv.n_speed
    n_position = Sv.n_position
    n_speed = Sv.n_speed
    n_dec = Sv.n_dec
    pwm = Sv.pwm > 0
    f_pwm = Sv.f_pwm
    n_exc = tau_exc.shape[0]
    n_rec = out.shape[0]
    Fr = P.friction
    n_el = Fr.gms_k.shape[1]
    g0 = (np.zeros(n_el), np.ones(n_el), Fr.gms_k[a0].copy(), Fr.gms_alpha[a0].copy())
    g1 = (np.zeros(n_el), np.ones(n_el), Fr.gms_k[b1].copy(), Fr.gms_alpha[b1].copy())
    tM0_t, tM0_v, tL0_t, tL0_v = tabM_t[a0], tabM_v[a0], tabL_t[a0], tabL_v[a0]
    tM1_t, tM1_v, tL1_t, tL1_v = tabM_t[b1], tabM_v[b1], tabL_t[b1], tabL_v[b1]
    jM0 = jL0 = jM1 = jL1 = 0
    # a table of one value (no load) is that value at every time: no look-up in the loop
    flatM0, flatL0 = tM0_v.min() == tM0_v.max(), tL0_v.min() == tL0_v.max()
    flatM1, flatL1 = tM1_v.min() == tM1_v.max(), tL1_v.min() == tL1_v.max()
    tau_L0, F_L0, tau_L1, F_L1 = tM0_v[0], tL0_v[0], tM1_v[0], tL1_v[0]
    # states: at rest, springs relaxed (four-mass chain masses at the load position)
    z = 0.0
    th0, x_0, th1, x_1 = theta0[a0], x0[a0], theta0[b1], x0[b1]
    m0 = (th0, z, x_0, z, x_0, x_0, z, z)
    m1 = (th1, z, x_1, z, x_1, x_1, z, z)
    k_init0 = c0.k_S if c0.kind == FOUR_MASS else c0.k
    k_init1 = c1.k_S if c1.kind == FOUR_MASS else c1.k
    s0 = (k_init0, z, z, z, z, z, z, z, z, z, z, z, z, z)
    s1 = (k_init1, z, z, z, z, z, z, z, z, z, z, z, z, z)
    q0 = _ctl_init(c0, th0)
    q1 = _ctl_init(c1, th1)
    w_pos0 = w_pos1 = 0.0
    j_pos = 0  # position period: kk // n_position
    pos_phase = 0  # kk % n_position
    spd_phase = 0  # kk % n_speed
    jw = 0  # speed period: kk // n_speed
    dec_phase = 0  # (kk + 1) % n_dec
    rec = 0
    n_run = min(Sv.n_steps, kk_stop + 1)
    for kk in range(n_run):
        t = kk * T_c
        # ---- position control -------------------------------------------------------
        if pos_phase == 0:
            xm0 = _measured_position(c0, m0[0], m0[2])
            xm1 = _measured_position(c1, m1[0], m1[2]) if pair else xm0
            w_pos0 = c0.kv * (x_ref[j_pos, a0] - (xm0 if src0 == a0 else xm1)) / c0.r
            if pair:
                w_pos1 = c1.kv * (x_ref[j_pos, a1] - (xm1 if src1 == a1 else xm0)) / c1.r
        # ---- speed control ----------------------------------------------------------
        if spd_phase == 0:
            # feedforward from the setpoint interpolated at the speed rate (fine interpolation)
            frac = pos_phase / n_position
            v_ff = v_ref[j_pos, a0] + frac * (v_ref[j_pos + 1, a0] - v_ref[j_pos, a0])
            a_ff = a_ref[j_pos, a0] + frac * (a_ref[j_pos + 1, a0] - a_ref[j_pos, a0])
            exc = tau_exc[jw, a0] if n_exc > 1 else 0.0
            q0 = _speed_control(c0, q0, m0[0], w_pos0, v_ff, a_ff, exc, kk == 0, T_w)
            if pair:
                v_ff = v_ref[j_pos, a1] + frac * (v_ref[j_pos + 1, a1] - v_ref[j_pos, a1])
                a_ff = a_ref[j_pos, a1] + frac * (a_ref[j_pos + 1, a1] - a_ref[j_pos, a1])
                exc = tau_exc[jw, a1] if n_exc > 1 else 0.0
                q1 = _speed_control(c1, q1, m1[0], w_pos1, v_ff, a_ff, exc, kk == 0, T_w)
        # ---- current control (every period) -----------------------------------------
        q0 = _current_control(c0, q0, T_c)
        if pair:
            q1 = _current_control(c1, q1, T_c)
        # ---- plant ------------------------------------------------------------------
        for s in range(n_sub):
            ts = t + s * h
            q0, s0 = _electrical(c0, q0, s0, m0, ts, h, pwm, f_pwm)
            if not flatM0:
                tau_L0, jM0 = _table(ts, tM0_t, tM0_v, jM0)
            if not flatL0:
                F_L0, jL0 = _table(ts, tL0_t, tL0_v, jL0)
            if pair:
                q1, s1 = _electrical(c1, q1, s1, m1, ts, h, pwm, f_pwm)
                if not flatM1:
                    tau_L1, jM1 = _table(ts, tM1_t, tM1_v, jM1)
                if not flatL1:
                    F_L1, jL1 = _table(ts, tL1_t, tL1_v, jL1)
                # the beam from the states at the start of the sub-step
                F_cp0 = coupling_force(m0[2], m0[3], m1[2], m1[3], c0.k_cpl, c0.d_cpl)
                F_cp1 = coupling_force(m1[2], m1[3], m0[2], m0[3], c1.k_cpl, c1.d_cpl)
                v_1 = m1[3]
                m0, s0 = _mechanics(c0, g0, m0, s0, tau_L0, F_L0, F_cp0, v_1, h)
                # (the partner's speed after its step, as the all-axes loop booked it)
                m1, s1 = _mechanics(c1, g1, m1, s1, tau_L1, F_L1, F_cp1, m0[3], h)
            else:
                m0, s0 = _mechanics(c0, g0, m0, s0, tau_L0, F_L0, 0.0, 0.0, h)
        # ---- divergence guard ---------------------------------------------------------
        code = _diverged(c0, q0, m0)
        if code > 0:
            return kk, a0, code
        if pair:
            code = _diverged(c1, q1, m1)
            if code > 0:
                return kk, a1, code
        # ---- rate counters ------------------------------------------------------------
        pos_phase += 1
        if pos_phase == n_position:
            pos_phase = 0
            j_pos += 1
        spd_phase += 1
        if spd_phase == n_speed:
            spd_phase = 0
            jw += 1
        dec_phase += 1
        # ---- record (state at the end of period kk, i.e. at t + T_c) ---------------------
        if dec_phase == n_dec:
            dec_phase = 0
            if rec < n_rec:
                # setpoint and following error at t + T_c too, not at the last position
                # tick: on the position grid these are the values the next tick computes,
                # between ticks the setpoint interpolated linearly (j_pos, pos_phase are
                # now those of period kk + 1)
                frac = pos_phase / n_position
                xr0 = _measured_position(c0, m0[0], m0[2])
                xr1 = _measured_position(c1, m1[0], m1[2]) if pair else xr0
                xn = x_ref[j_pos, a0] + frac * (x_ref[j_pos + 1, a0] - x_ref[j_pos, a0])
                _record(out[rec, a0], c0, q0, m0, s0, g0, xn, xr0 if src0 == a0 else xr1, m1[2])
                if pair:
                    xn = x_ref[j_pos, a1] + frac * (x_ref[j_pos + 1, a1] - x_ref[j_pos, a1])
                    xm = xr1 if src1 == a1 else xr0
                    _record(out[rec, a1], c1, q1, m1, s1, g1, xn, xm, m0[2])
                rec += 1
    return -1, -1, 0


@njit(cache=True)
def _groups(P: AxisArrays) -> np.ndarray:
    """The groups stepped together, ``(a0, a1)`` per row in the order of ``a0``: an axis
    alone (``a1 = -1``) or a gantry pair ``a0 < a1``. (Two independent axes in one loop were
    tried: no faster, the loop is not waiting on one axis's chain of operations.)"""
    partner = P.coupling.partner
    pos_src = P.coupling.pos_src
    n = partner.shape[0]
    out = np.empty((n, 2), dtype=np.int64)
    k = 0
    for a in range(n):
        q = partner[a]
        if pos_src[a] != a and pos_src[a] != q:
            raise ValueError("coupling: a position loop closes on an axis it is not paired to")
        if q < 0 or q > a:
            out[k, 0] = a
            out[k, 1] = q
            k += 1
    return out[:k]


@njit(cache=True)
def _merge(status: np.ndarray, kk: int, axis: int, code: int) -> None:
    """Keep the earliest divergence (the lowest axis first) in ``status``."""
    if code > 0 and (status[0] == 0 or kk < status[1] or (kk == status[1] and axis < status[2])):
        status[0] = 1
        status[1] = kk
        status[2] = axis
        status[3] = code


@njit(cache=True)
def run(
    P: AxisArrays,
    Sv: SolverArrays,
    x_ref: np.ndarray,
    v_ref: np.ndarray,
    a_ref: np.ndarray,
    tabM_t: np.ndarray,
    tabM_v: np.ndarray,
    tabL_t: np.ndarray,
    tabL_v: np.ndarray,
    tau_exc: np.ndarray,
    theta0: np.ndarray,
    x0: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """Step all axes; fill ``out[n_rec, n_axes, N_SIG]``; return ``[status, step, axis, state]``.

    Record ``i`` is taken at the end of period ``(i + 1) n_dec - 1``, i.e. at ``(i + 1) T_rec``;
    states, ``x_ref`` (interpolated linearly between position periods) and the following error
    ``e = x_ref - x_meas`` are their values at that time; controller outputs (``u_d``, ``u_q``,
    ``tau_ref``, ``w_ref``, ``w_meas``) and the sub-step quantities (``tau_M``, forces) are the
    ones held over, or acting in, the step that ends there.

    ``x_ref, v_ref, a_ref``: setpoint per position period, shape ``(n_position_samples, n)``.
    ``tabM_*`` / ``tabL_*``: load breakpoint tables per axis ``(n, m)``: times and values of a
    motor-shaft torque (N m) and of a load force (N | N m). ``tau_exc``: extra torque setpoint
    per speed period ``(n_w, n)``, a single row means none. ``status`` 0 = fine, 1 = diverged
    (``state`` indexes ``DIVERGED_STATES``: the earliest divergence, the lowest axis first).
    """
    status = np.zeros(4, dtype=np.int64)
    kk_stop = Sv.n_steps
    for g in _groups(P):
        kk, axis, code = _run_group(
            P, Sv, g[0], g[1], kk_stop, x_ref, v_ref, a_ref, tabM_t, tabM_v, tabL_t, tabL_v,
            tau_exc, theta0, x0, out,
        )  # fmt: skip
        _merge(status, kk, axis, code)
        if status[0]:
            kk_stop = status[1]  # later groups need only run up to the divergence
    return status


def run_python(
    P: AxisArrays,
    Sv: SolverArrays,
    *arrays: np.ndarray,
) -> np.ndarray:
    """:func:`run` with its loops as plain Python (``.py_func``) and the step functions they
    call jitted, for the equivalence test and the speed ratio; same arguments."""
    group = getattr(_run_group, "py_func", _run_group)
    status = np.zeros(4, dtype=np.int64)
    kk_stop = Sv.n_steps
    for g in _groups(P):
        kk, axis, code = group(P, Sv, int(g[0]), int(g[1]), kk_stop, *arrays)
        _merge(status, kk, axis, code)
        if status[0]:
            kk_stop = int(status[1])
    return status
