"""The drive train's step functions: what the kernel integrates each plant sub-step.

One function per mechanics variant (rigid body, two-mass eq. 3-65/3-66, four-mass chain eq.
3-59..3-62) and for the gantry beam, in load coordinates (m | rad; N | N m): the spring forces
from the states at the start of the sub-step, then the speeds by semi-implicit Euler with the
friction secants ``c_M`` (motor side) and ``c_L`` (load side) taken implicitly
(:mod:`sim_core.friction`), positions from the new speeds; plus the stored energy and the
damper work the energy balance books. The records these act on are in
:mod:`sim_core.mechanics`; :mod:`sim_core._pack` reduces them to arrays.
"""

from __future__ import annotations

from numba import njit

from ._arrays import FOUR_MASS, RIGID, TWO_MASS
from ._pack import AxisConst
from .friction import bearing_secant, slide_secant
from .mechanics import screw_stiffness_at


@njit(cache=True)
def play_spring(delta: float, ddot: float, k: float, d: float, b: float) -> tuple[float, float]:
    """Spring + damper acting beyond a dead band of total width ``b`` (m | rad).

    ``F = k (delta - b/2) + d ddot`` for ``delta > b/2``, ``k (delta + b/2) + d ddot`` for
    ``delta < -b/2``, 0 inside the play; returns ``(F, deflection beyond the play)`` in
    N | N m and m | rad.
    """
    half = 0.5 * b
    if delta > half:
        de = delta - half
    elif delta < -half:
        de = delta + half
    else:
        return 0.0, 0.0
    return k * de + d * ddot, de


@njit(cache=True)
def series_stiffness(k_12: float, k_S: float, k_Mn: float) -> float:
    """Belt, screw and nut springs in series, ``1 / (1/k_12 + 1/k_S + 1/k_Mn)``, N/m
    (eq. 3-65)."""
    return 1.0 / (1.0 / k_12 + 1.0 / k_S + 1.0 / k_Mn)


@njit(cache=True)
def two_mass_force(
    theta_M: float, w_M: float, x_L: float, v_L: float, r: float, k: float, d: float, b: float
) -> float:
    """Axial force of the two-mass spring (eq. 3-65/3-66), N | N m:
    ``F_a = k dz(r theta_M - x_L) + d (r w_M - v_L)`` over the play ``b``
    (:func:`play_spring`)."""
    F_a, _ = play_spring(r * theta_M - x_L, r * w_M - v_L, k, d, b)
    return F_a


@njit(cache=True)
def four_mass_forces(
    theta_M: float,
    w_M: float,
    y_2: float,
    y_3: float,
    v_2: float,
    v_3: float,
    x_L: float,
    v_L: float,
    r: float,
    k_12: float,
    k_23: float,
    k_34: float,
    d_12: float,
    d_23: float,
    d_34: float,
    b: float,
) -> tuple[float, float, float]:
    """Spring + damper forces of the four-mass chain (eq. 3-59..3-62), N; returns
    ``(F_12, F_23, F_34)``.

    ``F_12 = k_12 (r theta_M - y_2) + d_12 (r w_M - v_2)`` (belt),
    ``F_23 = k_23 (y_2 - y_3) + d_23 (v_2 - v_3)`` (screw),
    ``F_34 = k_34 dz(y_3 - x_L) + d_34 (v_3 - v_L)`` (nut, over the play ``b``);
    mass 1 is the motor at ``r theta_M``, masses 2 and 3 at ``y_2``, ``y_3``, mass 4 the load.
    """
    F_12 = k_12 * (r * theta_M - y_2) + d_12 * (r * w_M - v_2)
    F_23 = k_23 * (y_2 - y_3) + d_23 * (v_2 - v_3)
    F_34, _ = play_spring(y_3 - x_L, v_3 - v_L, k_34, d_34, b)
    return F_12, F_23, F_34


@njit(cache=True)
def rigid_step(
    w_M: float,
    tau_M: float,
    tau_L: float,
    F_L: float,
    F_c: float,
    F_g: float,
    r: float,
    J_eq: float,
    c_M: float,
    c_L: float,
    h: float,
) -> float:
    """Motor speed after ``h`` of the one-body drive, rad/s.

    ``J_eq dw_M/dt = tau_M - tau_L - r (F_L + F_c + F_g) - (c_M + c_L r^2) w_M`` with
    ``J_eq = J_1 + m_2 r^2``: load force ``F_L``, coupling ``F_c`` and explicit friction
    ``F_g`` act at the load, the friction secants implicitly (semi-implicit Euler).
    """
    drive = tau_M - tau_L - r * (F_L + F_c + F_g)
    return (w_M + h / J_eq * drive) / (1.0 + h * (c_M + c_L * r * r) / J_eq)


@njit(cache=True)
def two_mass_step(
    w_M: float,
    v_L: float,
    tau_M: float,
    tau_L: float,
    F_m: float,
    F_a: float,
    F_L: float,
    F_c: float,
    F_g: float,
    r: float,
    J_1: float,
    m_2: float,
    c_M: float,
    c_L: float,
    h: float,
) -> tuple[float, float]:
    """Motor and load speed after ``h`` (eq. 3-65), rad/s and m/s | rad/s.

    ``J_1 dw_M/dt = tau_M - tau_L - r F_m - c_M w_M`` and
    ``m_2 dv_L/dt = F_a - F_L - F_c - F_g - c_L v_L`` (semi-implicit Euler, secants implicit);
    ``F_m`` is the drive-train force on the motor side, ``F_a`` the one on the load (equal for
    the two-mass model, ``F_12`` and ``F_34`` for the four-mass chain).
    """
    w_new = (w_M + h / J_1 * (tau_M - tau_L - r * F_m)) / (1.0 + h * c_M / J_1)
    v_new = (v_L + h / m_2 * (F_a - F_L - F_c - F_g)) / (1.0 + h * c_L / m_2)
    return w_new, v_new


@njit(cache=True)
def chain_step(
    y_2: float,
    y_3: float,
    v_2: float,
    v_3: float,
    F_12: float,
    F_23: float,
    F_34: float,
    m_2: float,
    m_3: float,
    h: float,
) -> tuple[float, float, float, float]:
    """The four-mass chain's middle masses after ``h`` (eq. 3-60/3-61); returns
    ``(y_2, y_3, v_2, v_3)``, m and m/s.

    ``m_2 dv_2/dt = F_12 - F_23``, ``m_3 dv_3/dt = F_23 - F_34`` (explicit forces), then
    ``y += h v`` with the new speeds (semi-implicit Euler).
    """
    v_2 = v_2 + h / m_2 * (F_12 - F_23)
    v_3 = v_3 + h / m_3 * (F_23 - F_34)
    return y_2 + h * v_2, y_3 + h * v_3, v_2, v_3


@njit(cache=True)
def coupling_force(x: float, v: float, x_q: float, v_q: float, k: float, d: float) -> float:
    """Gantry beam force on this carriage, ``k (x - x_q) + d (v - v_q)``, N, from the
    partner carriage at ``x_q``, ``v_q``."""
    return k * (x - x_q) + d * (v - v_q)


@njit(cache=True)
def two_mass_energy(
    theta_M: float,
    w_M: float,
    x_L: float,
    v_L: float,
    r: float,
    J_1: float,
    m_2: float,
    k: float,
    b: float,
) -> float:
    """Kinetic + spring energy of the two-mass model, J:
    ``J_1 w_M^2 / 2 + m_2 v_L^2 / 2 + k dz(r theta_M - x_L)^2 / 2``."""
    _, de = play_spring(r * theta_M - x_L, 0.0, k, 0.0, b)
    e_spring = 0.5 * k * de * de
    return 0.5 * J_1 * w_M**2 + 0.5 * m_2 * v_L**2 + e_spring


@njit(cache=True)
def four_mass_energy(
    theta_M: float,
    w_M: float,
    y_2: float,
    y_3: float,
    v_2: float,
    v_3: float,
    x_L: float,
    v_L: float,
    r: float,
    J_1: float,
    m_2: float,
    m_3: float,
    m_4: float,
    k_12: float,
    k_23: float,
    k_34: float,
    b: float,
) -> float:
    """Kinetic + spring energy of the four-mass chain, J: the motor (``J_1``) and load
    (``m_4``), the middle masses and the three springs (``k_34`` over the play)."""
    _, de = play_spring(y_3 - x_L, 0.0, k_34, 0.0, b)
    e_chain = 0.5 * (
        k_12 * (r * theta_M - y_2) ** 2
        + k_23 * (y_2 - y_3) ** 2
        + k_34 * de * de
        + m_2 * v_2**2
        + m_3 * v_3**2
    )
    return 0.5 * J_1 * w_M**2 + 0.5 * m_4 * v_L**2 + e_chain


@njit(cache=True)
def four_mass_damper_loss(
    E: float,
    w_old: float,
    w_mid: float,
    v_2: float,
    v_2_mid: float,
    v_3: float,
    v_3_mid: float,
    v_old: float,
    v_mid: float,
    nut_engaged: bool,
    r: float,
    d_12: float,
    d_23: float,
    d_34: float,
    h: float,
) -> float:
    """``E`` plus the chain dampers' work over ``h``, J: ``h d_ij (v_i - v_j) (v_i - v_j)_mid``
    per damper with the start-of-step (force) and mid-step speeds; the nut damper only while
    the play is closed (``nut_engaged``)."""
    E += h * d_12 * (r * w_old - v_2) * (r * w_mid - v_2_mid)
    E += h * d_23 * (v_2 - v_3) * (v_2_mid - v_3_mid)
    if nut_engaged:
        E += h * d_34 * (v_3 - v_old) * (v_3_mid - v_mid)
    return E


@njit(cache=True)
def two_mass_damper_loss(
    w_old: float, w_mid: float, v_old: float, v_mid: float, r: float, d: float, h: float
) -> float:
    """Work of the two-mass damper over ``h``, ``h d (r w_M - v_L) (r w_M - v_L)_mid``, J,
    with the start-of-step (force) and mid-step speeds."""
    return h * d * (r * w_old - v_old) * (r * w_mid - v_mid)


# ---- one plant sub-step of one axis, as the kernel sequences it ---------------------------


@njit(cache=True, inline="always")
def train_forces(
    c: AxisConst,
    theta_M: float,
    w_M: float,
    x_L: float,
    v_L: float,
    y_2: float,
    y_3: float,
    v_2: float,
    v_3: float,
    k_now: float,
) -> tuple[float, float, float, float]:
    """Drive-train forces from the states at the start of the sub-step; returns
    ``(k_now, F_a, F_m, F_23)``: the screw-dependent stiffness now (two-mass ``k``, four-mass
    ``k_23``; it follows the nut along the clamped screw if ``L_S > 0``), the force on the
    load (axial nut force), on the motor side (times ``r``: torque) and the four-mass screw
    spring, N | N m. The rigid body has none."""
    kind = c.kind
    if c.screw:
        k_S = screw_stiffness_at(c.k_S, c.L_S, c.x_S0 + x_L)
        k_now = series_stiffness(c.k_12, k_S, c.k_Mn) if kind == TWO_MASS else k_S
    if kind == TWO_MASS:
        F_a = two_mass_force(theta_M, w_M, x_L, v_L, c.r, k_now, c.d, c.b)
        return k_now, F_a, F_a, 0.0
    if kind == FOUR_MASS:
        F_m, F_23, F_a = four_mass_forces(
            theta_M, w_M, y_2, y_3, v_2, v_3, x_L, v_L, c.r, c.k_12, k_now, c.k_Mn,
            c.d_12, c.d_23, c.d_34, c.b,
        )  # fmt: skip
        return k_now, F_a, F_m, F_23
    return k_now, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def mechanics_substep(
    c: AxisConst,
    F_g: float,
    state: tuple[float, float, float, float, float, float, float, float],
    tau_M: float,
    tau_L: float,
    F_L: float,
    F_a: float,
    F_m: float,
    F_23: float,
    F_cp: float,
    v_q: float,
    E_loss: float,
    E_ext: float,
    h: float,
) -> tuple[
    tuple[float, float, float, float, float, float, float, float], float, float, float, float
]:
    """Advance one axis's mechanics over ``h``; returns ``(state, tau_f, F_f, E_loss, E_ext)``.

    ``state = (theta_M, w_M, x_L, v_L, y_2, y_3, v_2, v_3)``; the speeds by semi-implicit
    Euler with the bearing and slide friction secants implicit (:func:`rigid_step`,
    :func:`two_mass_step`), the four-mass chain (:func:`chain_step`), then the positions;
    ``F_g`` is the Maxwell-slip elements' force (explicit; the caller advances the elements
    with the new speed, :func:`~sim_core.friction.gms_advance`). Forces: motor torque
    ``tau_M`` and load ``tau_L`` (N m), load force ``F_L``, train forces ``F_a``, ``F_m``,
    ``F_23``, gantry force ``F_cp`` (N | N m); the partner carriage's speed ``v_q`` (as it
    stands when this axis is stepped) books half the beam damper's loss. Energies (J) are
    booked with the mid-step speeds the step implies.
    """
    th, w_old, x, v_old, y_2, y_3, v_2, v_3 = state
    kind = c.kind
    r = c.r
    n_g = c.gms_n
    c_M = bearing_secant(w_old, F_a, c.T_f, c.k_Td, c.B_M, c.w_eps)
    # the slide moves with the motor in the rigid body
    v_sl = r * w_old if kind == RIGID else v_old
    av = abs(v_sl)
    if av >= c.v_eps and av / c.v_s > c.u_flat:
        # sliding on the flat of the Stribeck curve: the same secant, bit for bit, without
        # its exp (AxisConst.u_flat)
        c_L = c.F_c / av + c.sigma
    else:
        c_L = slide_secant(v_sl, n_g, c.F_c, c.F_s, c.v_s, c.delta, c.sigma, c.v_eps)
    if kind == RIGID:
        w = rigid_step(w_old, tau_M, tau_L, F_L, F_cp, F_g, r, c.J_eq, c_M, c_L, h)
        v = r * w
    else:
        w, v = two_mass_step(
            w_old, v_old, tau_M, tau_L, F_m, F_a, F_L, F_cp, F_g, r, c.J_1, c.m_2, c_M, c_L, h
        )
    tf = c_M * w
    Ff = c_L * v + F_g
    w_m = 0.5 * (w + w_old)
    v_m = 0.5 * (v + v_old)
    E_loss += h * (tf * w_m + Ff * v_m)
    if kind == FOUR_MASS:
        v_2o, v_3o = v_2, v_3
        y_2, y_3, v_2, v_3 = chain_step(y_2, y_3, v_2o, v_3o, F_m, F_23, F_a, c.m_ch2, c.m_ch3, h)
        E_loss = four_mass_damper_loss(
            E_loss, w_old, w_m, v_2o, 0.5 * (v_2o + v_2), v_3o, 0.5 * (v_3o + v_3),
            v_old, v_m, F_a != 0.0, r, c.d_12, c.d_23, c.d_34, h,
        )  # fmt: skip
    elif kind == TWO_MASS and F_a != 0.0:
        E_loss += two_mass_damper_loss(w_old, w_m, v_old, v_m, r, c.d, h)
    E_ext += h * (tau_L * w_m + F_L * v_m)
    if c.coupled:
        # half the coupling damper loss on each side
        E_loss += h * 0.5 * c.d_cpl * (v_old - v_q) ** 2
    th += h * w
    x = r * th if kind == RIGID else x + h * v
    return (th, w, x, v, y_2, y_3, v_2, v_3), tf, Ff, E_loss, E_ext


@njit(cache=True, inline="always")
def stored_energy(
    c: AxisConst,
    state: tuple[float, float, float, float, float, float, float, float],
    k_now: float,
) -> float:
    """Kinetic + spring energy of one axis's mechanics, J (:func:`two_mass_energy`,
    :func:`four_mass_energy`; the rigid body ``J_eq w_M^2 / 2``)."""
    th, w, x, v, y_2, y_3, v_2, v_3 = state
    if c.kind == RIGID:
        return 0.5 * c.J_eq * w**2
    if c.kind == FOUR_MASS:
        return four_mass_energy(
            th, w, y_2, y_3, v_2, v_3, x, v, c.r, c.J_1, c.m_ch2, c.m_ch3, c.m_2, c.k_12,
            k_now, c.k_Mn, c.b,
        )  # fmt: skip
    return two_mass_energy(th, w, x, v, c.r, c.J_1, c.m_2, k_now, c.b)
