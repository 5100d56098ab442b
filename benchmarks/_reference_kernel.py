"""A hand-written reference for the drive kernel's speed: one axis, one ``@njit`` loop.

The same cascade as ``sim_core``'s kernel for one linear axis, written the plain way (the
"anchor" of ``../shared/NOTES.md``): PMSM in dq at the current-control rate 16 kHz by
semi-implicit Euler (currents first, then the speed with the new torque, then the
positions), d/q current PI with decoupling and the voltage circle, speed PI with the torque
limit, the 100 Hz speed-measurement low-pass and the quantised motor encoder at 8 kHz,
position P at 1 kHz from the quantised linear scale, two-mass belt + ballscrew train
(eq. 3-65/3-66) with Stribeck friction (eq. 3-77) at the load and Coulomb + viscous friction
at the motor, both implicit through their secants. Not the product's model (no field
weakening, no play, no screw stiffness along the travel, no loads, no energies): a yardstick
of what one simple loop costs on this machine, run in the same process as the kernel.

The parameters are taken from the packed arrays of a ``sim_core`` axis so both loops run the
same plant; the setpoint is the kernel's ``x_ref, v_ref`` per position period. Records every
``n_dec`` periods: load position and motor speed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def euler_axis(
    prm: np.ndarray, x_ref: np.ndarray, T_c: float, n_steps: int, n_dec: int
) -> np.ndarray:
    """Run the cascade; ``prm`` as :func:`params`; returns ``(n_steps // n_dec, 2)``:
    load position (m) and motor speed (rad/s)."""
    R, L, psi, p, u_max, i_max, J_1, m_2, r, k, d = prm[:11]
    F_c, F_s, v_s, sigma, v_eps, T_f, B_M, w_eps = prm[11:19]
    alpha_c, K_p, K_i, tau_max, a_lp, kv, q_M, q_L = prm[19:27]
    x0 = prm[27]
    kp_c = alpha_c * L
    ki_c = alpha_c * R
    k_t = 1.5 * p * psi
    T_w = 2.0 * T_c
    i_d = i_q = I_d = I_q = I_w = w_f = w_pos = i_q_ref = 0.0
    th = x0 / r
    x = x0
    w = v = 0.0
    th_prev = q_M * math.floor(th / q_M + 0.5)
    out = np.empty((n_steps // n_dec, 2))
    rec = 0
    for kk in range(n_steps):
        if kk % 16 == 0:  # position P, 1 kHz, on the linear scale
            x_meas = q_L * math.floor(x / q_L + 0.5)
            w_pos = kv * (x_ref[kk // 16] - x_meas) / r
        if kk % 2 == 0:  # speed PI, 8 kHz, on the motor encoder
            thq = q_M * math.floor(th / q_M + 0.5)
            w_raw = (thq - th_prev) / T_w if kk > 0 else 0.0
            th_prev = thq
            w_f += a_lp * (w_raw - w_f)
            e_w = w_pos - w_f
            tau = K_p * e_w + I_w
            tau_l = min(max(tau, -tau_max), tau_max)
            I_w += T_w * K_i * (e_w + (tau_l - tau) / K_p)
            i_q_ref = min(max(tau_l / k_t, -i_max), i_max)
        # current PI with decoupling, 16 kHz
        w_e = p * w_f
        e_d = -i_d
        e_q = i_q_ref - i_q
        vd = kp_c * e_d + I_d - w_e * L * i_q
        vq = kp_c * e_q + I_q + w_e * (L * i_d + psi)
        mag = math.sqrt(vd * vd + vq * vq)
        sc = u_max / mag if mag > u_max else 1.0
        u_d = vd * sc
        u_q = vq * sc
        I_d += T_c * ki_c * (e_d + (u_d - vd) / kp_c)
        I_q += T_c * ki_c * (e_q + (u_q - vq) / kp_c)
        # plant: currents (explicit), then speeds with the new torque (friction implicit)
        w_e = p * w
        di_d = (u_d - R * i_d + w_e * L * i_q) / L
        di_q = (u_q - R * i_q - w_e * (L * i_d + psi)) / L
        i_d += T_c * di_d
        i_q += T_c * di_q
        tau_M = k_t * i_q
        F_a = k * (r * th - x) + d * (r * w - v)
        aw = abs(w)
        c_M = (T_f / w_eps if aw < w_eps else T_f / aw) + B_M
        av = abs(v)
        u = av / v_s
        g = F_c + (F_s - F_c) * math.exp(-u * u)
        c_L = (g / v_eps if av < v_eps else g / av) + sigma
        w = (w + T_c / J_1 * (tau_M - r * F_a)) / (1.0 + T_c * c_M / J_1)
        v = (v + T_c / m_2 * F_a) / (1.0 + T_c * c_L / m_2)
        th += T_c * w
        x += T_c * v
        if (kk + 1) % n_dec == 0:
            out[rec, 0] = x
            out[rec, 1] = w
            rec += 1
    return out


def params(P, a: int, x0: float) -> np.ndarray:
    """The reference's parameter vector from ``sim_core``'s packed arrays (axis ``a``)."""
    M, T, Fr, En, C = P.motor, P.train, P.friction, P.encoder, P.control
    return np.array(
        [
            M.R_s[a], M.L_q[a], M.psi_f[a], M.p[a], M.u_max[a], M.i_max[a],
            T.J_1[a], T.m_2[a], T.r[a], T.k[a], T.d[a],
            Fr.F_c[a], Fr.F_s[a], Fr.v_s[a], Fr.sigma[a], Fr.v_eps[a],
            Fr.T_f[a], Fr.B_M[a], Fr.w_eps[a],
            C.alpha_c[a], C.K_p_w[a], C.K_i_w[a], C.tau_max[a], C.a_lp[a], C.kv[a],
            En.q_M[a], En.q_L[a], x0,
        ]
    )  # fmt: skip
