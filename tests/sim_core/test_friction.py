"""Friction laws: Stribeck (eq. 3-77), GMS (eq. 3-75/3-76), guideway (eq. 3-69..3-73)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core import GEISS_AXES, Trapezoid, simulate, with_overrides
from sim_core.friction import GMSParams, GuidewayParams, gms_step, stribeck

F_C, F_S, V_S = 100.0, 130.0, 1e-3


def _s(v: float) -> float:
    return F_C + (F_S - F_C) * math.exp(-((abs(v) / V_S) ** 2))


def test_stribeck_curve_eq_3_77() -> None:
    for v in (-0.1, -2e-3, 5e-4, 3e-3, 0.2):
        ref = (_s(v) + 50.0 * abs(v)) * math.copysign(1.0, v)
        assert stribeck(v, F_C, F_S, V_S, 2.0, 50.0, 1e-5) == pytest.approx(ref)
    # inside the sticking band the sign is regularised linearly
    assert stribeck(0.5e-5, F_C, F_S, V_S, 2.0, 0.0, 1e-5) == pytest.approx(0.5 * _s(0.5e-5))


def _drive(gms: GMSParams, x: np.ndarray, h: float) -> np.ndarray:
    k, alpha = gms.elements(F_S)
    F = np.zeros_like(k)
    stick = np.ones_like(k)
    out = np.empty(x.size)
    v_old = 0.0
    for j in range(x.size):
        v = (x[j] - x[j - 1]) / h if j else 0.0
        out[j] = gms_step(F, stick, k, alpha, gms.n_gms, v, v_old, _s(v), gms.C_gms, h)
        v_old = v
    return out


def test_gms_presliding_hysteresis_and_sliding_limit() -> None:
    gms = GMSParams(n_gms=6, x_pre=2e-6, C_gms=2000.0)
    h = 1e-5
    t = np.arange(0.0, 0.2, h)
    # pre-sliding: 1 um amplitude, half of x_pre -> hysteresis loop, force below breakaway
    x = 1e-6 * np.sin(2 * np.pi * 10.0 * t)
    F = _drive(gms, x, h)
    last = t > 0.1
    area = abs(np.trapezoid(F[last], x[last]))
    assert area > 1e-6 * 10.0  # an energy-dissipating loop, not a line
    assert np.max(np.abs(F)) < F_S
    # gross sliding at constant speed: the force settles on the Stribeck curve s(v)
    v = 0.02
    F = _drive(gms, v * t, h)
    assert F[-1] == pytest.approx(_s(v), rel=0.01)
    # virgin curve: starts with the total stiffness, sum k_i
    k, _ = gms.elements(F_S)
    F = _drive(gms, 1e-9 * np.arange(50), h)
    assert F[10] == pytest.approx(np.sum(k) * 1e-8, rel=1e-6)


def test_gms_in_the_drive_matches_stribeck_while_sliding() -> None:
    prof = Trapezoid(0.05, 0.1, 2.0, 0.0, 0.01)
    plain = simulate(GEISS_AXES["Y1"], prof, 0.6)
    gms = simulate(with_overrides(GEISS_AXES["Y1"], {"n_gms": 4}), prof, 0.6)
    sliding = (plain.t > 0.2) & (plain.t < 0.45)
    np.testing.assert_allclose(gms.F_f[sliding], plain.F_f[sliding], rtol=0.01)
    # at rest after the move GMS holds a pre-sliding force, bounded by breakaway
    assert abs(gms.F_f[-1]) < 1.3 * 150 + 40


def test_guideway_equivalent_load_eq_3_70_3_72() -> None:
    g = GuidewayParams(
        F_gw0=20.0, mu_gw=0.01, F_R=1000.0, F_Lat=200.0, X_gw=1.0, Y_gw=0.5, c_gw=0.0
    )
    assert pytest.approx(20.0 + 0.01 * (1000.0 + 0.5 * 200.0)) == g.F_0


def test_bearing_load_dependent_torque_eq_3_50() -> None:
    """Under a process force the motor-side friction torque grows by k_Td |F_a|."""
    from sim_core import LoadTable

    ax = with_overrides(GEISS_AXES["Y1"], {"k_Td": 1e-4})
    prof = Trapezoid(0.1, 0.1, 2.0, 0.0, 0.01)
    load = [LoadTable.steps((0.3,), (2000.0,), at="load")]
    r = simulate(ax, prof, 0.8, loads=load)
    tau_f = r.signal("tau_f")
    before = np.mean(tau_f[(r.t > 0.2) & (r.t < 0.3)])
    after = np.mean(tau_f[(r.t > 0.5) & (r.t < 0.7)])
    F_a_before = np.mean(np.abs(r.F_a[(r.t > 0.2) & (r.t < 0.3)]))
    F_a_after = np.mean(np.abs(r.F_a[(r.t > 0.5) & (r.t < 0.7)]))
    assert after - before == pytest.approx(1e-4 * (F_a_after - F_a_before), rel=0.02)
