"""Closed-form cross-checks of the cascade (sec. 4.4, Zirn 2005).

Simplified position loop: the closed speed loop as a first-order lag ``T_v`` (eq. 4-1), the
position loop ``G_x(s) = Kv / (T_v s^2 + s + Kv)`` (eq. 4-2) and the gain bound
``Kv <= 1 / (4 T_v)`` (eq. 4-3). Note on eq. 4-3: the second-order loop of eq. 4-2 is stable
for every Kv > 0; the bound is where its poles turn complex (damping ratio 1), i.e. the
largest Kv without overshoot. Beyond it the real axis overshoots, and with the sampling and
filter delays of the real cascade it eventually goes unstable (in the simulated cascade with
a 1 ms position cycle and T_v = 10 ms: stable at 0.8x and 4x the bound, a growing
oscillation at 60x; see ``tests/sim_core/test_analytic.py``).
"""

from __future__ import annotations

import math

from .mechanics import TwoMass


def velocity_loop_T_v(k: float, w_0: float | None = None) -> float:
    """Equivalent time constant of the closed speed loop, s (eq. 4-1).

    ``k`` is the speed-loop gain K_p / J in 1/s; with ``w_0`` (the dominant resonance, rad/s)
    the position is measured directly at the load: ``T_v = (k + w_0) / (k w_0)``; without it
    (indirect, motor encoder) ``T_v = 1 / k``.
    """
    if k <= 0:
        raise ValueError(f"k = {k!r}: must be > 0")
    if w_0 is None:
        return 1.0 / k
    if w_0 <= 0:
        raise ValueError(f"w_0 = {w_0!r}: must be > 0")
    return (k + w_0) / (k * w_0)


def kv_bound(T_v: float) -> float:
    """Largest aperiodic position-loop gain ``1 / (4 T_v)`` in 1/s (eq. 4-3)."""
    if T_v <= 0:
        raise ValueError(f"T_v = {T_v!r}: must be > 0")
    return 1.0 / (4.0 * T_v)


def position_loop_tf(kv: float, T_v: float) -> tuple[list[float], list[float]]:
    """``(num, den)`` of ``G_x(s) = Kv / (T_v s^2 + s + Kv)`` for ``scipy.signal`` (eq. 4-2)."""
    return [kv], [T_v, 1.0, kv]


def two_mass_frequencies(tm: TwoMass) -> tuple[float, float, float]:
    """Resonance ``w_0``, anti-resonance ``w_N`` (rad/s) and inertia ratio ``lambda``.

    Seen from the motor: ``w_N = sqrt(k / m_2)``, ``w_0 = sqrt(k (1/m_1 + 1/m_2))`` and
    ``lambda = (w_N / w_0)^2 = m_1 / (m_1 + m_2)``, the motor's share of the inertia
    (eq. 4-5).
    """
    m_1 = tm.m_1
    w_N = math.sqrt(tm.k / tm.m_2)
    w_0 = math.sqrt(tm.k * (1.0 / m_1 + 1.0 / tm.m_2))
    return w_0, w_N, (w_N / w_0) ** 2


def velocity_loop_tf(
    kappa_p: float, theta: float, lam: float, w_0: float
) -> tuple[list[float], list[float]]:
    """Closed speed loop with P control of a two-mass plant (eq. 4-6, 4-7), d = 0.

    ``G_v = (kappa/lam s^2 + w_0^2 kappa) / (s^3 + kappa/lam s^2 + w_0^2 s + w_0^2 kappa)``
    with ``kappa = kappa_p / theta`` (1/s), ``theta`` the total inertia, ``lam`` the motor's
    share (eq. 4-5). (The thesis prints the denominator's first ``+`` as a product.)
    """
    kappa = kappa_p / theta
    return [kappa / lam, 0.0, w_0**2 * kappa], [1.0, kappa / lam, w_0**2, w_0**2 * kappa]
