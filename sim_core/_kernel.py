"""The one jitted multi-rate loop: all axes of a run, stepped together.

Private: :func:`sim_core.simulation.simulate` validates and packs the inputs. Rates: plant and
current control every ``T_c`` (with ``n_sub`` plant sub-steps), speed control every
``n_speed`` periods, position control every ``n_position`` periods. Integration: d/q currents
by the trapezoidal rule (the 2x2 system solved exactly, so the electrical energy balance holds
per step), mechanics by semi-implicit Euler with spring, friction and the gantry coupling
from the start of the step; friction enters through its secant ``F(v) / v``, implicitly.

numba's on-disk cache (``cache=True``) is keyed on this file's modification time only, not
on the jitted helpers it calls from other modules; so that an edited helper is never run
from a stale compiled kernel, importing this module bumps this file's time when a helper
module is newer (:func:`_invalidate_stale_cache`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numba import njit

from ._arrays import DIVERGED_STATES, N_SIG, SIGNALS, AxisArrays, SolverArrays
from .control import current_references, current_step, pi_step
from .friction import coulomb_secant, gms_step, stribeck_secant
from .mechanics import screw_stiffness_at
from .pmsm import electrical_step, pwm_voltages, torque

__all__ = ["DIVERGED_STATES", "N_SIG", "SIGNALS", "AxisArrays", "SolverArrays", "run"]

_HELPERS = ("control.py", "friction.py", "mechanics.py", "pmsm.py", "transforms.py")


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


@njit(cache=True)
def _quantise(x: float, q: float) -> float:
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@njit(cache=True)
def _table(t: float, tt: np.ndarray, vv: np.ndarray) -> float:
    """Piecewise-linear breakpoint table, held beyond its ends (duplicate times = steps)."""
    n = tt.shape[0]
    if t <= tt[0]:
        return vv[0]
    if t >= tt[n - 1]:
        return vv[n - 1]
    j = np.searchsorted(tt, t, side="right") - 1
    h = tt[j + 1] - tt[j]
    if h <= 0.0:
        return vv[j + 1]
    return vv[j] + (vv[j + 1] - vv[j]) * (t - tt[j]) / h


@njit(cache=True)
def _spring(delta: float, ddot: float, k: float, d: float, b: float) -> tuple[float, float]:
    """Spring + damper force over a dead band of total width ``b``; returns (F, dead-band
    deflection used by the spring)."""
    half = 0.5 * b
    if delta > half:
        de = delta - half
    elif delta < -half:
        de = delta + half
    else:
        return 0.0, 0.0
    return k * de + d * ddot, de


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

    ``x_ref, v_ref, a_ref``: setpoint per position period, shape ``(n_position_samples, n)``.
    ``tabM_*`` / ``tabL_*``: load breakpoint tables per axis ``(n, m)``: times and values of a
    motor-shaft torque (N m) and of a load force (N | N m). ``tau_exc``: extra torque setpoint
    per speed period ``(n_w, n)``, a single row means none. ``status`` 0 = fine, 1 = diverged.
    """
    n = P.R_s.shape[0]
    T_c = Sv.T_c
    h = T_c / Sv.n_sub
    T_w = T_c * Sv.n_speed
    # states
    i_d = np.zeros(n)
    i_q = np.zeros(n)
    th = theta0.copy()
    w = np.zeros(n)
    x = x0.copy()
    v = np.zeros(n)
    # controller states
    I_d = np.zeros(n)
    I_q = np.zeros(n)
    I_w = np.zeros(n)
    w_f = np.zeros(n)
    th_prev = np.zeros(n)
    for a in range(n):
        th_prev[a] = _quantise(th[a], P.q_M[a])
    w_pos = np.zeros(n)
    w_r = np.zeros(n)
    tau_ff = np.zeros(n)
    tau_ref = np.zeros(n)
    e_pos = np.zeros(n)
    xr = np.zeros(n)
    i_d_ref = np.zeros(n)
    i_q_ref = np.zeros(n)
    u_d = np.zeros(n)
    u_q = np.zeros(n)
    ud_p = np.zeros(n)
    uq_p = np.zeros(n)
    x_meas = np.zeros(n)
    # per-substep forces
    F_k = np.zeros(n)
    F_cp = np.zeros(n)
    Ff = np.zeros(n)
    tf = np.zeros(n)
    tau = np.zeros(n)
    # energies
    E_el = np.zeros(n)
    E_cu = np.zeros(n)
    E_loss = np.zeros(n)
    E_ext = np.zeros(n)
    F_m = np.zeros(n)  # drive-train force on the motor side (times r: torque)
    F_23 = np.zeros(n)
    y = np.zeros((n, 2))  # chain masses 2, 3: positions and speeds (load units)
    vy = np.zeros((n, 2))
    for a in range(n):
        y[a, 0] = x0[a]
        y[a, 1] = x0[a]
    k_now = P.k.copy()  # drive-train stiffness now (varies with x if L_S > 0)
    k_ch = P.k_ch.copy()
    gF = np.zeros(P.gms_k.shape)
    gstick = np.ones(P.gms_k.shape)
    status = np.zeros(4, dtype=np.int64)
    n_rec = out.shape[0]
    rec = 0
    n_exc = tau_exc.shape[0]
    for kk in range(Sv.n_steps):
        t = kk * T_c
        # ---- position control -------------------------------------------------------
        if kk % Sv.n_position == 0:
            j = kk // Sv.n_position
            for a in range(n):
                if P.direct[a] > 0.0:
                    x_meas[a] = _quantise(x[a], P.q_L[a])
                else:
                    x_meas[a] = P.r[a] * _quantise(th[a], P.q_M[a])
            for a in range(n):
                xr[a] = x_ref[j, a]
                e_pos[a] = xr[a] - x_meas[P.pos_src[a]]
                w_pos[a] = P.kv[a] * e_pos[a] / P.r[a]
        # ---- speed control ----------------------------------------------------------
        if kk % Sv.n_speed == 0:
            jw = kk // Sv.n_speed
            # feedforward from the setpoint interpolated at the speed rate (fine interpolation)
            j = kk // Sv.n_position
            frac = (kk % Sv.n_position) / Sv.n_position
            for a in range(n):
                v_ff = v_ref[j, a] + frac * (v_ref[j + 1, a] - v_ref[j, a])
                a_ff = a_ref[j, a] + frac * (a_ref[j + 1, a] - a_ref[j, a])
                w_cmd = w_pos[a] + P.ff_v[a] * v_ff / P.r[a]
                w_cmd = min(max(w_cmd, -P.w_max[a]), P.w_max[a])
                tau_ff[a] = P.ff_t[a] * P.J_eq[a] * a_ff / P.r[a]
                thq = _quantise(th[a], P.q_M[a])
                w_raw = (thq - th_prev[a]) / T_w if kk > 0 else 0.0
                th_prev[a] = thq
                w_f[a] += P.a_lp[a] * (w_raw - w_f[a])
                dw = P.a_ramp[a] * T_w
                w_r[a] = min(max(w_cmd, w_r[a] - dw), w_r[a] + dw)
                exc = tau_exc[jw, a] if n_exc > 1 else 0.0
                lim = P.tau_max[a]
                tau_ref[a], I_w[a] = pi_step(
                    w_r[a] - w_f[a],
                    I_w[a] + tau_ff[a] + exc,
                    P.K_p_w[a],
                    P.K_i_w[a],
                    T_w,
                    -lim,
                    lim,
                )
                I_w[a] -= tau_ff[a] + exc
                i_d_ref[a], i_q_ref[a] = current_references(
                    tau_ref[a],
                    P.p[a] * w_f[a],
                    P.psi_f[a],
                    P.L_d[a],
                    P.L_q[a],
                    P.p[a],
                    P.u_max[a],
                    P.i_max[a],
                    P.fw[a] > 0.0,
                )
        # ---- current control (every period) -----------------------------------------
        for a in range(n):
            u_d[a], u_q[a], I_d[a], I_q[a] = current_step(
                i_d_ref[a],
                i_q_ref[a],
                i_d[a],
                i_q[a],
                I_d[a],
                I_q[a],
                P.p[a] * w_f[a],
                P.R_s[a],
                P.L_d[a],
                P.L_q[a],
                P.psi_f[a],
                P.alpha_c[a],
                P.u_max[a],
                T_c,
            )
        # ---- plant ------------------------------------------------------------------
        for s in range(Sv.n_sub):
            ts = t + s * h
            for a in range(n):
                ud = u_d[a]
                uq = u_q[a]
                if Sv.pwm > 0:
                    ud, uq = pwm_voltages(ud, uq, P.p[a] * th[a], P.u_dc[a], ts, Sv.f_pwm)
                ud_p[a] = ud
                uq_p[a] = uq
                i_d[a], i_q[a], id_m, iq_m = electrical_step(
                    i_d[a],
                    i_q[a],
                    ud,
                    uq,
                    P.p[a] * w[a],
                    P.R_s[a],
                    P.L_d[a],
                    P.L_q[a],
                    P.psi_f[a],
                    h,
                )
                # torque of the mid-step currents drives the mechanics over this sub-step
                tau[a] = torque(id_m, iq_m, P.psi_f[a], P.L_d[a], P.L_q[a], P.p[a])
                E_el[a] += h * 1.5 * (ud * id_m + uq * iq_m)
                E_cu[a] += h * 1.5 * P.R_s[a] * (id_m**2 + iq_m**2)
            # forces from the states at the start of the sub-step
            for a in range(n):
                if P.L_S[a] > 0.0 and P.rigid[a] <= 0.0:
                    # screw stiffness follows the nut along the clamped screw
                    kS = screw_stiffness_at(P.k_S[a], P.L_S[a], P.x_S0[a] + x[a])
                    k_ch[a, 1] = kS
                    k_now[a] = 1.0 / (1.0 / P.k_12[a] + 1.0 / kS + 1.0 / P.k_Mn[a])
            for a in range(n):
                if P.rigid[a] > 0.0:
                    F_k[a] = 0.0
                    F_m[a] = 0.0
                elif P.n_mid[a] == 2:
                    # four-mass chain: belt k_12, screw k_23, nut k_34 (with the play)
                    F_m[a] = P.k_ch[a, 0] * (P.r[a] * th[a] - y[a, 0]) + P.d_ch[a, 0] * (
                        P.r[a] * w[a] - vy[a, 0]
                    )
                    F_23[a] = k_ch[a, 1] * (y[a, 0] - y[a, 1]) + P.d_ch[a, 1] * (
                        vy[a, 0] - vy[a, 1]
                    )
                    F_k[a], _ = _spring(
                        y[a, 1] - x[a], vy[a, 1] - v[a], P.k_ch[a, 2], P.d_ch[a, 2], P.b[a]
                    )
                else:
                    F_k[a], _ = _spring(
                        P.r[a] * th[a] - x[a], P.r[a] * w[a] - v[a], k_now[a], P.d[a], P.b[a]
                    )
                    F_m[a] = F_k[a]
            for a in range(n):
                q = P.partner[a]
                if q >= 0:
                    F_cp[a] = P.k_cpl[a] * (x[a] - x[q]) + P.d_cpl[a] * (v[a] - v[q])
                else:
                    F_cp[a] = 0.0
            for a in range(n):
                tau_L = _table(ts, tabM_t[a], tabM_v[a])
                F_L = _table(ts, tabL_t[a], tabL_v[a])
                r = P.r[a]
                w_old = w[a]
                v_old = v[a]
                T_b = P.T_f[a] + P.k_Td[a] * abs(F_k[a])  # eq. 3-50
                c_M = coulomb_secant(w_old, T_b, P.B_M[a], P.w_eps[a])
                n_g = P.gms_n[a]
                if n_g > 0:
                    # GMS: element forces from the last step act explicitly, viscous implicitly
                    F_g = 0.0
                    for i in range(n_g):
                        F_g += gF[a, i]
                if P.rigid[a] > 0.0:
                    # one body: load friction and forces reflected to the motor shaft
                    J = P.J_eq[a]
                    if n_g > 0:
                        c_L = P.sigma[a]
                    else:
                        F_g = 0.0
                        c_L = stribeck_secant(
                            r * w_old,
                            P.F_c[a],
                            P.F_s[a],
                            P.v_s[a],
                            P.delta[a],
                            P.sigma[a],
                            P.v_eps[a],
                        )
                    drive = tau[a] - tau_L - r * (F_L + F_cp[a] + F_g)
                    w[a] = (w_old + h / J * drive) / (1.0 + h * (c_M + c_L * r * r) / J)
                    v[a] = r * w[a]
                else:
                    J = P.J_1[a]
                    w[a] = (w_old + h / J * (tau[a] - tau_L - r * F_m[a])) / (1.0 + h * c_M / J)
                    m = P.m_2[a]
                    if n_g > 0:
                        c_L = P.sigma[a]
                    else:
                        F_g = 0.0
                        c_L = stribeck_secant(
                            v_old,
                            P.F_c[a],
                            P.F_s[a],
                            P.v_s[a],
                            P.delta[a],
                            P.sigma[a],
                            P.v_eps[a],
                        )
                    v[a] = (v_old + h / m * (F_k[a] - F_L - F_cp[a] - F_g)) / (1.0 + h * c_L / m)
                if n_g > 0:
                    s_v = P.F_c[a] + (P.F_s[a] - P.F_c[a]) * math.exp(
                        -((abs(v[a]) / P.v_s[a]) ** P.delta[a])
                    )
                    gms_step(
                        gF[a],
                        gstick[a],
                        P.gms_k[a],
                        P.gms_alpha[a],
                        n_g,
                        v[a],
                        v_old,
                        s_v,
                        P.gms_C[a],
                        h,
                    )
                tf[a] = c_M * w[a]
                Ff[a] = c_L * v[a] + F_g
                # energy bookkeeping with the mid-step speeds the semi-implicit step implies
                w_m = 0.5 * (w[a] + w_old)
                v_m = 0.5 * (v[a] + v_old)
                E_loss[a] += h * (tf[a] * w_m + Ff[a] * v_m)
                if P.n_mid[a] == 2 and P.rigid[a] <= 0.0:
                    y0o, y1o = vy[a, 0], vy[a, 1]
                    vy[a, 0] = y0o + h / P.m_mid[a, 0] * (F_m[a] - F_23[a])
                    vy[a, 1] = y1o + h / P.m_mid[a, 1] * (F_23[a] - F_k[a])
                    y0m = 0.5 * (y0o + vy[a, 0])
                    y1m = 0.5 * (y1o + vy[a, 1])
                    E_loss[a] += h * P.d_ch[a, 0] * (r * w_old - y0o) * (r * w_m - y0m)
                    E_loss[a] += h * P.d_ch[a, 1] * (y0o - y1o) * (y0m - y1m)
                    if F_k[a] != 0.0:
                        E_loss[a] += h * P.d_ch[a, 2] * (y1o - v_old) * (y1m - v_m)
                    y[a, 0] += h * vy[a, 0]
                    y[a, 1] += h * vy[a, 1]
                elif P.rigid[a] <= 0.0 and F_k[a] != 0.0:
                    E_loss[a] += h * P.d[a] * (r * w_old - v_old) * (r * w_m - v_m)
                E_ext[a] += h * (tau_L * w_m + F_L * v_m)
                q = P.partner[a]
                if q >= 0:
                    # half the coupling damper loss on each side
                    E_loss[a] += h * 0.5 * P.d_cpl[a] * (v_old - v[q]) ** 2
                th[a] += h * w[a]
                if P.rigid[a] > 0.0:
                    x[a] = r * th[a]
                else:
                    x[a] += h * v[a]
        # ---- divergence guard ---------------------------------------------------------
        for a in range(n):
            code = 0
            i_lim = 20.0 * P.i_max[a]
            if not abs(i_d[a]) < i_lim:
                code = 1
            elif not abs(i_q[a]) < i_lim:
                code = 2
            elif not abs(w[a]) < 5.0 * P.w_max[a]:
                code = 3
            elif not abs(v[a]) < 5.0 * P.w_max[a] * P.r[a]:
                code = 4
            elif not abs(P.r[a] * th[a] - x[a]) < 0.1:
                code = 5
            if code > 0:
                status[0] = 1
                status[1] = kk
                status[2] = a
                status[3] = code
                return status
        # ---- record (state at the end of period kk, i.e. at t + T_c) ---------------------
        if (kk + 1) % Sv.n_dec == 0 and rec < n_rec:
            for a in range(n):
                o = out[rec, a]
                o[0] = xr[a]
                o[1] = x[a]
                o[2] = P.r[a] * th[a]
                o[3] = e_pos[a]
                o[4] = w[a]
                o[5] = v[a]
                o[6] = i_d[a]
                o[7] = i_q[a]
                o[8] = ud_p[a]
                o[9] = uq_p[a]
                o[10] = tau[a]
                o[11] = tau_ref[a]
                o[12] = w_r[a]
                o[13] = w_f[a]
                o[14] = Ff[a]
                o[15] = tf[a]
                o[16] = F_k[a]
                o[17] = F_cp[a]
                o[18] = E_el[a]
                o[19] = E_cu[a]
                o[20] = E_loss[a]
                o[21] = E_ext[a]
                de = P.r[a] * th[a] - x[a]
                if P.rigid[a] > 0.0:
                    e_spring = 0.0
                elif P.n_mid[a] == 2:
                    _, dde = _spring(y[a, 1] - x[a], 0.0, P.k_ch[a, 2], 0.0, P.b[a])
                    e_spring = 0.5 * (
                        P.k_ch[a, 0] * (P.r[a] * th[a] - y[a, 0]) ** 2
                        + k_ch[a, 1] * (y[a, 0] - y[a, 1]) ** 2
                        + P.k_ch[a, 2] * dde * dde
                        + P.m_mid[a, 0] * vy[a, 0] ** 2
                        + P.m_mid[a, 1] * vy[a, 1] ** 2
                    )
                else:
                    _, dde = _spring(de, 0.0, k_now[a], 0.0, P.b[a])
                    e_spring = 0.5 * k_now[a] * dde * dde
                e_c = 0.0
                q = P.partner[a]
                if q >= 0:
                    # half the coupling spring energy on each side
                    e_c = 0.25 * P.k_cpl[a] * (x[a] - x[q]) ** 2
                if P.rigid[a] > 0.0:
                    e_kin = 0.5 * P.J_eq[a] * w[a] ** 2
                else:
                    e_kin = 0.5 * P.J_1[a] * w[a] ** 2 + 0.5 * P.m_2[a] * v[a] ** 2
                o[22] = (
                    e_kin
                    + e_spring
                    + e_c
                    + 0.75 * (P.L_d[a] * i_d[a] ** 2 + P.L_q[a] * i_q[a] ** 2)
                )
                for i in range(P.gms_n[a]):
                    # elastic energy held in the sticking Maxwell-slip elements
                    o[22] += 0.5 * gF[a, i] ** 2 / P.gms_k[a, i]
            rec += 1
    return status
