"""Clarke/Park transforms between phase (abc) and rotor (dq0) quantities.

Amplitude-invariant form (eq. 3-21..3-23, 3-35..3-37): a balanced set of phase quantities
with peak value X maps to a dq vector of length X. So ``i_q`` is a peak phase current in A.
"""

from __future__ import annotations

import math

from numba import njit

_TWO_PI_3 = 2.0 * math.pi / 3.0


@njit(cache=True)
def abc_to_dq(x_a: float, x_b: float, x_c: float, theta_e: float) -> tuple[float, float, float]:
    """Phase quantities to the rotor frame (eq. 3-21..3-23).

    Parameters
    ----------
    x_a, x_b, x_c : float
        Phase quantities (V or A).
    theta_e : float
        Electrical rotor angle in rad (d axis along the magnet flux).

    Returns
    -------
    x_d, x_q, x_0 : float
        Direct, quadrature and zero-sequence components (same unit as input).
    """
    c0 = math.cos(theta_e)
    c1 = math.cos(theta_e - _TWO_PI_3)
    c2 = math.cos(theta_e + _TWO_PI_3)
    s0 = math.sin(theta_e)
    s1 = math.sin(theta_e - _TWO_PI_3)
    s2 = math.sin(theta_e + _TWO_PI_3)
    x_d = (2.0 / 3.0) * (x_a * c0 + x_b * c1 + x_c * c2)
    x_q = -(2.0 / 3.0) * (x_a * s0 + x_b * s1 + x_c * s2)
    x_0 = (x_a + x_b + x_c) / 3.0
    return x_d, x_q, x_0


@njit(cache=True)
def dq_to_abc(x_d: float, x_q: float, x_0: float, theta_e: float) -> tuple[float, float, float]:
    """Rotor-frame quantities back to phase quantities (eq. 3-35..3-37), inverse of
    :func:`abc_to_dq`."""
    x_a = x_d * math.cos(theta_e) - x_q * math.sin(theta_e) + x_0
    x_b = x_d * math.cos(theta_e - _TWO_PI_3) - x_q * math.sin(theta_e - _TWO_PI_3) + x_0
    x_c = x_d * math.cos(theta_e + _TWO_PI_3) - x_q * math.sin(theta_e + _TWO_PI_3) + x_0
    return x_a, x_b, x_c
