"""Drive trains: belt + driven-nut ballscrew (linear) and harmonic drive (rotary).

Every axis is reduced to one two-mass model in load coordinates (eq. 3-65/3-66): a motor-side
inertia ``J_1`` (motor, pulleys, rotating nut) turning ``theta_M``, a transmission ``r`` (load
units per motor radian: m/rad or rad/rad), and the load ``m_2`` at ``x_L`` joined by a spring
``k`` and damper ``d`` acting on the deflection ``r theta_M - x_L`` (optionally with a backlash
dead band ``b`` centred on the output).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ._fields import non_negative, param, positive, require


@njit(cache=True)
def screw_stiffness_at(k_S_mid: float, L_S: float, a: float) -> float:
    """Axial stiffness of a screw clamped at both ends with the nut at ``a`` from one end.

    The two screw sections act in parallel: ``k = EA / a + EA / (L_S - a)
    = k_S_mid L_S^2 / (4 a (L_S - a))`` (N/m), lowest at mid-span; ``a`` is clipped to
    5..95 % of the length (the clamped ends are not ideal).
    """
    a = min(max(a, 0.05 * L_S), 0.95 * L_S)
    return k_S_mid * L_S * L_S / (4.0 * a * (L_S - a))


def screw_axial_stiffness(d_core: float, L_S: float, E: float = 210e9) -> float:
    """Axial stiffness of a screw clamped at both ends, weakest (mid-span) point, in N/m.

    ``k_S = 4 E A / L_S`` with ``A = pi d_core^2 / 4`` (fixed-fixed, nut at mid-span).
    """
    return 4.0 * E * math.pi * d_core**2 / 4.0 / L_S


@dataclass(frozen=True)
class LinearTrainParams:
    """Toothed belt (ratio ``i_belt``) driving the nut of a fixed ballscrew, and the carriage."""

    i_belt: float = param("-", "belt ratio w_M / w_nut")
    EA_belt: float = param("N", "belt stiffness factor EA (eq. 3-38)")
    l_belt: float = param("m", "free belt span length on the tight side (eq. 3-38)")
    d_w1: float = param("m", "motor pulley pitch diameter (eq. 3-48)")
    lead: float = param("m", "ballscrew lead h_S")
    k_S: float = param("N/m", "screw axial stiffness at the weakest point (eq. 3-57)")
    k_Mn: float = param("N/m", "nut axial stiffness (eq. 3-58)")
    J_nut: float = param("kg m^2", "rotating nut + driven pulley inertia at the nut")
    m_L: float = param("kg", "carriage + nut + load mass moved by this drive")
    D: float = param("-", "relative damping of the dominant flexibility (eq. 3-66)")
    backlash: float = param("m", "total axial play (dead band), 0 for a preloaded nut")
    n_masses: int = param("-", "2 = reduced two-mass model (eq. 3-65), 4 = four-mass chain", 2)
    pulley_share: float = param(
        "-", "share of J_nut in the driven pulley (J_K), the rest is the nut (J_S)", 0.5
    )
    L_S: float = param("m", "clamped screw length; > 0 makes k_S depend on the nut position", 0.0)
    x_S0: float = param("m", "nut position along the screw at x_L = 0", 0.0)

    def __post_init__(self) -> None:
        positive(self, "i_belt", "EA_belt", "l_belt", "d_w1", "lead", "k_S", "k_Mn", "m_L")
        non_negative(self, "J_nut", "D", "backlash")
        require(self.n_masses in (2, 4), self, "n_masses", "2 or 4")
        require(0.0 <= self.pulley_share <= 1.0, self, "pulley_share", "in [0, 1]")
        non_negative(self, "L_S", "x_S0")

    @property
    def c_DT(self) -> float:
        """Belt torsional stiffness at the motor shaft, c_DT = d_w1^2 / 2 EA / l_R, N m/rad
        (eq. 3-38, 3-48)."""
        return self.d_w1**2 / 2.0 * self.EA_belt / self.l_belt

    @property
    def k_12(self) -> float:
        """Belt stiffness as a translational spring, (2 pi / h_S)^2 i^2 c_DT, N/m
        (eq. 3-55/3-56; the belt spring seen from the nut is i^2 c_DT)."""
        return (2.0 * math.pi / self.lead) ** 2 * self.i_belt**2 * self.c_DT


@dataclass(frozen=True)
class RotaryTrainParams:
    """Harmonic Drive actuator output (ratio ``i_g``) carrying a rotary table or head."""

    i_g: float = param("-", "gear ratio w_M / w_out")
    k_g: float = param("N m/rad", "torsional stiffness at the output")
    J_L: float = param("kg m^2", "load inertia at the output")
    D: float = param("-", "relative damping of the gear flexibility (eq. 3-66)")
    backlash: float = param("rad", "angular play at the output, 0 for a harmonic drive")

    def __post_init__(self) -> None:
        positive(self, "i_g", "k_g", "J_L")
        non_negative(self, "D", "backlash")


@dataclass(frozen=True)
class TwoMass:
    """Reduced two-mass model in load coordinates (what the kernel integrates).

    Attributes: ``J_1`` motor-side inertia (kg m^2), ``r`` load units per motor rad,
    ``m_2`` load mass (kg) or inertia (kg m^2), ``k`` stiffness (N/m or N m/rad),
    ``d`` damping (N s/m or N m s/rad), ``b`` backlash (m or rad).
    """

    J_1: float
    r: float
    m_2: float
    k: float
    d: float
    b: float

    @property
    def m_1(self) -> float:
        """Motor-side inertia seen at the load, J_1 / r^2 (eq. 3-51/3-52)."""
        return self.J_1 / self.r**2


def reduce_linear(train: LinearTrainParams, J_M: float, x_L: float | None = None) -> TwoMass:
    """Belt + ballscrew to the two-mass model (eq. 3-51..3-58, 3-65, 3-66).

    All rotating inertia (motor, pulleys, nut) sits left of the screw spring, the weakest
    link, so it forms ``m_1``; belt, screw and nut springs act in series (eq. 3-65). The
    damping ``d`` is set at mid-span; with ``x_L`` (m) and ``L_S > 0`` the stiffness is the
    one at that carriage position (:func:`screw_stiffness_at`), as the kernel uses it.
    """
    r = train.lead / (2.0 * math.pi * train.i_belt)
    J_1 = J_M + train.J_nut / train.i_belt**2
    k = 1.0 / (1.0 / train.k_12 + 1.0 / train.k_S + 1.0 / train.k_Mn)
    d = 2.0 * train.D * math.sqrt(train.m_L * k)
    if x_L is not None and train.L_S > 0.0:
        k_S = screw_stiffness_at(train.k_S, train.L_S, train.x_S0 + x_L)
        k = 1.0 / (1.0 / train.k_12 + 1.0 / k_S + 1.0 / train.k_Mn)
    return TwoMass(J_1=J_1, r=r, m_2=train.m_L, k=k, d=d, b=train.backlash)


def reduce_rotary(train: RotaryTrainParams, J_M: float) -> TwoMass:
    """Harmonic drive to the two-mass model: r = 1 / i_g, d = 2 D sqrt(J_L k) (eq. 3-66)."""
    k = train.k_g
    d = 2.0 * train.D * math.sqrt(train.J_L * k)
    return TwoMass(J_1=J_M, r=1.0 / train.i_g, m_2=train.J_L, k=k, d=d, b=train.backlash)


@dataclass(frozen=True)
class FourMass:
    """Four point masses of the feed drive (eq. 3-59..3-62), their springs and dampers, in
    load coordinates (kg, N/m, N s/m)."""

    m: tuple[float, float, float, float]
    k_12: float
    k_23: float
    k_34: float
    d: tuple[float, float, float]


def four_mass(train: LinearTrainParams, J_M: float, x_L: float | None = None) -> FourMass:
    """Zirn's four-mass model of the feed drive (eq. 3-51..3-62).

    Mass 1: motor (seen at the nut, ``J_M' = u^2 J_M``, eq. 3-52) and half the driven pulley
    ``J_K``; the belt is the coupling spring ``k_12`` (eq. 3-56); mass 2: the other half of the
    pulley and half the rotating nut ``J_S``; ``k_23 = k_S`` the screw (eq. 3-57); mass 3: the
    other half of the nut; ``k_34 = k_M`` the nut (eq. 3-58); mass 4: slide + load (eq.
    3-62). ``J_K + J_S = J_nut`` split by ``pulley_share``. Lumped either side of the weakest
    spring they give :func:`reduce_linear` (eq. 3-65). Each spring is damped with the
    relative damping ``D`` of its own two-mass mode, ``d = 2 D sqrt(k m_i m_j / (m_i + m_j))``.
    With ``x_L`` (m) and ``L_S > 0``, ``k_23`` is the screw at that carriage position.
    """
    g2 = (2.0 * math.pi / train.lead) ** 2
    J_Mp = J_M * train.i_belt**2  # eq. 3-52: u = w_M / w_nut
    J_K = train.pulley_share * train.J_nut
    J_S = train.J_nut - J_K
    m1 = g2 * (J_Mp + J_K / 2.0)  # eq. 3-59
    m2 = g2 * (J_S / 2.0 + J_K / 2.0)  # eq. 3-60
    m3 = g2 * J_S / 2.0  # eq. 3-61
    m4 = train.m_L  # eq. 3-62 (nut mass counted in m_L)
    ks = (train.k_12, train.k_S, train.k_Mn)
    ms = (m1, m2, m3, m4)
    d = tuple(2.0 * train.D * math.sqrt(k * _series(ms[i], ms[i + 1])) for i, k in enumerate(ks))
    k_23 = train.k_S
    if x_L is not None and train.L_S > 0.0:
        # the screw at that carriage position (damping stays at its mid-span value)
        k_23 = screw_stiffness_at(train.k_S, train.L_S, train.x_S0 + x_L)
    return FourMass(m=ms, k_12=ks[0], k_23=k_23, k_34=ks[2], d=d)  # type: ignore[arg-type]


def _series(a: float, b: float) -> float:
    """Effective mass of two masses on one spring; a zero mass leaves the other."""
    if a <= 0.0 or b <= 0.0:
        return max(a, b)
    return a * b / (a + b)
