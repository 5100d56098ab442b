"""Cascaded axis control as on SINUMERIK 840D sl / SINAMICS S120 (sec. 4.4, Fig. 4-8).

Position P (``kv`` in 1/s) -> speed PI (torque limit, optional setpoint ramp, measurement
low-pass) -> d/q current PI with decoupling, each at its own sample time. Every PI computes its
output, limits it, and updates its integrator from the limited output (anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ._fields import non_negative, param, positive, require

KV_SIEMENS_TO_SI = 1000.0 / 60.0
"""1 (m/min)/mm in 1/s: 16.6667 (eq. 4-4)."""


def kv_from_siemens(kv_m_min_mm: float) -> float:
    """Position-loop gain from (m/min)/mm to 1/s (eq. 4-4)."""
    return kv_m_min_mm * KV_SIEMENS_TO_SI


def kv_to_siemens(kv: float) -> float:
    """Position-loop gain from 1/s to (m/min)/mm (eq. 4-4)."""
    return kv / KV_SIEMENS_TO_SI


@dataclass(frozen=True)
class CurrentControlConfig:
    """d/q current PI with decoupling; gains from the bandwidth: k_p = alpha_c L,
    k_i = alpha_c R."""

    alpha_c: float = param("rad/s", "current-loop bandwidth", 2.0 * math.pi * 800.0)
    field_weakening: bool = param("0/1", "negative i_d above base speed (eq. 3-18..3-20)", True)

    def __post_init__(self) -> None:
        positive(self, "alpha_c")


@dataclass(frozen=True)
class SpeedControlConfig:
    """Speed PI on the motor shaft, output limited to +-tau_max."""

    K_p_w: float = param("N m s/rad", "speed-controller proportional gain")
    K_i_w: float = param("N m/rad", "speed-controller integral gain (K_p / T_n)")
    tau_max: float = param("N m", "torque limit of the speed-controller output")
    ramp_rpm_s: float = param("rpm/s", "speed-setpoint ramp limit, inf = off", math.inf)
    f_lp: float = param("Hz", "speed-measurement low-pass cut-off, 0 = off", 100.0)

    def __post_init__(self) -> None:
        positive(self, "K_p_w", "tau_max")
        require(self.ramp_rpm_s > 0, self, "ramp_rpm_s", "> 0 (inf = off)")
        non_negative(self, "K_i_w", "f_lp")


@dataclass(frozen=True)
class PositionControlConfig:
    """Position P controller with optional speed and torque feedforward."""

    kv: float = param("1/s", "position-loop gain Kv (16.6667 x the (m/min)/mm value)")
    speed_feedforward: bool = param("0/1", "add the setpoint velocity to the speed setpoint", False)
    torque_feedforward: bool = param("0/1", "add J_eq times setpoint acceleration", False)

    def __post_init__(self) -> None:
        non_negative(self, "kv")


@dataclass(frozen=True)
class AxisConfig:
    """How one axis is controlled."""

    current: CurrentControlConfig
    speed: SpeedControlConfig
    position: PositionControlConfig


@dataclass(frozen=True)
class SolverConfig:
    """How the cascade is simulated: rates, sub-steps, inverter model, recording."""

    T_c: float = param("s", "current-control period (16 kHz)", 62.5e-6)
    n_speed: int = param("-", "speed-control period in current periods (8 kHz)", 2)
    n_position: int = param("-", "position-control period in current periods (1 kHz)", 16)
    n_sub: int = param("-", "plant sub-steps per current period (averaged inverter)", 1)
    pwm: bool = param("0/1", "triangle-carrier PWM instead of the averaged inverter", False)
    f_pwm: float = param("Hz", "PWM carrier frequency (sec. 3.5.2)", 2000.0)
    n_sub_pwm: int = param("-", "plant sub-steps per current period with PWM", 32)
    T_rec: float = param("s", "recording period (a multiple of T_c)", 1e-3)

    def __post_init__(self) -> None:
        positive(self, "T_c", "f_pwm", "T_rec")
        for name in ("n_speed", "n_position", "n_sub", "n_sub_pwm"):
            v = getattr(self, name)
            require(isinstance(v, int) and v >= 1, self, name, "an integer >= 1")
        require(self.n_position % self.n_speed == 0, self, "n_position", "a multiple of n_speed")
        n = self.T_rec / self.T_c
        require(abs(n - round(n)) < 1e-9 and round(n) >= 1, self, "T_rec", "a multiple of T_c")
        if self.pwm:
            carrier_steps = 1.0 / (self.f_pwm * self.T_c / self.n_sub_pwm)
            require(carrier_steps >= 32, self, "n_sub_pwm", "fine enough: >= 32 steps per carrier")

    @property
    def T_w(self) -> float:
        """Speed-control period in s."""
        return self.T_c * self.n_speed

    @property
    def T_x(self) -> float:
        """Position-control period in s."""
        return self.T_c * self.n_position


@njit(cache=True)
def pi_step(
    e: float, u_i: float, k_p: float, k_i: float, T_s: float, u_min: float, u_max: float
) -> tuple[float, float]:
    """One PI update with anti-windup; returns ``(u_limited, u_i_next)``.

    ``u = k_p e + u_i``, ``u_lim = clip(u)``, ``u_i += T_s k_i (e + (u_lim - u) / k_p)``:
    the integrator follows the limited output (back-calculation with gain 1 / k_p).
    """
    u = k_p * e + u_i
    u_lim = min(max(u, u_min), u_max)
    if k_p > 0.0:
        u_i = u_i + T_s * k_i * (e + (u_lim - u) / k_p)
    else:
        u_i = min(max(u_i + T_s * k_i * e, u_min), u_max)
    return u_lim, u_i


@njit(cache=True)
def current_step(
    i_d_ref: float,
    i_q_ref: float,
    i_d: float,
    i_q: float,
    I_d: float,
    I_q: float,
    w_e: float,
    R_s: float,
    L_d: float,
    L_q: float,
    psi_f: float,
    alpha_c: float,
    u_max: float,
    T_c: float,
) -> tuple[float, float, float, float]:
    """d/q current PI with decoupling and the voltage limit; returns ``(u_d, u_q, I_d, I_q)``.

    ``k_p = alpha_c L``, ``k_i = alpha_c R_s``; decoupling ``-w_e L_q i_q`` (d) and
    ``+w_e (L_d i_d + psi_f)`` (q); the voltage vector is scaled back onto the circle
    ``u_max`` and each integrator follows the limited voltage (anti-windup).
    """
    kp_d = alpha_c * L_d
    kp_q = alpha_c * L_q
    k_i = alpha_c * R_s
    e_d = i_d_ref - i_d
    e_q = i_q_ref - i_q
    vd = kp_d * e_d + I_d - w_e * L_q * i_q
    vq = kp_q * e_q + I_q + w_e * (L_d * i_d + psi_f)
    mag = math.sqrt(vd * vd + vq * vq)
    sc = u_max / mag if mag > u_max else 1.0
    u_d = vd * sc
    u_q = vq * sc
    I_d += T_c * k_i * (e_d + (u_d - vd) / kp_d)
    I_q += T_c * k_i * (e_q + (u_q - vq) / kp_q)
    return u_d, u_q, I_d, I_q


@njit(cache=True)
def current_references(
    tau_ref: float,
    w_e: float,
    psi_f: float,
    L_d: float,
    L_q: float,
    p: float,
    u_max: float,
    i_max: float,
    field_weakening: bool,
) -> tuple[float, float]:
    """Torque setpoint to a feasible ``(i_d_ref, i_q_ref)`` in A.

    Below base speed i_d = 0 (eq. 3-16/3-17). Above it (eq. 3-18..3-20) the steady-state
    flux linkage ``sqrt((psi_f + L_d i_d)^2 + (L_q i_q)^2)`` must stay within
    ``0.9 u_max / |w_e|`` (10 % headroom for the resistive drop and control): i_d is made
    as negative as that needs (at most ``-0.9 i_max``), and i_q is limited by what the
    voltage and the current limit ``i_max`` leave. i_q includes the reluctance term.
    """
    k_t0 = 1.5 * p * psi_f
    i_q = min(max(tau_ref / k_t0, -i_max), i_max)
    i_d = 0.0
    psi_lim = 0.9 * u_max / abs(w_e) if w_e != 0.0 else math.inf
    if field_weakening and psi_f * psi_f + (L_q * i_q) ** 2 > psi_lim * psi_lim:
        rad = psi_lim * psi_lim - (L_q * i_q) ** 2
        i_d = (math.sqrt(rad) - psi_f) / L_d if rad > 0.0 else -psi_f / L_d
        i_d = min(max(i_d, -0.9 * i_max), 0.0)
    iq_lim = math.sqrt(max(i_max * i_max - i_d * i_d, 0.0))
    if field_weakening:
        rad = psi_lim * psi_lim - (psi_f + L_d * i_d) ** 2
        iq_lim = min(iq_lim, math.sqrt(max(rad, 0.0)) / L_q)
    k_t = 1.5 * p * (psi_f + (L_d - L_q) * i_d)
    return i_d, min(max(tau_ref / k_t, -iq_lim), iq_lim)
