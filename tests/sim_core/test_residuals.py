"""Residual metrics, move metrics and replay: hand-computed cases and model consistency."""

from __future__ import annotations

import inspect
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from sim_core import GEISS_AXES, SolverConfig, Trapezoid, simulate
from sim_core.calibration import calibrate
from sim_core.profiles import Sampled
from sim_core.residuals import compare, move_metrics, replay, residual_metrics


def _percentile(a: np.ndarray, q: float) -> float:
    """Linear interpolation between order statistics, written out (numpy's default)."""
    s = np.sort(a)
    pos = q / 100.0 * (s.size - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, s.size - 1)
    return float(s[lo] + (pos - lo) * (s[hi] - s[lo]))


# ---- residual_metrics ---------------------------------------------------------------------


def test_residual_metrics_hand_computed() -> None:
    m = residual_metrics(np.array([3.0, -4.0]))
    assert m["rms"] == pytest.approx(math.sqrt(12.5))
    assert m["mean"] == pytest.approx(-0.5)
    assert m["std"] == pytest.approx(3.5)
    assert m["max_abs"] == 4.0
    assert m["p50"] == pytest.approx(3.5)
    assert m["p95"] == pytest.approx(3.0 + 0.95)
    assert m["p99"] == pytest.approx(3.0 + 0.99)


def test_residual_metrics_percentiles_of_magnitude_and_nan_skipped() -> None:
    rng = np.random.default_rng(3)
    r = rng.normal(0.0, 2.0, 1001)
    m = residual_metrics(np.r_[r, np.nan, np.inf])
    a = np.abs(r)
    for q in (50, 95, 99):
        assert m[f"p{q}"] == pytest.approx(_percentile(a, q), rel=1e-12)
    assert m["rms"] ** 2 == pytest.approx(m["mean"] ** 2 + m["std"] ** 2)
    assert m["max_abs"] == a.max()


def test_residual_metrics_empty_is_nan() -> None:
    m = residual_metrics(np.array([np.nan]))
    assert all(math.isnan(v) for v in m.values())


# ---- move_metrics: hand-made traces -------------------------------------------------------


def test_settling_time_of_a_first_order_step() -> None:
    # unit step at t = 0.1 s, response 1 - exp(-(t - 0.1) / tau): settles into the 2 % band
    # (default: 2 % of the distance) after tau ln(50)
    tau = 0.02
    t = np.arange(0.0, 0.5 + 1e-9, 1e-4)
    x_ref = np.where(t >= 0.1, 1.0, 0.0)
    x = np.where(t >= 0.1, 1.0 - np.exp(-(t - 0.1) / tau), 0.0)
    mm = move_metrics(t, x_ref, x)
    (move,) = mm["moves"]
    assert move["settling_time"] == pytest.approx(tau * math.log(50.0), abs=2e-6)
    assert move["overshoot"] == 0.0
    assert move["distance"] == 1.0
    assert mm["summary"]["n_stops"] == 1
    # a 1 mm band instead: tau ln(1000)
    mm = move_metrics(t, x_ref, x, band=1e-3)
    assert mm["moves"][0]["settling_time"] == pytest.approx(tau * math.log(1000.0), abs=2e-6)


def _bump_trace() -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    # ramp 0 -> 1 over [0.1, 0.2] s, tracked exactly; then an overshoot bump
    # b(u) = A u exp(1 - u), u = (t - 0.2) / T, peak A at u = 1, on a 2 mm steady offset
    A, T, off = 0.1, 0.05, 2e-3
    t = np.arange(0.0, 1.2 + 1e-9, 1e-4)
    x_ref = np.clip((t - 0.1) / 0.1, 0.0, 1.0)
    u = np.maximum(t - 0.2, 0.0) / T
    x = np.where(t < 0.2, x_ref, 1.0 - off + A * u * np.exp(1.0 - u))
    return t, x_ref, x, A, T, off


def test_known_overshoot_settling_and_steady_state_error() -> None:
    t, x_ref, x, A, T, off = _bump_trace()
    band = 0.01
    mm = move_metrics(t, x_ref, x, band=band)
    (move,) = mm["moves"]
    assert move["overshoot"] == pytest.approx(A - off, abs=1e-9)
    assert move["overshoot_pct"] == pytest.approx(100.0 * (A - off), abs=1e-7)
    # leaves the band for good where the bump falls back to off + band (u > 1)
    u_s = brentq(lambda u: A * u * math.exp(1.0 - u) - off - band, 1.0, 20.0)
    assert move["settling_time"] == pytest.approx(T * u_s, abs=1e-6)
    assert move["settled"]
    (stop,) = mm["stops"]
    assert stop["error"] == pytest.approx(off, abs=1e-5)  # x_ref - x, bump decayed
    assert stop["x"] == 1.0
    assert stop["t"] == pytest.approx(1.2)
    assert stop["t_start"] == pytest.approx(0.2)
    s = mm["summary"]
    assert s["overshoot_max"] == move["overshoot"]
    assert s["steady_state_error_max_abs"] == pytest.approx(off, abs=1e-5)
    assert s["n_reversals"] == 0 and math.isnan(s["reversal_error_max_abs"])


def test_unsettled_move_is_nan() -> None:
    t, x_ref, x, *_ = _bump_trace()
    mm = move_metrics(t, x_ref, x, band=1e-3)  # the 2 mm offset never enters 1 mm
    assert math.isnan(mm["moves"][0]["settling_time"])
    assert not mm["moves"][0]["settled"]
    assert mm["summary"]["n_unsettled"] == 1


def test_known_reversal_error_of_a_triangle() -> None:
    # 0 -> 1 -> 0 at 1 /s, direct reversal at t = 1.1 s; the axis follows 0.9 x_ref
    # 50 ms late: its turning point is 0.1 short of the commanded one, 50 ms later
    t = np.arange(0.0, 2.5 + 1e-9, 1e-3)

    def tri(tt: np.ndarray) -> np.ndarray:
        return np.clip(1.0 - np.abs(tt - 1.1), 0.0, None) * (tt >= 0.1)

    mm = move_metrics(t, tri(t), 0.9 * tri(t - 0.05))
    assert [m["direction"] for m in mm["moves"]] == [1, -1]
    (rev,) = mm["reversals"]
    assert rev["error"] == pytest.approx(0.1, abs=1e-9)
    assert rev["delay"] == pytest.approx(0.05, abs=1e-9)
    assert rev["t"] == pytest.approx(1.1)
    assert rev["x_ref"] == pytest.approx(1.0)
    assert mm["summary"]["n_stops"] == 1  # the rest at the end; the reversal is no stop
    assert mm["summary"]["reversal_error_max_abs"] == pytest.approx(0.1, abs=1e-9)


def test_reversal_past_the_turning_point_is_negative() -> None:
    # dwell at the turning point; the axis goes 3 mm past it before coming back
    t = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    x_ref = np.interp(t, [0.0, 0.1, 0.6, 1.0, 1.5, 2.0], [0.0, 0.0, 0.5, 0.5, 0.0, 0.0])
    bump = 3e-3 * np.exp(-(((t - 0.7) / 0.03) ** 2))
    mm = move_metrics(t, x_ref, x_ref + bump)
    (rev,) = mm["reversals"]
    assert rev["error"] == pytest.approx(-3e-3, rel=1e-6)
    assert rev["delay"] == pytest.approx(0.1, abs=1e-9)
    assert len(mm["stops"]) == 2
    assert mm["moves"][0]["overshoot"] == pytest.approx(3e-3, rel=1e-6)


def test_short_rest_between_same_direction_moves_is_merged() -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 1e-3)
    # 0 -> 0.2 by 0.3 s, 5 ms pause (< STOP_MIN_S), -> 0.4 by 0.6 s, then rest
    x_ref = np.interp(t, [0.0, 0.1, 0.3, 0.305, 0.6], [0.0, 0.0, 0.2, 0.2, 0.4])
    mm = move_metrics(t, x_ref, x_ref)
    assert len(mm["moves"]) == 1
    assert mm["moves"][0]["distance"] == pytest.approx(0.4)
    assert mm["moves"][0]["settling_time"] == 0.0


def test_no_motion_gives_empty_lists() -> None:
    t = np.linspace(0.0, 1.0, 101)
    mm = move_metrics(t, np.zeros_like(t), np.zeros_like(t))
    assert mm["moves"] == [] and mm["stops"] == [] and mm["reversals"] == []
    assert mm["summary"]["n_moves"] == 0


def test_bad_input_names_the_field() -> None:
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="x: shape"):
        move_metrics(t, t, t[:-1])
    with pytest.raises(ValueError, match="strictly increasing"):
        move_metrics(t[::-1], t, t)


# ---- replay -------------------------------------------------------------------------------


def _setpoint(t: np.ndarray) -> np.ndarray:
    return Trapezoid(0.15, 0.2, 3.0, 0.1, 0.02).sample(t)[0]


def test_replay_matches_simulate_on_its_own_grid() -> None:
    # on the 1 ms position-control grid starting at 0, replay's state signals are the
    # kernel's records (stamp k+1 <-> sample k+1), e among them
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.4 + 1e-9, 1e-3)
    x = _setpoint(t)
    r = replay(ax, t, x)
    s = simulate(ax, Sampled(t, x), 0.4, solver=SolverConfig(T_rec=1e-3))
    for name in ("x_L", "x_M", "w_M", "i_q", "tau_M", "v_L", "e"):
        np.testing.assert_allclose(r.signal(name)[1:], s.signal(name), rtol=0, atol=1e-12)
    assert r.x_L[0] == x[0] and r.i_q[0] == 0.0


def test_replay_following_error_is_consistent_with_positions() -> None:
    # like a SINUMERIK trace: e(t) = x_ref(t) - x_meas(t) at each stamp (linear scale 10 nm)
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.4, 2e-3)
    r = replay(ax, t, _setpoint(t))
    q = ax.params.encoder.q_L
    assert np.max(np.abs(r.e - (r.x_ref - r.x_L))) <= 0.5 * q + 1e-12
    assert np.max(np.abs(r.e)) > 1e-3  # it did move


def test_replay_is_shift_invariant_and_keeps_the_grid() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.3, 2e-3)
    x = _setpoint(t)
    a = replay(ax, t, x)
    b = replay(ax, t + 1234.5, x)
    np.testing.assert_array_equal(b.t, t + 1234.5)
    # the start time only changes rounding in t - t[0]
    np.testing.assert_allclose(a.data, b.data, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(a.x_ref, x)


def test_replay_rejects_bad_traces() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.1, 1e-3)
    with pytest.raises(ValueError, match="strictly increasing"):
        replay(ax, t[::-1], np.full(t.size, 0.1))
    with pytest.raises(ValueError, match="non-finite"):
        replay(ax, t, np.r_[np.full(t.size - 1, 0.1), np.nan])
    with pytest.raises(ValueError, match="split it"):
        replay(ax, np.array([0.0, 500.0]), np.array([0.1, 0.1]))


# ---- compare ------------------------------------------------------------------------------


def test_compare_model_with_itself_and_a_known_offset() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.6, 2e-3)
    model = replay(ax, t, _setpoint(t))
    same = compare(t, {"x_L": model.x_L, "i_q": model.i_q}, model)
    assert same.metrics["x_L"]["max_abs"] == 0.0
    assert same.moves_measured == same.moves_model
    assert same.position_signal == "x_L"
    shifted = compare(t, {"x_L": model.x_L + 1e-6, "e": model.e}, model)
    assert shifted.metrics["x_L"]["mean"] == pytest.approx(1e-6, rel=1e-6)
    assert shifted.metrics["x_L"]["rms"] == pytest.approx(1e-6, rel=1e-6)
    assert shifted.metrics["e"]["rms"] == 0.0
    # the moves are scored on the measured position against the setpoint
    assert shifted.moves_measured["stops"][0]["error"] == pytest.approx(
        same.moves_measured["stops"][0]["error"] - 1e-6, abs=1e-12
    )


def test_compare_position_from_following_error_and_other_grid() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.6, 2e-3)
    model = replay(ax, t, _setpoint(t))
    # the same (piecewise-linear) setpoint on a 1 ms grid: the model there, interpolated
    # onto t (every 2 ms point is on it), is the 2 ms model
    t_fine = np.arange(0.0, t[-1] + 1e-9, 1e-3)
    fine = replay(ax, t_fine, np.interp(t_fine, t, model.x_ref))
    c = compare(t, {"e": model.e, "i_q": model.i_q}, fine)
    assert c.position_signal == "e"
    assert c.metrics["e"]["max_abs"] < 1e-12
    assert c.metrics["i_q"]["max_abs"] < 1e-9


def test_compare_payload_is_strict_json() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.3, 2e-3)
    model = replay(ax, t, _setpoint(t))
    c = compare(t, {"x_L": model.x_L, "w_M": model.w_M}, model)
    p = c.to_payload(max_points=50)
    text = json.dumps(p, allow_nan=False)
    # no following-error signal: it is derived (setpoint - position) on both sides
    assert json.loads(text)["units"] == {"x_L": "m", "w_M": "rad/s", "e": "m"}
    assert p["e_derived"] is True
    assert len(p["series"]["t"]) <= 51 and p["series"]["t"][-1] == pytest.approx(t[-1])
    assert "series" not in c.to_payload()
    nothing = compare(t, {"i_q": model.i_q}, model)
    assert nothing.position_signal is None and nothing.moves_measured["moves"] == []
    json.dumps(nothing.to_payload(), allow_nan=False)


def test_compare_rejects_unknown_and_misshapen_signals() -> None:
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.1, 2e-3)
    model = replay(ax, t, np.full(t.size, 0.1))
    with pytest.raises(ValueError, match="unknown signals"):
        compare(t, {"position": t}, model)
    with pytest.raises(ValueError, match=r"measured\['i_q'\]: shape"):
        compare(t, {"i_q": t[:-1]}, model)


@pytest.mark.parametrize(
    "fn", [replay, compare, move_metrics, residual_metrics, calibrate], ids=lambda f: f.__name__
)
def test_every_parameter_is_documented(fn) -> None:
    doc = inspect.getdoc(fn) or ""
    for name in inspect.signature(fn).parameters:
        assert f"{name} :" in doc, f"{fn.__name__}: parameter {name!r} undocumented"


def test_compare_rotary_axis_uses_its_units_and_in_position_window() -> None:
    ax = GEISS_AXES["B"]
    t = np.arange(0.0, 0.8, 2e-3)
    x = Trapezoid(0.3, 2.0, 20.0, 0.0, 0.02).sample(t)[0]  # rad, rad/s, rad/s^2
    model = replay(ax, t, x)
    c = compare(t, {"x_M": model.x_M, "e": model.e}, model)
    assert c.kind == "rotary" and c.position_signal == "x_M"
    assert c.to_payload()["units"] == {"x_M": "rad", "e": "rad"}
    assert c.moves_measured["band"] == pytest.approx(math.radians(0.01))
    # the motor encoder closes B's loop: e is the setpoint minus the quantised motor angle
    q = ax.params.encoder.q_M / ax.params.train.i_g  # one encoder step seen at the output
    assert np.max(np.abs(model.e - (model.x_ref - model.x_M))) <= 0.5 * q + 1e-12


def test_explained_fraction_of_the_following_error() -> None:
    """``explained`` is 1 - rms(residual)^2 / rms(quantity)^2; for a position the quantity
    is its deviation from the setpoint (machine coordinates would make any model look
    perfect), for other signals the signal itself."""
    ax = GEISS_AXES["X"]
    t = np.arange(0.0, 0.6, 2e-3)
    model = replay(ax, t, _setpoint(t))
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-6, t.size)
    offset = -0.3  # the same trace in machine coordinates: shifted setpoint and position
    shifted = replay(ax, t, _setpoint(t) + offset, x_start=float(_setpoint(t)[0] + offset))
    c = compare(t, {"x_L": shifted.x_L + noise, "e": shifted.e + noise}, shifted)
    e = shifted.e + noise
    expected = 1.0 - np.mean(noise**2) / np.mean(e**2)
    assert c.metrics["e"]["explained"] == pytest.approx(expected, rel=1e-9)
    assert c.metrics["e"]["measured_rms"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-9)
    # the position's quantity is x_ref - x_L: the same fraction as the following error's
    assert c.metrics["x_L"]["explained"] == pytest.approx(expected, rel=1e-3)
    # an offset changes nothing but the quantisation of the scale and the screw stiffness
    assert model.e.max() == pytest.approx(shifted.e.max(), rel=1e-4)
