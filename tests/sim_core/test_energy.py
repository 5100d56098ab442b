"""Power balance: electrical input = copper losses + mechanical power + friction losses."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core import GEISS_AXES, LoadTable, SolverConfig, Trapezoid, simulate

T_C = 62.5e-6


@pytest.fixture(scope="module")
def run():
    axis = GEISS_AXES["Y1"]
    loads = [LoadTable.steps((0.2,), (300.0,), at="load")]  # a process force part way
    return simulate(
        axis,
        Trapezoid(0.1, 0.5, 2.0, 0.0, 0.01),
        0.6,
        loads=loads,
        solver=SolverConfig(T_rec=T_C),
    )


def test_electrical_side_balances(run) -> None:
    """From the recorded signals: int 1.5 u.i = int 1.5 R |i|^2 + int tau_M w_M + magnetic.

    The inverter holds each voltage for one period, so it pairs with the period's mean
    current (i[k-1] + i[k]) / 2; the copper loss by the trapezoidal rule.
    """
    R, L = 0.4, 6e-3
    sig = run.signal
    i_d = np.concatenate([[0.0], sig("i_d")])
    i_q = np.concatenate([[0.0], sig("i_q")])
    i_dm, i_qm = 0.5 * (i_d[1:] + i_d[:-1]), 0.5 * (i_q[1:] + i_q[:-1])
    p_el = 1.5 * (sig("u_d") * i_dm + sig("u_q") * i_qm)
    sq = i_d**2 + i_q**2
    p_cu = 1.5 * R * 0.5 * (sq[1:] + sq[:-1])
    w = np.concatenate([[0.0], sig("w_M")])
    p_mech = sig("tau_M") * 0.5 * (w[1:] + w[:-1])
    E_mag = 0.75 * L * (i_d[-1] ** 2 + i_q[-1] ** 2)
    E_in = np.sum(p_el) * T_C
    E_out = (np.sum(p_cu) + np.sum(p_mech)) * T_C + E_mag
    assert E_in > 1.0  # a real move, not a trivially balanced zero
    assert E_out == pytest.approx(E_in, rel=0.01)


def test_whole_drive_balances(run) -> None:
    """Energy in = copper + friction/damping losses + work on the load + stored, at any time."""
    sig = run.signal
    E_el = sig("E_el")
    E_sum = sig("E_cu") + sig("E_loss") + sig("E_ext") + sig("E_stored")
    mid = run.t.size // 3
    for k in (mid, -1):
        assert E_sum[k] == pytest.approx(E_el[k], rel=0.01)
    # every part is present, so a missing term would break the balance
    assert sig("E_loss")[-1] > 0.05 * E_el[-1]
    assert sig("E_cu")[-1] > 0.05 * E_el[-1]
    assert abs(sig("E_ext")[-1]) > 0.05 * E_el[-1]
