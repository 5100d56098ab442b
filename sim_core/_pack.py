"""Parameter records to the kernel's arrays: one packer per subsystem.

Each ``pack_*`` turns the records of one subsystem, for every axis of the run, into its own
NamedTuple of arrays (:mod:`sim_core._arrays`); :func:`pack_axes` joins them. Validation of
the records themselves is theirs (``__post_init__``); a packer only refuses a combination the
kernel cannot integrate, naming the axis.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ._arrays import (
    FOUR_MASS,
    RIGID,
    TWO_MASS,
    AxisArrays,
    ControlArrays,
    CouplingArrays,
    EncoderArrays,
    FrictionArrays,
    MotorArrays,
    TrainArrays,
)
from .control import SolverConfig
from .machines import RPM, Axis, GantryParams
from .mechanics import LinearTrainParams, four_mass

__all__ = [
    "AxisConst",
    "axis_const",
    "pack_axes",
    "pack_control",
    "pack_coupling",
    "pack_encoder",
    "pack_friction",
    "pack_motor",
    "pack_train",
]


def _columns(rows: Sequence[dict[str, Any]], int_fields: tuple[str, ...] = ()) -> dict:
    """Per-axis rows (field -> value or 1-d array) to field -> array over the axes."""
    return {
        key: np.asarray([row[key] for row in rows], np.int64 if key in int_fields else np.float64)
        for key in rows[0]
    }


def _pack(cls: Callable[..., Any], rows: Sequence[dict[str, Any]], *int_fields: str) -> Any:
    cols = _columns(rows, int_fields)
    return cls(**{f: cols[f] for f in cls._fields})  # type: ignore[attr-defined]


def pack_motor(axes: Sequence[Axis]) -> MotorArrays:
    """PMSM and inverter of each axis."""
    rows = []
    for ax in axes:
        m, inv = ax.params.motor, ax.params.inverter
        rows.append(
            {
                "R_s": m.R_s,
                "L_d": m.L_d,
                "L_q": m.L_q,
                "psi_f": m.psi_f,
                "p": float(m.p),
                "i_max": m.i_max,
                "w_max": m.w_max,
                "u_max": inv.u_max,
                "u_dc": inv.u_dc,
            }
        )
    return _pack(MotorArrays, rows)


def pack_train(axes: Sequence[Axis], rigid: bool) -> TrainArrays:
    """Drive train of each axis as rigid, two-mass (eq. 3-65/3-66) or four-mass (eq.
    3-59..3-62) mechanics; ``rigid`` makes every axis one body."""
    rows = []
    for ax in axes:
        P = ax.params
        tm = P.two_mass()
        lin = P.train if isinstance(P.train, LinearTrainParams) else None
        row = {
            "kind": TWO_MASS,
            "r": tm.r,
            "J_1": tm.J_1,
            "m_2": tm.m_2,
            "J_eq": tm.J_1 + tm.m_2 * tm.r**2,
            "k": tm.k,
            "d": tm.d,
            "b": tm.b,
            "L_S": lin.L_S if lin else 0.0,
            "x_S0": lin.x_S0 if lin else 0.0,
            "k_S": lin.k_S if lin else 0.0,
            "k_12": lin.k_12 if lin else 0.0,
            "k_Mn": lin.k_Mn if lin else 0.0,
            "m_ch2": 1.0,
            "m_ch3": 1.0,
            "d_12": 0.0,
            "d_23": 0.0,
            "d_34": 0.0,
        }
        if lin is not None and lin.n_masses == 4:
            fm = four_mass(lin, P.motor.J_M)
            if min(fm.m[1], fm.m[2]) <= 0.0:
                raise ValueError(
                    f"axis {ax.name}: four-mass model needs J_nut > 0 and 0 < pulley_share < 1"
                )
            row["kind"] = FOUR_MASS
            row["J_1"] = fm.m[0] * tm.r**2  # mass 1 as an inertia at the motor
            # the chain's springs are the belt, screw and nut of the row above
            row["m_ch2"], row["m_ch3"] = fm.m[1], fm.m[2]
            row["d_12"], row["d_23"], row["d_34"] = fm.d
        if rigid:
            row["kind"] = RIGID
        rows.append(row)
    return _pack(TrainArrays, rows, "kind")


def pack_friction(axes: Sequence[Axis]) -> FrictionArrays:
    """Nut friction plus the guideway (eq. 3-72/3-73 add to its Coulomb/static and viscous
    terms), the Maxwell-slip elements (eq. 3-75/3-76) and the bearing (eq. 3-50)."""
    rows = []
    for ax in axes:
        P = ax.params
        fr, br = P.friction, P.bearing
        F_0 = P.guideway.F_0 if P.guideway is not None else 0.0
        c_gw = P.guideway.c_gw if P.guideway is not None else 0.0
        k_g, alpha_g = P.gms.elements(fr.F_s + F_0)
        rows.append(
            {
                "F_c": fr.F_c + F_0,
                "F_s": fr.F_s + F_0,
                "v_s": fr.v_s,
                "delta": fr.delta,
                "sigma": fr.sigma + c_gw,
                "v_eps": fr.v_eps,
                "T_f": br.T_f,
                "k_Td": br.k_Td,
                "B_M": br.B_M,
                "w_eps": br.w_eps,
                "gms_n": P.gms.n_gms,
                "gms_k": k_g,
                "gms_alpha": alpha_g,
                "gms_C": P.gms.C_gms,
            }
        )
    return _pack(FrictionArrays, rows, "gms_n")


def pack_encoder(axes: Sequence[Axis]) -> EncoderArrays:
    """Motor encoder and linear scale of each axis."""
    rows = [
        {"q_M": e.q_M, "q_L": e.q_L, "direct": float(e.direct)}
        for e in (ax.params.encoder for ax in axes)
    ]
    return _pack(EncoderArrays, rows)


def pack_control(axes: Sequence[Axis], solver: SolverConfig) -> ControlArrays:
    """Current, speed and position control of each axis; the speed-measurement low-pass
    as its discrete factor ``1 - exp(-2 pi f_lp T_w)`` per speed period."""
    rows = []
    for ax in axes:
        c = ax.config
        sc = c.speed
        a_lp = 1.0 - math.exp(-2.0 * math.pi * sc.f_lp * solver.T_w) if sc.f_lp > 0 else 1.0
        rows.append(
            {
                "alpha_c": c.current.alpha_c,
                "fw": float(c.current.field_weakening),
                "K_p_w": sc.K_p_w,
                "K_i_w": sc.K_i_w,
                "tau_max": sc.tau_max,
                "a_ramp": sc.ramp_rpm_s * RPM,
                "a_lp": a_lp,
                "kv": c.position.kv,
                "ff_v": float(c.position.speed_feedforward),
                "ff_t": float(c.position.torque_feedforward),
            }
        )
    return _pack(ControlArrays, rows)


def pack_coupling(
    axes: Sequence[Axis], gantry: GantryParams | None, gantry_pair: tuple[str, str]
) -> CouplingArrays:
    """The gantry beam between the pair (master, slave), damped with ``D_beam`` on half the
    mean carriage mass; the master's scale closes both position loops. Uncoupled: each axis
    closes its own loop."""
    n = len(axes)
    pos_src = np.arange(n, dtype=np.int64)
    partner = np.full(n, -1, dtype=np.int64)
    k_cpl = np.zeros(n)
    d_cpl = np.zeros(n)
    if gantry is not None:
        names = [a.name for a in axes]
        mi, si = names.index(gantry_pair[0]), names.index(gantry_pair[1])
        m_half = 0.5 * (axes[mi].params.two_mass().m_2 + axes[si].params.two_mass().m_2)
        d_c = 2.0 * gantry.D_beam * math.sqrt(0.5 * m_half * gantry.k_beam)
        for i, j in ((mi, si), (si, mi)):
            partner[i] = j
            k_cpl[i] = gantry.k_beam
            d_cpl[i] = d_c
        pos_src[si] = mi
    return CouplingArrays(pos_src=pos_src, partner=partner, k_cpl=k_cpl, d_cpl=d_cpl)


def pack_axes(
    axes: Sequence[Axis],
    solver: SolverConfig,
    gantry: GantryParams | None,
    gantry_pair: tuple[str, str],
    rigid: bool,
) -> AxisArrays:
    """All subsystems of all axes, as the kernel takes them."""
    return AxisArrays(
        motor=pack_motor(axes),
        train=pack_train(axes, rigid),
        friction=pack_friction(axes),
        encoder=pack_encoder(axes),
        control=pack_control(axes, solver),
        coupling=pack_coupling(axes, gantry, gantry_pair),
    )


class AxisConst(NamedTuple):
    """One axis's packed parameters as scalars, taken once per run so that the kernel's
    inner loop reads constants, not arrays (fields as in :mod:`sim_core._arrays`, SI)."""

    # motor and inverter (MotorArrays)
    R_s: float
    L_d: float
    L_q: float
    psi_f: float
    p: float
    i_max: float
    w_max: float
    u_max: float
    u_dc: float
    # drive train (TrainArrays)
    kind: int
    r: float
    J_1: float
    m_2: float
    J_eq: float
    k: float
    d: float
    b: float
    L_S: float
    x_S0: float
    k_S: float
    k_12: float
    k_Mn: float
    m_ch2: float
    m_ch3: float
    d_12: float
    d_23: float
    d_34: float
    # friction (FrictionArrays)
    F_c: float
    F_s: float
    v_s: float
    delta: float
    sigma: float
    v_eps: float
    T_f: float
    k_Td: float
    B_M: float
    w_eps: float
    gms_n: int
    gms_C: float
    # encoder (EncoderArrays)
    q_M: float
    q_L: float
    direct: float
    # control (ControlArrays)
    alpha_c: float
    fw: bool
    K_p_w: float
    K_i_w: float
    tau_max: float
    a_ramp: float
    a_lp: float
    kv: float
    ff_v: float
    ff_t: float
    # gantry coupling (CouplingArrays)
    coupled: bool
    k_cpl: float
    d_cpl: float
    # derived: the screw stiffness follows the nut; load-side speed (over v_s) above which
    # the Stribeck hump is below the rounding of F_c (:func:`stribeck_flat_above`); the
    # squared voltage inside which the current PI does not limit; divergence limits
    # (i, w_M, v_L)
    screw: bool
    u_flat: float
    u_lin2: float
    i_lim: float
    w_lim: float
    v_lim: float


@njit(cache=True)
def stribeck_flat_above(F_c: float, F_s: float, delta: float, n_gms: int) -> float:
    """``u = |v| / v_s`` above which the Stribeck curve (eq. 3-77) is ``F_c`` to the last bit.

    ``F_c + (F_s - F_c) exp(-u^delta)`` rounds to ``F_c`` exactly once the hump is below a
    quarter of ``F_c``'s last place (``2^-55 F_c``): ``u^delta > ln((F_s - F_c) / F_c) + 55 ln 2``,
    plus 1 for the rounding of ``exp`` and of ``u^delta``. So the kernel may skip the ``exp``
    there without changing a bit. ``inf`` (never skip) with Maxwell-slip elements (the slide
    secant is only ``sigma`` then) or without Coulomb friction; ``-1`` (always) without hump.
    """
    if n_gms > 0 or not F_c > 0.0:
        return math.inf
    if F_s == F_c:
        return -1.0
    T = math.log((F_s - F_c) / F_c) + 55.0 * math.log(2.0) + 1.0
    return max(T, 0.0) ** (1.0 / delta) * (1.0 + 1e-9)


@njit(cache=True)
def axis_const(P: AxisArrays, a: int) -> AxisConst:
    """Axis ``a`` of the packed arrays as :class:`AxisConst`."""
    M, T, Fr, En, C, Cp = P.motor, P.train, P.friction, P.encoder, P.control, P.coupling
    kind = T.kind[a]
    # (conditions outside the call: numba refuses control flow among many arguments)
    fw = C.fw[a] > 0.0
    coupled = Cp.partner[a] >= 0
    screw = kind != RIGID and T.L_S[a] > 0.0
    return AxisConst(
        M.R_s[a],
        M.L_d[a],
        M.L_q[a],
        M.psi_f[a],
        M.p[a],
        M.i_max[a],
        M.w_max[a],
        M.u_max[a],
        M.u_dc[a],
        kind,
        T.r[a],
        T.J_1[a],
        T.m_2[a],
        T.J_eq[a],
        T.k[a],
        T.d[a],
        T.b[a],
        T.L_S[a],
        T.x_S0[a],
        T.k_S[a],
        T.k_12[a],
        T.k_Mn[a],
        T.m_ch2[a],
        T.m_ch3[a],
        T.d_12[a],
        T.d_23[a],
        T.d_34[a],
        Fr.F_c[a],
        Fr.F_s[a],
        Fr.v_s[a],
        Fr.delta[a],
        Fr.sigma[a],
        Fr.v_eps[a],
        Fr.T_f[a],
        Fr.k_Td[a],
        Fr.B_M[a],
        Fr.w_eps[a],
        Fr.gms_n[a],
        Fr.gms_C[a],
        En.q_M[a],
        En.q_L[a],
        En.direct[a],
        C.alpha_c[a],
        fw,
        C.K_p_w[a],
        C.K_i_w[a],
        C.tau_max[a],
        C.a_ramp[a],
        C.a_lp[a],
        C.kv[a],
        C.ff_v[a],
        C.ff_t[a],
        coupled,
        Cp.k_cpl[a],
        Cp.d_cpl[a],
        screw,
        stribeck_flat_above(Fr.F_c[a], Fr.F_s[a], Fr.delta[a], Fr.gms_n[a]),
        # |u|^2 below which sqrt(|u|^2) < u_max for sure (squares rounded: 1e-12 margin)
        M.u_max[a] ** 2 * (1.0 - 1e-12),
        20.0 * M.i_max[a],
        5.0 * M.w_max[a],
        5.0 * M.w_max[a] * T.r[a],
    )
