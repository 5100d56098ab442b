"""What the kernel is handed and hands back: packed parameter arrays and signal names.

numba accepts NamedTuples of arrays (not dataclasses): :mod:`sim_core.simulation` packs the
frozen parameter records into these once per run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# Recorded signals, in this order (last index of ``out``).
SIGNALS = (
    "x_ref",  # position setpoint, m | rad
    "x_L",  # load position, m | rad
    "x_M",  # motor position seen at the load, r theta_M, m | rad
    "e",  # following error x_ref - x_meas, m | rad
    "w_M",  # motor speed, rad/s
    "v_L",  # load speed, m/s | rad/s
    "i_d",  # A (peak)
    "i_q",  # A (peak)
    "u_d",  # V (peak)
    "u_q",  # V (peak)
    "tau_M",  # motor torque, N m
    "tau_ref",  # torque setpoint (speed-controller output), N m
    "w_ref",  # speed setpoint, rad/s
    "w_meas",  # filtered speed measurement, rad/s
    "F_f",  # load-side friction force, N | N m
    "tau_f",  # motor-side (bearing) friction torque, N m
    "F_a",  # axial nut force (spring + damper), N | N m
    "F_c",  # gantry coupling force on this side, N
    "E_el",  # electrical energy in, 1.5 (u_d i_d + u_q i_q) integrated, J
    "E_cu",  # copper losses, J
    "E_loss",  # friction + damper losses, J
    "E_ext",  # work done against external loads, J
    "E_stored",  # kinetic + spring + magnetic energy now, J
)
N_SIG = len(SIGNALS)
S = {name: i for i, name in enumerate(SIGNALS)}
DIVERGED_STATES = ("", "i_d", "i_q", "w_M", "v_L", "spring deflection r theta_M - x_L")


class AxisArrays(NamedTuple):
    """Per-axis parameters, each a float64 array over the axes of the run (SI)."""

    R_s: np.ndarray
    L_d: np.ndarray
    L_q: np.ndarray
    psi_f: np.ndarray
    p: np.ndarray
    i_max: np.ndarray
    w_max: np.ndarray
    u_max: np.ndarray
    u_dc: np.ndarray
    J_1: np.ndarray
    r: np.ndarray
    m_2: np.ndarray
    k: np.ndarray
    d: np.ndarray
    b: np.ndarray
    rigid: np.ndarray
    F_c: np.ndarray
    F_s: np.ndarray
    v_s: np.ndarray
    delta: np.ndarray
    sigma: np.ndarray
    v_eps: np.ndarray
    T_f: np.ndarray
    k_Td: np.ndarray
    B_M: np.ndarray
    w_eps: np.ndarray
    q_M: np.ndarray
    q_L: np.ndarray
    direct: np.ndarray
    pos_src: np.ndarray  # int64: axis whose measured position closes this position loop
    partner: np.ndarray  # int64: gantry partner axis or -1
    k_cpl: np.ndarray
    d_cpl: np.ndarray
    alpha_c: np.ndarray
    fw: np.ndarray
    K_p_w: np.ndarray
    K_i_w: np.ndarray
    tau_max: np.ndarray
    a_ramp: np.ndarray
    a_lp: np.ndarray
    kv: np.ndarray
    ff_v: np.ndarray
    ff_t: np.ndarray
    J_eq: np.ndarray
    gms_n: np.ndarray  # int64: Maxwell-slip elements, 0 = Stribeck
    gms_k: np.ndarray  # (n, GMS_MAX) element stiffnesses
    gms_alpha: np.ndarray  # (n, GMS_MAX) element shares of s(v)
    gms_C: np.ndarray
    L_S: np.ndarray  # clamped screw length, 0 = constant k (and k_ch[1])
    x_S0: np.ndarray  # nut position along the screw at x_L = 0
    k_S: np.ndarray  # screw stiffness at mid-span
    k_12: np.ndarray  # belt spring (load units)
    k_Mn: np.ndarray  # nut spring
    n_mid: np.ndarray  # int64: 0 = two-mass, 2 = four-mass chain (eq. 3-59..3-62)
    m_mid: np.ndarray  # (n, 2) masses 2 and 3 of the chain, load units
    k_ch: np.ndarray  # (n, 3) chain springs k_12, k_23, k_34
    d_ch: np.ndarray  # (n, 3) chain dampers


class SolverArrays(NamedTuple):
    """Scalar solver settings."""

    T_c: float
    n_speed: int
    n_position: int
    n_sub: int
    n_steps: int
    n_dec: int
    pwm: int
    f_pwm: float
