"""The one jitted multi-rate loop: all axes of a run, stepped together.

Private: :func:`sim_core.simulation.simulate` validates and packs the inputs. Rates: plant and
current control every ``T_c`` (with ``n_sub`` plant sub-steps), speed control every
``n_speed`` periods, position control every ``n_position`` periods. Integration: d/q currents
by the trapezoidal rule (the 2x2 system solved exactly, so the electrical energy balance holds
per step), mechanics by semi-implicit Euler with spring, friction and the gantry coupling
from the start of the step; friction enters through its secant ``F(v) / v``, implicitly.

The loop only sequences and stores: each equation is a step function of its subsystem
(:mod:`sim_core.pmsm`, :mod:`sim_core.control`, :mod:`sim_core.mechanics`,
:mod:`sim_core.friction`), each axis's mechanics chosen by its ``kind`` code (``RIGID``,
``TWO_MASS``, ``FOUR_MASS``), each signal stored through its ``SIG_*`` column.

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
    RIGID,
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
    TWO_MASS,
    AxisArrays,
    SolverArrays,
)
from ._plant import (
    chain_step,
    coupling_force,
    four_mass_damper_loss,
    four_mass_energy,
    four_mass_forces,
    rigid_step,
    series_stiffness,
    two_mass_damper_loss,
    two_mass_energy,
    two_mass_force,
    two_mass_step,
)
from .control import current_references, current_step, pi_step
from .friction import bearing_secant, gms_advance, gms_force, slide_secant
from .mechanics import screw_stiffness_at
from .pmsm import electrical_step, pwm_voltages, torque

__all__ = ["DIVERGED_STATES", "N_SIG", "SIGNALS", "AxisArrays", "SolverArrays", "run"]

_HELPERS = (
    "_arrays.py",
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


@njit(cache=True)
def _quantise(x: float, q: float) -> float:
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@njit(cache=True)
def _measured_position(
    theta_M: float, x_L: float, r: float, q_M: float, q_L: float, direct: float
) -> float:
    """Position the loop closes on: the linear scale (resolution ``q_L``) if ``direct``,
    else the motor encoder (``q_M``) seen at the load, m | rad."""
    if direct > 0.0:
        return _quantise(x_L, q_L)
    return r * _quantise(theta_M, q_M)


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
    (``state`` indexes ``DIVERGED_STATES``).
    """
    M = P.motor
    T = P.train
    Fr = P.friction
    En = P.encoder
    C = P.control
    Cp = P.coupling
    n = M.R_s.shape[0]
    T_c = Sv.T_c
    h = T_c / Sv.n_sub
    T_w = T_c * Sv.n_speed
    # plant states
    i_d = np.zeros(n)
    i_q = np.zeros(n)
    th = theta0.copy()
    w = np.zeros(n)
    x = x0.copy()
    v = np.zeros(n)
    y_2 = x0.copy()  # four-mass chain: masses 2 and 3, positions and speeds (load units)
    y_3 = x0.copy()
    v_2 = np.zeros(n)
    v_3 = np.zeros(n)
    gF = np.zeros(Fr.gms_k.shape)  # Maxwell-slip element forces
    gstick = np.ones(Fr.gms_k.shape)
    # stiffness of the screw-dependent spring now: two-mass k, four-mass k_23 (varies with
    # the nut position along the clamped screw if L_S > 0)
    k_now = T.k.copy()
    for a in range(n):
        if T.kind[a] == FOUR_MASS:
            k_now[a] = T.k_S[a]
    # controller states
    I_d = np.zeros(n)
    I_q = np.zeros(n)
    I_w = np.zeros(n)
    w_f = np.zeros(n)
    th_prev = np.zeros(n)
    for a in range(n):
        th_prev[a] = _quantise(th[a], En.q_M[a])
    w_pos = np.zeros(n)
    w_r = np.zeros(n)
    tau_ff = np.zeros(n)
    tau_ref = np.zeros(n)
    i_d_ref = np.zeros(n)
    i_q_ref = np.zeros(n)
    u_d = np.zeros(n)
    u_q = np.zeros(n)
    ud_p = np.zeros(n)
    uq_p = np.zeros(n)
    x_meas = np.zeros(n)
    x_rec = np.zeros(n)  # measured position at the record time
    # per-substep forces
    F_a = np.zeros(n)  # drive-train force on the load (axial nut force)
    F_m = np.zeros(n)  # drive-train force on the motor side (times r: torque)
    F_23 = np.zeros(n)  # four-mass screw spring
    F_cp = np.zeros(n)
    Ff = np.zeros(n)
    tf = np.zeros(n)
    tau = np.zeros(n)
    # energies
    E_el = np.zeros(n)
    E_cu = np.zeros(n)
    E_loss = np.zeros(n)
    E_ext = np.zeros(n)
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
                x_meas[a] = _measured_position(
                    th[a], x[a], T.r[a], En.q_M[a], En.q_L[a], En.direct[a]
                )
            for a in range(n):
                e_pos = x_ref[j, a] - x_meas[Cp.pos_src[a]]
                w_pos[a] = C.kv[a] * e_pos / T.r[a]
        # ---- speed control ----------------------------------------------------------
        if kk % Sv.n_speed == 0:
            jw = kk // Sv.n_speed
            # feedforward from the setpoint interpolated at the speed rate (fine interpolation)
            j = kk // Sv.n_position
            frac = (kk % Sv.n_position) / Sv.n_position
            for a in range(n):
                v_ff = v_ref[j, a] + frac * (v_ref[j + 1, a] - v_ref[j, a])
                a_ff = a_ref[j, a] + frac * (a_ref[j + 1, a] - a_ref[j, a])
                w_cmd = w_pos[a] + C.ff_v[a] * v_ff / T.r[a]
                w_cmd = min(max(w_cmd, -M.w_max[a]), M.w_max[a])
                tau_ff[a] = C.ff_t[a] * T.J_eq[a] * a_ff / T.r[a]
                thq = _quantise(th[a], En.q_M[a])
                w_raw = (thq - th_prev[a]) / T_w if kk > 0 else 0.0
                th_prev[a] = thq
                w_f[a] += C.a_lp[a] * (w_raw - w_f[a])
                dw = C.a_ramp[a] * T_w
                w_r[a] = min(max(w_cmd, w_r[a] - dw), w_r[a] + dw)
                exc = tau_exc[jw, a] if n_exc > 1 else 0.0
                lim = C.tau_max[a]
                tau_ref[a], I_w[a] = pi_step(
                    w_r[a] - w_f[a],
                    I_w[a] + tau_ff[a] + exc,
                    C.K_p_w[a],
                    C.K_i_w[a],
                    T_w,
                    -lim,
                    lim,
                )
                I_w[a] -= tau_ff[a] + exc
                i_d_ref[a], i_q_ref[a] = current_references(
                    tau_ref[a],
                    M.p[a] * w_f[a],
                    M.psi_f[a],
                    M.L_d[a],
                    M.L_q[a],
                    M.p[a],
                    M.u_max[a],
                    M.i_max[a],
                    C.fw[a] > 0.0,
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
                M.p[a] * w_f[a],
                M.R_s[a],
                M.L_d[a],
                M.L_q[a],
                M.psi_f[a],
                C.alpha_c[a],
                M.u_max[a],
                T_c,
            )
        # ---- plant ------------------------------------------------------------------
        for s in range(Sv.n_sub):
            ts = t + s * h
            for a in range(n):
                ud = u_d[a]
                uq = u_q[a]
                if Sv.pwm > 0:
                    ud, uq = pwm_voltages(ud, uq, M.p[a] * th[a], M.u_dc[a], ts, Sv.f_pwm)
                ud_p[a] = ud
                uq_p[a] = uq
                i_d[a], i_q[a], id_m, iq_m = electrical_step(
                    i_d[a],
                    i_q[a],
                    ud,
                    uq,
                    M.p[a] * w[a],
                    M.R_s[a],
                    M.L_d[a],
                    M.L_q[a],
                    M.psi_f[a],
                    h,
                )
                # torque of the mid-step currents drives the mechanics over this sub-step
                tau[a] = torque(id_m, iq_m, M.psi_f[a], M.L_d[a], M.L_q[a], M.p[a])
                E_el[a] += h * 1.5 * (ud * id_m + uq * iq_m)
                E_cu[a] += h * 1.5 * M.R_s[a] * (id_m**2 + iq_m**2)
            # drive-train forces from the states at the start of the sub-step
            for a in range(n):
                kind = T.kind[a]
                if kind != RIGID and T.L_S[a] > 0.0:
                    # screw stiffness follows the nut along the clamped screw
                    k_S = screw_stiffness_at(T.k_S[a], T.L_S[a], T.x_S0[a] + x[a])
                    if kind == TWO_MASS:
                        k_now[a] = series_stiffness(T.k_12[a], k_S, T.k_Mn[a])
                    else:
                        k_now[a] = k_S
                if kind == TWO_MASS:
                    F_a[a] = two_mass_force(
                        th[a], w[a], x[a], v[a], T.r[a], k_now[a], T.d[a], T.b[a]
                    )
                    F_m[a] = F_a[a]
                elif kind == FOUR_MASS:
                    F_m[a], F_23[a], F_a[a] = four_mass_forces(
                        th[a],
                        w[a],
                        y_2[a],
                        y_3[a],
                        v_2[a],
                        v_3[a],
                        x[a],
                        v[a],
                        T.r[a],
                        T.k_12[a],
                        k_now[a],
                        T.k_Mn[a],
                        T.d_12[a],
                        T.d_23[a],
                        T.d_34[a],
                        T.b[a],
                    )
                else:
                    F_a[a] = 0.0
                    F_m[a] = 0.0
            for a in range(n):
                q = Cp.partner[a]
                if q >= 0:
                    F_cp[a] = coupling_force(x[a], v[a], x[q], v[q], Cp.k_cpl[a], Cp.d_cpl[a])
                else:
                    F_cp[a] = 0.0
            for a in range(n):
                kind = T.kind[a]
                tau_L = _table(ts, tabM_t[a], tabM_v[a])
                F_L = _table(ts, tabL_t[a], tabL_v[a])
                r = T.r[a]
                w_old = w[a]
                v_old = v[a]
                n_g = Fr.gms_n[a]
                c_M = bearing_secant(w_old, F_a[a], Fr.T_f[a], Fr.k_Td[a], Fr.B_M[a], Fr.w_eps[a])
                # the slide moves with the motor in the rigid body
                c_L = slide_secant(
                    r * w_old if kind == RIGID else v_old,
                    n_g,
                    Fr.F_c[a],
                    Fr.F_s[a],
                    Fr.v_s[a],
                    Fr.delta[a],
                    Fr.sigma[a],
                    Fr.v_eps[a],
                )
                F_g = gms_force(gF[a], n_g) if n_g > 0 else 0.0
                if kind == RIGID:
                    w[a] = rigid_step(
                        w_old, tau[a], tau_L, F_L, F_cp[a], F_g, r, T.J_eq[a], c_M, c_L, h
                    )
                    v[a] = r * w[a]
                else:
                    w[a], v[a] = two_mass_step(
                        w_old,
                        v_old,
                        tau[a],
                        tau_L,
                        F_m[a],
                        F_a[a],
                        F_L,
                        F_cp[a],
                        F_g,
                        r,
                        T.J_1[a],
                        T.m_2[a],
                        c_M,
                        c_L,
                        h,
                    )
                if n_g > 0:
                    gms_advance(
                        gF[a],
                        gstick[a],
                        Fr.gms_k[a],
                        Fr.gms_alpha[a],
                        n_g,
                        v[a],
                        v_old,
                        Fr.F_c[a],
                        Fr.F_s[a],
                        Fr.v_s[a],
                        Fr.delta[a],
                        Fr.gms_C[a],
                        h,
                    )
                tf[a] = c_M * w[a]
                Ff[a] = c_L * v[a] + F_g
                # energy bookkeeping with the mid-step speeds the semi-implicit step implies
                w_m = 0.5 * (w[a] + w_old)
                v_m = 0.5 * (v[a] + v_old)
                E_loss[a] += h * (tf[a] * w_m + Ff[a] * v_m)
                if kind == FOUR_MASS:
                    v_2o, v_3o = v_2[a], v_3[a]
                    y_2[a], y_3[a], v_2[a], v_3[a] = chain_step(
                        y_2[a],
                        y_3[a],
                        v_2o,
                        v_3o,
                        F_m[a],
                        F_23[a],
                        F_a[a],
                        T.m_ch2[a],
                        T.m_ch3[a],
                        h,
                    )
                    E_loss[a] = four_mass_damper_loss(
                        E_loss[a],
                        w_old,
                        w_m,
                        v_2o,
                        0.5 * (v_2o + v_2[a]),
                        v_3o,
                        0.5 * (v_3o + v_3[a]),
                        v_old,
                        v_m,
                        F_a[a] != 0.0,
                        r,
                        T.d_12[a],
                        T.d_23[a],
                        T.d_34[a],
                        h,
                    )
                elif kind == TWO_MASS and F_a[a] != 0.0:
                    E_loss[a] += two_mass_damper_loss(w_old, w_m, v_old, v_m, r, T.d[a], h)
                E_ext[a] += h * (tau_L * w_m + F_L * v_m)
                q = Cp.partner[a]
                if q >= 0:
                    # half the coupling damper loss on each side
                    E_loss[a] += h * 0.5 * Cp.d_cpl[a] * (v_old - v[q]) ** 2
                th[a] += h * w[a]
                if kind == RIGID:
                    x[a] = r * th[a]
                else:
                    x[a] += h * v[a]
        # ---- divergence guard ---------------------------------------------------------
        for a in range(n):
            code = 0
            i_lim = 20.0 * M.i_max[a]
            if not abs(i_d[a]) < i_lim:
                code = DIV_I_D
            elif not abs(i_q[a]) < i_lim:
                code = DIV_I_Q
            elif not abs(w[a]) < 5.0 * M.w_max[a]:
                code = DIV_W_M
            elif not abs(v[a]) < 5.0 * M.w_max[a] * T.r[a]:
                code = DIV_V_L
            elif not abs(T.r[a] * th[a] - x[a]) < 0.1:
                code = DIV_SPRING
            if code > 0:
                status[0] = 1
                status[1] = kk
                status[2] = a
                status[3] = code
                return status
        # ---- record (state at the end of period kk, i.e. at t + T_c) ---------------------
        if (kk + 1) % Sv.n_dec == 0 and rec < n_rec:
            # setpoint and following error at t + T_c too, not at the last position tick (that
            # was up to one position period earlier): on the position grid these are the
            # values the next tick computes, between ticks the setpoint interpolated linearly
            j = (kk + 1) // Sv.n_position
            frac = ((kk + 1) % Sv.n_position) / Sv.n_position
            for a in range(n):
                x_rec[a] = _measured_position(
                    th[a], x[a], T.r[a], En.q_M[a], En.q_L[a], En.direct[a]
                )
            for a in range(n):
                o = out[rec, a]
                r = T.r[a]
                xr_now = x_ref[j, a] + frac * (x_ref[j + 1, a] - x_ref[j, a])
                o[SIG_X_REF] = xr_now
                o[SIG_X_L] = x[a]
                o[SIG_X_M] = r * th[a]
                o[SIG_E] = xr_now - x_rec[Cp.pos_src[a]]
                o[SIG_W_M] = w[a]
                o[SIG_V_L] = v[a]
                o[SIG_I_D] = i_d[a]
                o[SIG_I_Q] = i_q[a]
                o[SIG_U_D] = ud_p[a]
                o[SIG_U_Q] = uq_p[a]
                o[SIG_TAU_M] = tau[a]
                o[SIG_TAU_REF] = tau_ref[a]
                o[SIG_W_REF] = w_r[a]
                o[SIG_W_MEAS] = w_f[a]
                o[SIG_F_F] = Ff[a]
                o[SIG_TAU_F] = tf[a]
                o[SIG_F_A] = F_a[a]
                o[SIG_F_C] = F_cp[a]
                o[SIG_E_EL] = E_el[a]
                o[SIG_E_CU] = E_cu[a]
                o[SIG_E_LOSS] = E_loss[a]
                o[SIG_E_EXT] = E_ext[a]
                kind = T.kind[a]
                if kind == RIGID:
                    e_mech = 0.5 * T.J_eq[a] * w[a] ** 2
                elif kind == FOUR_MASS:
                    e_mech = four_mass_energy(
                        th[a],
                        w[a],
                        y_2[a],
                        y_3[a],
                        v_2[a],
                        v_3[a],
                        x[a],
                        v[a],
                        r,
                        T.J_1[a],
                        T.m_ch2[a],
                        T.m_ch3[a],
                        T.m_2[a],
                        T.k_12[a],
                        k_now[a],
                        T.k_Mn[a],
                        T.b[a],
                    )
                else:
                    e_mech = two_mass_energy(
                        th[a], w[a], x[a], v[a], r, T.J_1[a], T.m_2[a], k_now[a], T.b[a]
                    )
                e_c = 0.0
                q = Cp.partner[a]
                if q >= 0:
                    # half the coupling spring energy on each side
                    e_c = 0.25 * Cp.k_cpl[a] * (x[a] - x[q]) ** 2
                o[SIG_E_STORED] = (
                    e_mech + e_c + 0.75 * (M.L_d[a] * i_d[a] ** 2 + M.L_q[a] * i_q[a] ** 2)
                )
                for i in range(Fr.gms_n[a]):
                    # elastic energy held in the sticking Maxwell-slip elements
                    o[SIG_E_STORED] += 0.5 * gF[a, i] ** 2 / Fr.gms_k[a, i]
            rec += 1
    return status
