"""Cascade behaviour against closed-form steady states."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core import GEISS_AXES, Ramp, simulate, with_overrides
from sim_core.control import pi_step

V = 20.0 / 60.0  # 20 m/min in m/s


def _ramp_error(overrides: dict[str, float]) -> np.ndarray:
    axis = with_overrides(GEISS_AXES["Y1"], overrides)
    r = simulate(axis, Ramp(target=0.5, v=V, x0=0.0, t0=0.01), 1.2)
    steady = (r.t > 0.9) & (r.t < 1.2)  # the ramp runs until 1.51 s
    return r.e[steady]


@pytest.mark.parametrize("kv", [15.0, 25.0, 40.0])
def test_following_error_equals_v_over_kv(kv: float) -> None:
    e = _ramp_error({"kv": kv})
    assert np.mean(e) == pytest.approx(V / kv, rel=0.01)
    assert np.ptp(e) < 0.01 * V / kv  # steady, not oscillating


def test_speed_feedforward_cuts_following_error_20x() -> None:
    without = np.max(np.abs(_ramp_error({"kv": 25.0})))
    with_ff = np.max(np.abs(_ramp_error({"kv": 25.0, "speed_feedforward": 1})))
    assert with_ff * 20.0 <= without


def test_torque_feedforward_reduces_acceleration_error() -> None:
    """With speed feedforward alone the speed PI must supply J a as an error; torque
    feedforward supplies it directly (frictionless and unfiltered, so only inertia is left)."""
    from sim_core import JerkLimited

    from ._helpers import frictionless

    def peak(ov: dict[str, float]) -> float:
        axis = frictionless("Y1", f_lp=0.0, speed_feedforward=1, **ov)
        r = simulate(axis, JerkLimited(0.2, 0.5, 4.0, 200.0, 0.0, 0.01), 0.5, rigid=True)
        return float(np.max(np.abs(r.e)))

    assert peak({"torque_feedforward": 1}) < 0.2 * peak({})


def test_pi_anti_windup_integrator_follows_limited_output() -> None:
    """Saturated for a long time, the integrator must not wind up: one step of opposite error
    brings the output off the limit at once."""
    u_i = 0.0
    for _ in range(10_000):
        u, u_i = pi_step(1.0, u_i, k_p=2.0, k_i=50.0, T_s=1e-3, u_min=-1.0, u_max=1.0)
    assert u == 1.0
    assert u_i <= 1.0 + 1e-9  # settles at the limit, not at 10 s x k_i = 500
    u, _ = pi_step(-0.1, u_i, k_p=2.0, k_i=50.0, T_s=1e-3, u_min=-1.0, u_max=1.0)
    assert u < 1.0
    # without limits it is a plain PI
    u, u_i = pi_step(0.5, 0.2, k_p=2.0, k_i=50.0, T_s=1e-3, u_min=-9.0, u_max=9.0)
    assert u == pytest.approx(1.2)
    assert u_i == pytest.approx(0.2 + 1e-3 * 50.0 * 0.5)


def test_torque_limit_holds() -> None:
    r = simulate(GEISS_AXES["Y1"], Ramp(0.2, 0.8, 0.0, 0.01), 0.3)
    tau_ref = r.signal("tau_ref")
    assert np.max(np.abs(tau_ref)) <= 17.8 + 1e-9
    assert np.max(np.abs(tau_ref)) == pytest.approx(17.8)  # the velocity step saturates it
