"""Simplified position loop (eq. 4-1..4-3) against the simulated cascade."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from sim_core import SolverConfig, Step, simulate
from sim_core.analytic import kv_bound, position_loop_tf, velocity_loop_T_v

from ._helpers import frictionless

T_V = 0.01  # s, chosen: slow against the 1 ms position and 125 us speed sampling
STEP = 1e-3  # m: small, so no limit is reached


def _linear_axis(kv: float):
    """Rigid, frictionless Y1 with a P speed loop (K_i = 0) and no speed filter, so the
    closed speed loop is the first-order lag T_v = J / K_p of eq. 4-1."""
    base = frictionless("Y1")
    tm = base.params.two_mass()
    J = tm.J_1 + tm.m_2 * tm.r**2
    return frictionless("Y1", kv=kv, K_p_w=J / T_V, K_i_w=0.0, f_lp=0.0)


def _step(kv: float, duration: float = 0.5):
    r = simulate(
        _linear_axis(kv),
        Step(STEP, 0.0, 0.0),
        duration,
        rigid=True,
        solver=SolverConfig(T_rec=62.5e-6 * 4),
    )
    return r.t, r.x_L


def test_T_v_and_bound_formulas() -> None:
    assert velocity_loop_T_v(100.0) == pytest.approx(0.01)
    assert velocity_loop_T_v(100.0, 400.0) == pytest.approx(500.0 / 40000.0)
    assert kv_bound(0.01) == pytest.approx(25.0)


@pytest.mark.parametrize("kv", [10.0, 20.0])
def test_step_response_matches_eq_4_2(kv: float) -> None:
    t, x = _step(kv)
    _, y = signal.step(signal.lti(*position_loop_tf(kv, T_V)), T=t)
    assert np.max(np.abs(x / STEP - y)) < 0.03


def _overshoot(kv: float) -> float:
    _, x = _step(kv, 0.6)
    return float(np.max(x) / STEP - 1.0)


def test_kv_below_bound_does_not_overshoot_above_it_does() -> None:
    bound = kv_bound(T_V)
    assert _overshoot(0.8 * bound) < 0.005
    # 4x the bound: damping ratio 0.5, analytic overshoot exp(-pi z / sqrt(1 - z^2)) = 16.3 %
    zeta = 1.0 / (2.0 * math.sqrt(4.0 * bound * T_V))
    expected = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert _overshoot(4.0 * bound) == pytest.approx(expected, abs=0.03)


def test_far_above_the_bound_the_sampled_cascade_goes_unstable() -> None:
    """eq. 4-2 alone is stable for any Kv; the real loop's sampling and speed-loop delays make
    it unstable far above the bound (here 60x): the oscillation grows into a limit cycle set
    by the torque limit instead of decaying as it does at 0.8x."""
    bound = kv_bound(T_V)
    for factor, unstable in ((0.8, False), (60.0, True)):
        t, x = _step(factor * bound, 1.0)
        tail = np.max(np.abs(x[t > 0.9] / STEP - 1.0))
        assert bool(tail > 0.5) == unstable, (factor, tail)
