"""Calibration: a trace made by sim_core with known parameters is recovered; raised friction
shows as a residual and as a re-fitted friction that moved by as much."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim_core import GEISS_AXES, Axis, Trapezoid, with_overrides
from sim_core.calibration import (
    CANDIDATES,
    MODEL_VERSION,
    CalibrationResult,
    _fit_signals,
    _overrides,
    calibrate,
    parameter_values,
)
from sim_core.identifiability import noise_level, rel_se_vif, select_identifiable
from sim_core.residuals import compare, replay

X = GEISS_AXES["X"]
# the "machine": the X preset with friction and inertia off the preset's values
TRUTH = {"F_c": 46.0, "F_s": 46.0 * 1.3, "sigma": 170.0, "J_M": 3.0e-3}
WEAR = 1.3  # friction of the worn machine: Coulomb, Stribeck and viscous all +30 %
NOISE_IQ = 0.05  # A, current noise added to the trace
NOISE_W = 0.2  # rad/s, speed noise
Q_L = 1e-8  # m, linear-scale step the recorded position is rounded to
DT = 2e-3  # s, trace period


def _setpoint() -> tuple[np.ndarray, np.ndarray]:
    """Four rest-to-rest moves (fast, slow, medium, fast back) with dwells, 2.7 s at 2 ms."""
    legs = [(0.15, 0.2, 0.15), (0.13, 0.02, 0.12), (0.17, 0.1, 0.12), (0.10, 0.25, 0.15)]
    t_now, x_now, profiles = 0.05, 0.10, []
    for target, v, dwell in legs:
        p = Trapezoid(target, v, 3.0, x_now, t_now)
        profiles.append(p)
        t_now, x_now = p.t_end + dwell, target
    t = np.arange(0.0, t_now + DT / 2, DT)
    x = np.full(t.size, 0.10)
    for p in profiles:
        x = np.where(t >= p.t0, p.sample(t)[0], x)
    return t, x


def _trace(machine: Axis, seed: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """What the SINUMERIK would record: quantised scale position, following error, noisy
    current and motor speed."""
    t, x = _setpoint()
    r = replay(machine, t, x)
    rng = np.random.default_rng(seed)
    measured = {
        "x_L": np.round(r.x_L / Q_L) * Q_L,
        "e": r.e,  # quantised inside the loop already (the position loop sees the scale)
        "i_q": r.i_q + rng.normal(0.0, NOISE_IQ, t.size),
        "w_M": r.w_M + rng.normal(0.0, NOISE_W, t.size),
    }
    return t, x, measured


@pytest.fixture(scope="module")
def healthy() -> tuple[CalibrationResult, list[tuple[float, str]]]:
    t, x, measured = _trace(with_overrides(X, TRUTH), seed=1)
    calls: list[tuple[float, str]] = []
    fit = calibrate(X, t, x, measured, progress=lambda f, m: calls.append((f, m)))
    return fit, calls


def test_healthy_trace_recovers_friction_and_inertia(healthy) -> None:
    fit, _ = healthy
    assert fit.success and fit.converged
    assert fit.convergence["predicted_decrease"] < 0.02 and not fit.convergence["hit_cap"]
    for p in ("F_c", "sigma", "J_M", "kv"):  # the default selection finds these identifiable
        assert p in fit.params, fit.selection
    assert fit.values["F_c"] == pytest.approx(TRUTH["F_c"], rel=0.03)
    assert fit.values["sigma"] == pytest.approx(TRUTH["sigma"], rel=0.03)
    assert fit.values["J_M"] == pytest.approx(TRUTH["J_M"], rel=0.03)
    assert fit.values["kv"] == pytest.approx(X.config.position.kv, rel=0.01)
    assert fit.initial["F_c"] == 40.0  # started from the preset
    # the calibrated model explains the trace down to its noise ...
    assert fit.residual_rms["i_q"] < 1.1 * NOISE_IQ
    assert fit.residual_rms["w_M"] < 1.1 * NOISE_W
    assert fit.residual_rms["e"] < 2.0 * Q_L  # quantisation: q / sqrt(12) = 2.9 nm
    # ... which the preset did not
    assert fit.residual_rms_initial["e"] > 50.0 * fit.residual_rms["e"]
    assert fit.residual_rms_initial["i_q"] > 1.3 * NOISE_IQ
    assert fit.signals == ("e", "w_M", "i_q")  # x_L is the same measurement as e
    assert fit.detected == {} and fit.at_bound == ()
    assert fit.weights["i_q"] == pytest.approx(NOISE_IQ, rel=0.1)  # fitted down to noise


def test_confidence_intervals_and_payload(healthy) -> None:
    fit, _ = healthy
    for p in fit.params:
        lo, hi = fit.ci95[p]
        assert lo < fit.values[p] < hi
        assert math.isfinite(fit.stderr[p]) and fit.stderr[p] > 0.0
    for p in ("F_c", "sigma", "J_M"):
        lo, hi = fit.ci95[p]
        assert hi - lo < 0.05 * fit.values[p]
    np.testing.assert_allclose(np.diag(fit.correlation), 1.0)
    payload = json.loads(json.dumps(fit.to_payload(), allow_nan=False))
    assert payload["model_version"] == MODEL_VERSION
    assert set(payload["selection"]) == set(CANDIDATES["linear"])
    assert payload["overrides"]["F_s"] == pytest.approx(fit.axis.params.friction.F_s)
    assert len(payload["model_fingerprint"]) == 16
    assert fit.n_evaluations > len(fit.params)


def test_progress_is_reported_monotonically(healthy) -> None:
    fit, calls = healthy
    fractions = [f for f, _ in calls]
    assert len(calls) == fit.n_evaluations + 1
    assert fractions == sorted(fractions)
    assert fractions[0] > 0.0 and fractions[-1] == 1.0


def test_raised_friction_shows_and_is_refitted(healthy) -> None:
    fit, _ = healthy
    worn = with_overrides(
        with_overrides(X, TRUTH),
        {p: WEAR * TRUTH[p] for p in ("F_c", "F_s", "sigma")},
    )
    t, x, measured = _trace(worn, seed=2)
    _, _, same = _trace(with_overrides(X, TRUTH), seed=2)
    model = replay(fit.axis, t, x)
    ok = compare(t, same, model)
    bad = compare(t, measured, model)
    # a clear residual against the healthy calibrated model
    assert ok.metrics["e"]["rms"] < 2.0 * Q_L
    assert bad.metrics["e"]["rms"] > 50.0 * ok.metrics["e"]["rms"]
    assert bad.metrics["i_q"]["rms"] > 1.3 * NOISE_IQ
    # re-fitting the same parameters from the healthy model: friction moved by +30 %
    refit = calibrate(fit.axis, t, x, measured, params=fit.params)
    assert refit.converged
    ratio = {p: refit.values[p] / fit.values[p] for p in refit.params}
    assert ratio["F_c"] == pytest.approx(WEAR, abs=0.03)
    assert ratio["sigma"] == pytest.approx(WEAR, abs=0.05)
    assert ratio["J_M"] == pytest.approx(1.0, abs=0.02)
    assert refit.residual_rms["i_q"] < 1.1 * NOISE_IQ
    assert refit.residual_rms["e"] < 2.0 * Q_L


def test_speed_feedforward_as_set_is_detected() -> None:
    # the machine runs with speed feedforward (usual on an 840D); the start model without
    t, x, measured = _trace(with_overrides(X, {**TRUTH, "speed_feedforward": 1}), seed=3)
    fit = calibrate(X, t, x, measured, params=("F_c", "J_M", "kv"))
    assert fit.detected == {"speed_feedforward": 1.0}
    assert fit.overrides["speed_feedforward"] == 1.0
    assert fit.axis.config.position.speed_feedforward
    assert fit.values["F_c"] == pytest.approx(TRUTH["F_c"], rel=0.03)
    assert fit.residual_rms["i_q"] < 1.3 * NOISE_IQ


# ---- pieces -------------------------------------------------------------------------------


def test_noise_level_of_white_noise_on_a_smooth_signal() -> None:
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 2.0, 4001)
    smooth = 0.3 * np.sin(2 * np.pi * 1.5 * t) + np.exp(-25.0 * t)
    assert noise_level(smooth + rng.normal(0.0, 0.01, t.size)) == pytest.approx(0.01, rel=0.05)
    assert noise_level(smooth) < 1e-5
    assert noise_level(np.zeros(10), floor=1e-3) == 1e-3


def test_fitted_signals_drop_duplicate_measurements() -> None:
    n = np.zeros(5)
    assert _fit_signals(X, {"x_L": n, "e": n, "i_q": n, "tau_M": n}) == ["e", "i_q"]
    assert _fit_signals(X, {"x_M": n, "tau_ref": n}) == ["x_M", "tau_ref"]
    assert _fit_signals(GEISS_AXES["B"], {"x_M": n, "x_L": n, "e": n}) == ["x_L", "e"]
    with pytest.raises(ValueError, match="none of the fitted signals"):
        _fit_signals(X, {"x_ref": n})


def test_stribeck_level_follows_a_fitted_coulomb_level() -> None:
    initial = parameter_values(X)
    tied = _overrides(initial, {"F_c": 50.0})
    assert tied["F_s"] == pytest.approx(50.0 * initial["F_s"] / initial["F_c"])
    assert _overrides(initial, {"F_c": 50.0, "F_s": 45.0})["F_s"] == 50.0


def test_collinear_effects_have_a_large_variance_inflation() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=200), rng.normal(size=200)
    _, vif = rel_se_vif(np.c_[a, b])
    assert np.all(vif < 1.2)
    _, vif = rel_se_vif(np.c_[a, a + 0.05 * b])
    assert np.all(vif > 100.0)


def test_selection_keeps_sensitive_distinct_effects() -> None:
    # columns: a strong effect, one nearly a multiple of it, an independent one, and one
    # so weak that the trace cannot fix it (a priori rel. s.e. 1 / (0.1 sqrt(200)) > 2 %)
    rng = np.random.default_rng(1)
    a, b, c = (rng.normal(size=200) for _ in range(3))
    J = np.c_[100.0 * a, 90.0 * a + 2.0 * b, 50.0 * c, 0.1 * b]
    chosen, info = select_identifiable(J, ["strong", "twin", "other", "weak"])
    assert chosen == ["strong", "other"]
    assert info["twin"]["decision"] == "confounded"
    assert info["weak"]["decision"] == "insensitive"
    assert info["strong"]["rel_se_apriori"] == pytest.approx(1.0 / np.linalg.norm(J[:, 0]), rel=0.1)


def test_bad_requests_name_the_problem() -> None:
    t = np.arange(0.0, 0.2, DT)
    x = np.full(t.size, 0.1)
    still = {"i_q": np.zeros(t.size)}
    with pytest.raises(ValueError, match="unknown parameters"):
        calibrate(X, t, x, still, params=["F_coulomb"])
    with pytest.raises(ValueError, match="0 in the start model"):
        calibrate(X, t, x, still, params=["backlash"])
    with pytest.raises(ValueError, match="shape"):
        calibrate(X, t, x, {"i_q": np.zeros(3)})
    # an axis at rest excites nothing
    with pytest.raises(ValueError, match="no candidate parameter is identifiable"):
        calibrate(X, t, x, still)
