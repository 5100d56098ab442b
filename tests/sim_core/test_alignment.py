"""Every recorded signal at ``t`` is its value at ``t`` (issue 15).

The kernel used to record ``x_ref`` and ``e`` as computed at the last position tick, one
position period (1 ms) before the ``t`` and ``x_L`` of the same record: at 10 m/min
``x_ref - x_L`` was 6500 um where ``e`` was 6666.7 um.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_core import GEISS_AXES, GEISS_GANTRY, Ramp, SolverConfig, Trapezoid, simulate

V = 10.0 / 60.0  # m/s: 10 m/min


def test_on_a_ramp_x_ref_minus_x_is_the_following_error_v_over_kv() -> None:
    ax = GEISS_AXES["Y1"]
    prof = Ramp(target=0.5, v=V, x0=0.1, t0=0.01)
    r = simulate(ax, prof, 1.2)
    kv = ax.config.position.kv
    cruise = (r.t > 0.6) & (r.t < 1.2)  # settled: the loop's time constants are < 0.1 s
    assert cruise.sum() > 500
    gap = r.x_ref - r.x_L
    # the following error is the setpoint minus the 10 nm linear scale, both at t
    q = ax.params.encoder.q_L
    assert np.max(np.abs(r.e - gap)) <= 0.5 * q + 1e-12
    # ... and on a constant-speed ramp it is v / Kv (6666.7 um), each record to 0.1 %
    np.testing.assert_allclose(gap[cruise], V / kv, rtol=1e-3)
    np.testing.assert_allclose(r.e[cruise], V / kv, rtol=1e-3)
    # the recorded setpoint is the profile at the record's time
    np.testing.assert_allclose(r.x_ref, prof.sample(r.t)[0], rtol=0, atol=1e-12)


def test_between_position_ticks_the_setpoint_and_error_are_at_the_record_time() -> None:
    # recorded every current period (16 records per position period), accelerating
    ax = GEISS_AXES["X"]
    prof = Trapezoid(target=0.32, v_max=0.2, a_max=4.0, x0=0.3, t0=0.002)
    r = simulate(ax, prof, 0.03, solver=SolverConfig(T_rec=62.5e-6))
    T_x = SolverConfig().T_x
    t_tick = np.arange(0.0, r.t[-1] + 2 * T_x, T_x)
    # the setpoint between ticks is the tick samples interpolated linearly (the kernel's
    # fine interpolation), on the ticks the profile itself
    want = np.interp(r.t, t_tick, prof.sample(t_tick)[0])
    np.testing.assert_allclose(r.x_ref, want, rtol=0, atol=1e-12)
    q = ax.params.encoder.q_L
    assert np.max(np.abs(r.e - (r.x_ref - r.x_L))) <= 0.5 * q + 1e-12
    assert np.max(np.abs(r.e)) > 1e-4  # it moved: the check is not on a resting axis
    # the records that start moving: the setpoint leaves x0 at t0 = 2 ms, not 1 ms later
    moving = r.t[r.x_ref > prof.x0 + 1e-12]
    assert moving[0] == pytest.approx(prof.t0 + 62.5e-6, abs=1e-9)


def test_gantry_slave_error_is_against_the_master_scale_now() -> None:
    y = [GEISS_AXES["Y1"], GEISS_AXES["Y2"]]
    r = simulate(y, Ramp(target=0.2, v=V, x0=0.1), 0.1, gantry=GEISS_GANTRY)
    q = GEISS_AXES["Y1"].params.encoder.q_L
    master = r.signal("x_L", "Y1")
    for side in ("Y1", "Y2"):
        gap = r.signal("x_ref", side) - master
        assert np.max(np.abs(r.signal("e", side) - gap)) <= 0.5 * q + 1e-12
    assert np.max(np.abs(r.signal("e", "Y2"))) > 1e-3
