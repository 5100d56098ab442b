"""PMSM torque (incl. reluctance term), field weakening, voltage limit, PWM."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core import GEISS_AXES, SolverConfig, Trapezoid, simulate, with_overrides
from sim_core.pmsm import torque

cur = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    cur,
    cur,
    st.floats(0.05, 0.3),
    st.floats(1e-3, 2e-2),
    st.floats(1e-3, 2e-2),
    st.integers(1, 8),
    st.floats(1.0, 1000.0),
)
def test_torque_is_the_emf_power_over_speed(i_d, i_q, psi_f, L_d, L_q, p, w_M) -> None:
    """tau w_M = 1.5 (e_d i_d + e_q i_q) with the rotational EMFs of the voltage equations,
    e_d = -w_e L_q i_q and e_q = w_e (L_d i_d + psi_f)."""
    w_e = p * w_M
    p_emf = 1.5 * (-w_e * L_q * i_q * i_d + w_e * (L_d * i_d + psi_f) * i_q)
    assert torque(i_d, i_q, psi_f, L_d, L_q, p) * w_M == pytest.approx(p_emf, rel=1e-9, abs=1e-9)


def test_torque_is_k_T_i_q_at_zero_i_d() -> None:
    m = GEISS_AXES["X"].params.motor
    assert torque(0.0, 10.0, m.psi_f, m.L_d, m.L_q, m.p) == pytest.approx(m.k_T * 10.0)
    assert m.k_T == pytest.approx(1.5 * 4 * m.psi_f)


def _fast_move(T_rec: float = 1e-3, **ov: float):
    # 1.6 m/s on X: 4500 rpm at the motor, above the base speed (~4150 rpm at 600 V)
    axis = with_overrides(GEISS_AXES["X"], {"L_q": 9e-3, "speed_feedforward": 1, **ov})
    prof = Trapezoid(2.0, 1.6, 4.0, 0.0, 0.01)
    return simulate(axis, prof, 1.8, solver=SolverConfig(T_rec=T_rec))


def test_field_weakening_above_base_speed_with_reluctance_torque() -> None:
    r = _fast_move(T_rec=62.5e-6)
    assert np.max(np.abs(r.w_M)) * 60 / (2 * math.pi) > 4300
    assert np.min(r.i_d) < -1.0  # field weakening acted
    m = GEISS_AXES["X"].params.motor
    u = np.hypot(r.signal("u_d"), r.signal("u_q"))
    assert np.max(u) <= 600.0 / math.sqrt(3.0) * (1 + 1e-9)
    # recorded torque = 1.5 p (psi_f i_q + (L_d - L_q) i_d i_q) of each step's mean current;
    # (recorded every period, so the mean current is known)
    i_d = np.concatenate([[0.0], r.i_d])
    i_q = np.concatenate([[0.0], r.i_q])
    i_dm, i_qm = 0.5 * (i_d[1:] + i_d[:-1]), 0.5 * (i_q[1:] + i_q[:-1])
    assert np.max(np.abs(i_dm * i_qm)) > 1.0  # the reluctance term is exercised
    expected = 1.5 * m.p * (m.psi_f * i_qm + (m.L_d - 9e-3) * i_dm * i_qm)
    np.testing.assert_allclose(r.tau_M, expected, rtol=1e-9, atol=1e-12)


def test_without_field_weakening_the_voltage_limit_bites() -> None:
    with_fw = np.max(np.abs(_fast_move().e))
    without = np.max(np.abs(_fast_move(field_weakening=0).e))
    assert without > 2.0 * with_fw


def test_pwm_matches_averaged_inverter_on_average() -> None:
    axis = GEISS_AXES["X"]
    prof = Trapezoid(0.005, 0.2, 4.0, 0.0, 0.005)
    avg = simulate(axis, prof, 0.08)
    pwm = simulate(axis, prof, 0.08, solver=SolverConfig(pwm=True))
    # same motion to within a few percent of the move; the PWM run shows current ripple
    assert np.max(np.abs(pwm.x_L - avg.x_L)) < 0.03 * 0.005
    fine = simulate(axis, prof, 0.02, solver=SolverConfig(pwm=True, T_rec=62.5e-6))
    assert np.std(np.diff(fine.i_d)) > 10 * np.std(
        np.diff(simulate(axis, prof, 0.02, solver=SolverConfig(T_rec=62.5e-6)).i_d)
    )
