"""abc <-> dq transforms (eq. 3-21..3-23, 3-35..3-37)."""

from __future__ import annotations

import cmath
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core.transforms import abc_to_dq, dq_to_abc

finite = st.floats(-1e3, 1e3, allow_nan=False)
angle = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(finite, finite, finite, angle)
def test_abc_dq_abc_round_trip(x_a: float, x_b: float, x_c: float, theta: float) -> None:
    back = dq_to_abc(*abc_to_dq(x_a, x_b, x_c, theta), theta)
    np.testing.assert_allclose(
        back, (x_a, x_b, x_c), rtol=0, atol=1e-9 * (1 + abs(x_a) + abs(x_b) + abs(x_c))
    )


@settings(max_examples=200, deadline=None)
@given(finite, finite, angle)
def test_dq_abc_dq_round_trip(x_d: float, x_q: float, theta: float) -> None:
    d, q, z = abc_to_dq(*dq_to_abc(x_d, x_q, 0.0, theta), theta)
    np.testing.assert_allclose((d, q, z), (x_d, x_q, 0.0), atol=1e-9 * (1 + abs(x_d) + abs(x_q)))


@settings(max_examples=100, deadline=None)
@given(st.floats(0.1, 100.0), angle, st.floats(-math.pi, math.pi))
def test_amplitude_invariant_balanced_set(X: float, theta: float, phi: float) -> None:
    """A balanced set of peak X at phase phi is a dq vector of length X at angle phi."""
    tw = 2 * math.pi / 3
    abc = [X * math.cos(theta + phi - k * tw) for k in range(3)]
    d, q, z = abc_to_dq(*abc, theta)
    # the dq vector d + jq is X exp(j phi): length X, angle phi (no wrap-around issue)
    assert abs(complex(d, q) - X * cmath.exp(1j * phi)) < 1e-9 * X
    assert abs(z) < 1e-9 * X
