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


def test_speed_setpoint_ramp_limits_the_slope() -> None:
    axis = with_overrides(GEISS_AXES["X"], {"ramp_rpm_s": 1000.0})  # Table C-9 value
    from sim_core import SolverConfig, Step

    r = simulate(axis, Step(0.005, 0.0, 0.0), 0.3, solver=SolverConfig(T_rec=125e-6))
    w_ref = r.signal("w_ref") * 60 / (2 * np.pi)
    slope = np.diff(w_ref) / 125e-6
    assert np.max(np.abs(slope)) <= 1000.0 * (1 + 1e-9)
    assert np.max(np.abs(slope)) == pytest.approx(1000.0)  # and it is reached


def test_encoder_quantisation_puts_the_measurement_on_the_grid() -> None:
    q = 1e-6  # a coarse 1 um scale, so the grid is visible
    axis = with_overrides(GEISS_AXES["Y1"], {"q_L": q})
    from sim_core import Step

    r = simulate(axis, Step(0.0012345, 0.0, 0.0), 1.0)
    x_meas = r.x_ref - r.e
    counts = x_meas / q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    # the load itself is not quantised: it rests within a count of the setpoint
    assert abs(r.x_L[-1] - 0.0012345) < q
    fine = simulate(GEISS_AXES["Y1"], Step(0.0012345, 0.0, 0.0), 1.0)
    assert np.max(np.abs(np.round(fine.x_ref - fine.e, 12) / q % 1.0)) > 0.01


def test_plain_python_mode_runs(tmp_path) -> None:
    """NUMBA_DISABLE_JIT=1 runs the same code as Python (for debugging)."""
    import os
    import subprocess
    import sys

    code = (
        "from sim_core import GEISS_AXES, Step, simulate;"
        "r = simulate(GEISS_AXES['X'], Step(0.001), 0.01);"
        "print(float(r.e[-1]))"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    jit = simulate(GEISS_AXES["X"], __import__("sim_core").Step(0.001), 0.01)
    assert float(out.stdout) == pytest.approx(float(jit.e[-1]), rel=1e-9)


def test_speed_measurement_low_pass_lags_by_its_time_constant() -> None:
    """At constant acceleration a first-order filter lags by 1 / (2 pi f_lp), plus half a
    speed period from differencing the encoder angle."""
    from sim_core import SolverConfig, Trapezoid

    f_lp = 100.0
    r = simulate(
        with_overrides(GEISS_AXES["Y1"], {"f_lp": f_lp, "speed_feedforward": 1}),
        Trapezoid(0.1, 1.0, 2.0, 0.0, 0.01),
        0.3,
        solver=SolverConfig(T_rec=125e-6),
    )
    sel = (r.t > 0.1) & (r.t < 0.3)  # accelerating at 2 m/s^2 until 0.51 s
    w, w_meas = r.w_M[sel], r.signal("w_meas")[sel]
    dwdt = np.gradient(r.w_M, r.t)[sel]
    lag = np.median((w - w_meas) / dwdt)
    assert lag == pytest.approx(1.0 / (2 * np.pi * f_lp) + 0.5 * 125e-6, rel=0.05)


def test_current_and_speed_limits_hold() -> None:
    from sim_core import Step

    # a torque limit above what the drive module can supply: the current limit binds
    axis = with_overrides(GEISS_AXES["Y1"], {"tau_max": 60.0})
    r = simulate(axis, Step(0.3, 0.0, 0.0), 0.4)
    i_max = axis.params.motor.i_max
    assert np.max(np.hypot(r.i_d, r.i_q)) <= i_max * 1.02
    assert np.max(np.abs(r.i_q)) > 0.95 * i_max
    # a large step asks for more than n_max: the speed setpoint is clipped at w_max
    w_ref = r.signal("w_ref")
    assert np.max(np.abs(w_ref)) == pytest.approx(axis.params.motor.w_max)
