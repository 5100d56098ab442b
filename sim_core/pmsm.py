"""Permanent-magnet synchronous motor in the rotor dq frame, and its inverter.

Voltage equations (eq. 3-24..3-34), amplitude-invariant dq quantities (peak values)::

    L_d di_d/dt = u_d - R_s i_d + w_e L_q i_q
    L_q di_q/dt = u_q - R_s i_q - w_e (L_d i_d + psi_f)
    tau_M = 1.5 p (psi_f i_q + (L_d - L_q) i_d i_q)        (torque incl. reluctance term)
    w_e = p w_M,  theta_e = p theta_M
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ._fields import param, positive, require
from .transforms import abc_to_dq, dq_to_abc


def psi_f_from_k_T(k_T_rms: float, p: int) -> float:
    """Magnet flux linkage from a datasheet torque constant given per ampere rms.

    With amplitude-invariant dq currents, ``tau = 1.5 p psi_f i_q`` and ``i_q = sqrt(2) I_rms``,
    so ``psi_f = k_T / (1.5 sqrt(2) p)`` in Wb (k_T in N m / A_rms).
    """
    return k_T_rms / (1.5 * math.sqrt(2.0) * p)


@dataclass(frozen=True)
class PMSMParams:
    """What the motor is (rotor dq model)."""

    R_s: float = param("ohm", "stator resistance per phase")
    L_d: float = param("H", "d-axis inductance")
    L_q: float = param("H", "q-axis inductance")
    psi_f: float = param("Wb", "magnet flux linkage (peak, amplitude-invariant dq)")
    p: int = param("-", "pole pairs")
    J_M: float = param("kg m^2", "rotor inertia")
    i_max: float = param("A", "peak phase current limit (min of motor and drive module)")
    w_max: float = param("rad/s", "maximum mechanical speed")

    def __post_init__(self) -> None:
        positive(self, "R_s", "L_d", "L_q", "psi_f", "J_M", "i_max", "w_max")
        require(isinstance(self.p, int) and self.p >= 1, self, "p", "an integer >= 1")

    @property
    def k_T(self) -> float:
        """Torque constant at i_d = 0 in N m per peak ampere (eq. 3-16/3-17)."""
        return 1.5 * self.p * self.psi_f


@dataclass(frozen=True)
class InverterParams:
    """What the converter is: DC link of the SINAMICS S120 line module."""

    u_dc: float = param("V", "DC-link voltage")

    def __post_init__(self) -> None:
        positive(self, "u_dc")

    @property
    def u_max(self) -> float:
        """Largest dq voltage magnitude in the linear modulation range, u_dc / sqrt(3), in V."""
        return self.u_dc / math.sqrt(3.0)


@njit(cache=True)
def torque(i_d: float, i_q: float, psi_f: float, L_d: float, L_q: float, p: float) -> float:
    """Electromagnetic torque in N m: ``1.5 p (psi_f i_q + (L_d - L_q) i_d i_q)`` (eq. 3-9)."""
    return 1.5 * p * (psi_f * i_q + (L_d - L_q) * i_d * i_q)


@njit(cache=True)
def electrical_step(
    i_d: float,
    i_q: float,
    u_d: float,
    u_q: float,
    w_e: float,
    R_s: float,
    L_d: float,
    L_q: float,
    psi_f: float,
    h: float,
) -> tuple[float, float, float, float]:
    """One trapezoidal (Crank-Nicolson) step of the d/q voltage equations over ``h``.

    The coupled 2x2 system is solved exactly, so the step is A-stable and the energy balance
    ``u . i_m = R |i_m|^2 + d(0.75 (L_d i_d^2 + L_q i_q^2))/dt + EMF power`` holds for the
    mid-step current ``i_m``. Returns ``(i_d, i_q, i_d_m, i_q_m)`` in A.
    """
    a11 = L_d / h + 0.5 * R_s
    a12 = -0.5 * w_e * L_q
    a21 = 0.5 * w_e * L_d
    a22 = L_q / h + 0.5 * R_s
    b_d = u_d - R_s * i_d + w_e * L_q * i_q
    b_q = u_q - R_s * i_q - w_e * (L_d * i_d + psi_f)
    det = a11 * a22 - a12 * a21
    di_d = (b_d * a22 - a12 * b_q) / det
    di_q = (a11 * b_q - a21 * b_d) / det
    return i_d + di_d, i_q + di_q, i_d + 0.5 * di_d, i_q + 0.5 * di_q


@njit(cache=True)
def pwm_voltages(
    u_d: float, u_q: float, theta_e: float, u_dc: float, t: float, f_pwm: float
) -> tuple[float, float]:
    """Switched inverter output in dq (V) at time ``t`` (sec. 3.5.2).

    Triangle carrier in [-1, 1] at ``f_pwm``; each leg is at +-u_dc/2 as its reference
    (plus the min-max zero sequence, equivalent to space-vector modulation) is above or
    below the carrier.
    """
    ph = (t * f_pwm) % 1.0
    c = 4.0 * ph - 1.0 if ph < 0.5 else 3.0 - 4.0 * ph
    ua, ub, uc = dq_to_abc(u_d, u_q, 0.0, theta_e)
    u0 = -0.5 * (max(ua, max(ub, uc)) + min(ua, min(ub, uc)))
    half = 0.5 * u_dc
    sa = half if (ua + u0) / half > c else -half
    sb = half if (ub + u0) / half > c else -half
    sc = half if (uc + u0) / half > c else -half
    d, q, _ = abc_to_dq(sa, sb, sc, theta_e)
    return d, q
