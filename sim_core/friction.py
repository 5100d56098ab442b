"""Friction laws: Stribeck (eq. 3-77), guideway (eq. 3-69..3-73), bearing (eq. 3-50).

Each friction force is applied in the kernel through its secant ``c(v) = F(v) / v >= 0`` and
integrated implicitly, so a stiff Coulomb law neither chatters nor destabilises the step;
``sign(v)`` is regularised linearly below ``v_eps`` (the sticking band).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ._fields import non_negative, param, positive, require


@dataclass(frozen=True)
class StribeckParams:
    """Nut/screw friction at the load, eq. 3-77 (N for linear axes, N m for rotary)."""

    F_c: float = param("N | N m", "Coulomb friction at the load")
    F_s: float = param("N | N m", "static (breakaway) friction at the load, >= F_c")
    v_s: float = param("m/s | rad/s", "Stribeck velocity")
    delta: float = param("-", "Stribeck exponent")
    sigma: float = param("N s/m | N m s/rad", "viscous friction coefficient at the load")
    v_eps: float = param("m/s | rad/s", "sticking band: sign(v) regularised below this speed")

    def __post_init__(self) -> None:
        non_negative(self, "F_c", "sigma")
        positive(self, "v_s", "delta", "v_eps")
        require(self.F_s >= self.F_c, self, "F_s", f">= F_c = {self.F_c}")


@dataclass(frozen=True)
class GuidewayParams:
    """Profile-rail guideway friction, eq. 3-69..3-73: F = F_gw0 + mu F_E + c_gw v."""

    F_gw0: float = param("N", "no-load friction of all carriage blocks")
    mu_gw: float = param("-", "load-dependent friction coefficient")
    F_R: float = param("N", "radial load on the blocks")
    F_Lat: float = param("N", "lateral load on the blocks")
    X_gw: float = param("-", "radial load factor X (eq. 3-70)")
    Y_gw: float = param("-", "lateral load factor Y (eq. 3-70)")
    c_gw: float = param("N s/m", "viscous guideway friction (eq. 3-73)")

    def __post_init__(self) -> None:
        non_negative(self, "F_gw0", "mu_gw", "F_R", "F_Lat", "X_gw", "Y_gw", "c_gw")

    @property
    def F_0(self) -> float:
        """Load-dependent constant part F_0 = F_gw0 + mu F_E, F_E = X F_R + Y F_L (eq. 3-70/72)."""
        return self.F_gw0 + self.mu_gw * (self.X_gw * self.F_R + self.Y_gw * self.F_Lat)


@dataclass(frozen=True)
class BearingParams:
    """Motor-side friction torque, eq. 3-50: T_b = T_f + T_d with T_d = k_Td |F_a|."""

    T_f: float = param("N m", "load-free friction torque at the motor shaft")
    k_Td: float = param("N m/N", "load-dependent friction torque per newton of axial nut force")
    B_M: float = param("N m s/rad", "viscous friction at the motor shaft")
    w_eps: float = param("rad/s", "sticking band of the motor-side friction")

    def __post_init__(self) -> None:
        non_negative(self, "T_f", "k_Td", "B_M")
        positive(self, "w_eps")


@njit(cache=True)
def stribeck(
    v: float, F_c: float, F_s: float, v_s: float, delta: float, sigma: float, v_eps: float
) -> float:
    """Stribeck friction force (eq. 3-77) with sign(v) regularised below ``v_eps``.

    ``F = (F_c + (F_s - F_c) exp(-|v / v_s|^delta)) sat(v / v_eps) + sigma v``
    """
    g = F_c + (F_s - F_c) * math.exp(-((abs(v) / v_s) ** delta))
    s = v / v_eps
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    return g * s + sigma * v


@njit(cache=True)
def stribeck_secant(
    v: float, F_c: float, F_s: float, v_s: float, delta: float, sigma: float, v_eps: float
) -> float:
    """Secant ``F(v) / v >= 0`` of :func:`stribeck`, finite at v = 0."""
    g = F_c + (F_s - F_c) * math.exp(-((abs(v) / v_s) ** delta))
    av = abs(v)
    if av < v_eps:
        return g / v_eps + sigma
    return g / av + sigma
