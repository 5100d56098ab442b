"""Calibration intervals that mean what they say (issue 15), on traces sim_core made itself
with known truth: the 95 % intervals hold the truth, only what changed is reported drifted,
the fit says whether it converged, and a motor-inertia change the trace cannot tell from a
load change is reported as the total inertia, not as a confident load mass.

The full study is ``benchmarks/calibration_coverage.py`` (12 seeds); here three.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim_core import with_overrides
from sim_core._calibration_fit import STOP_DF
from sim_core._calibration_params import TOTAL, ParameterMap, total_inertia
from sim_core._calibration_select import merge_columns
from sim_core.calibration import (
    CalibrationResult,
    calibrate,
    estimates,
    significant_change,
)
from sim_core.identifiability import batch_means_covariance
from tests.sim_core._calibration_cases import (
    TRUTH,
    WORN,
    X,
    gentle_trace,
    healthy,
    trace,
    truth,
    worn,
)

SEEDS = (1, 2, 3)


def _truth_of(values: dict[str, float]) -> dict[str, float]:
    return {**values, TOTAL: total_inertia("linear", values)}


@pytest.fixture(scope="module")
def runs() -> list[tuple[CalibrationResult, CalibrationResult]]:
    """Per seed: the reference from the preset on a healthy trace, then the worn trace
    (friction +30 %) calibrated from the reference, as the backend does it."""
    out = []
    for seed in SEEDS:
        ref = calibrate(X, *trace(healthy(), seed))
        later = calibrate(ref.axis, *trace(worn(), seed + 1000))
        out.append((ref, later))
    return out


def test_intervals_hold_the_truth(runs) -> None:
    th, tw = _truth_of(truth(healthy())), _truth_of(truth(worn()))
    held = []
    for ref, later in runs:
        for fit, tv in ((ref, th), (later, tw)):
            assert fit.converged, fit.convergence
            assert len(fit.params) >= 5, fit.selection  # friction, inertia, kv at least
            held += [lo <= tv[p] <= hi for p, (lo, hi) in fit.ci95.items()]
    assert len(held) >= 30
    assert np.mean(held) >= 0.8, held


def test_only_what_changed_is_reported_drifted(runs) -> None:
    th, tw = _truth_of(truth(healthy())), _truth_of(truth(worn()))
    for ref, later in runs:
        before, after = estimates(ref), estimates(later)
        common = set(before) & set(after)
        assert {"F_c", "sigma", "kv", TOTAL} <= common
        drifted = {p for p in common if significant_change(*before[p], *after[p])}
        changed = {p for p in common if not math.isclose(th[p], tw[p], rel_tol=1e-12)}
        assert changed == set(WORN) & common
        assert drifted <= changed, f"spurious drift of {drifted - changed}"
        assert {"F_c", "sigma"} <= drifted  # +30 % cannot be missed
        # the drift is the truth's, within the stated uncertainty
        ratio = later.values["F_c"] / ref.values["F_c"]
        u = ratio * math.hypot(
            before["F_c"][1] / before["F_c"][0], after["F_c"][1] / after["F_c"][0]
        )
        assert abs(ratio - 1.3) < 3.0 * u + 1e-3


def test_convergence_is_reported(runs) -> None:
    ref, _ = runs[0]
    c = ref.convergence
    assert ref.converged and ref.success and c["converged"]
    assert c["predicted_decrease"] < STOP_DF and not c["hit_cap"]
    assert ref.cost < ref.cost_initial == c["cost_start"]
    assert ref.n_evaluations == c["n_evaluations"] < 80
    payload = json.loads(json.dumps(ref.to_payload(), allow_nan=False))
    assert payload["converged"] is True
    assert payload["convergence"]["status"] in (1, 2, 3)
    assert set(payload["intervals"]) == set(ref.params)
    # every candidate is accounted for: fitted, or kept at its start value with a reason
    assert "k_S" in payload["fixed"] and payload["fixed"]["k_S"]["why"]


def test_a_fit_cut_short_says_it_did_not_converge() -> None:
    t, x, measured = trace(healthy(), 1)
    fit = calibrate(X, t, x, measured, params=("F_c", "J_M", "kv"), max_nfev=1, restarts=0)
    assert not fit.converged and not fit.success
    assert fit.message == "not converged: cap on model runs hit"
    assert fit.convergence["hit_cap"] and fit.convergence["status"] == 0
    # restarts from perturbed points (each with the same cap) may still get there
    again = calibrate(X, t, x, measured, params=("F_c", "J_M", "kv"), max_nfev=1, restarts=2)
    assert len(again.convergence["restarts"]) == 2


def test_motor_inertia_change_is_reported_as_total_inertia() -> None:
    # gentle moves (the backend's demo trace): the resonance that would tell motor from
    # load inertia is hardly excited, so the trace fixes only their sum
    ref = calibrate(X, *gentle_trace(healthy(), 3))
    machine = with_overrides(healthy(), {"J_M": 1.25 * TRUTH["J_M"]})
    fit = calibrate(ref.axis, *gentle_trace(machine, 4))
    for f in (ref, fit):
        assert f.converged, f.convergence
        assert TOTAL in f.params and "m_L" not in f.params and "J_M" not in f.params
        c = f.combined[TOTAL]
        assert c["of"] == ["J_M", "m_L"]
        assert "split kept as in the start model by assumption" in c["why"]
        assert f.selection["m_L"]["decision"] == f"combined into {TOTAL}"
        # no confident value of either member
        assert "m_L" not in estimates(f) and "J_M" not in estimates(f)
    true_before = total_inertia("linear", truth(healthy()))
    true_after = total_inertia("linear", truth(machine))
    lo, hi = fit.ci95[TOTAL]
    assert lo <= true_after <= hi
    before, after = estimates(ref)[TOTAL], estimates(fit)[TOTAL]
    assert significant_change(*before, *after)
    assert after[0] / before[0] == pytest.approx(true_after / true_before, abs=0.01)  # +13 %


def test_drift_rule() -> None:
    assert significant_change(40.0, 0.5, 52.0, 0.6)
    assert not significant_change(40.0, 5.0, 52.0, 5.0)  # 12 < 1.96 * 7.1
    assert significant_change(40.0, 5.0, 55.0, 5.0)
    assert not significant_change(40.0, math.nan, 52.0, 0.6)  # unknown: never drifted
    payload = {
        "values": {"F_c": 40.0, TOTAL: 5.7e-3},
        "stderr": {"F_c": 0.2, TOTAL: None},
        "combined": {TOTAL: {"value": 5.7e-3, "stderr": 1e-6}},
    }
    assert estimates(payload) == {"F_c": (40.0, 0.2), TOTAL: (5.7e-3, 1e-6)}


def test_total_inertia_map_and_merged_columns() -> None:
    init = truth(healthy())
    pm = ParameterMap(("F_c", TOTAL), init, "linear")
    u = np.array([1.1, 1.2])
    flat = pm.flat(u)
    assert flat["J_M"] == pytest.approx(1.2 * init["J_M"])
    assert flat["m_L"] == pytest.approx(1.2 * init["m_L"])
    r2 = (init["lead"] / (2 * math.pi * init["i_belt"])) ** 2
    total = init["J_M"] + init["J_nut"] / init["i_belt"] ** 2 + init["m_L"] * r2
    assert total_inertia("linear", init) == pytest.approx(total)
    v = pm.values(u)
    assert v[TOTAL] == pytest.approx(total + 0.2 * (init["J_M"] + init["m_L"] * r2))
    G = pm.jacobian(u)  # d J_total / d u, checked by a difference
    du = np.array([0.0, 1e-6])
    assert G[1, 1] == pytest.approx((pm.values(u + du)[TOTAL] - v[TOTAL]) / 1e-6, rel=1e-6)
    J = np.arange(12.0).reshape(3, 4)
    names, Jm = merge_columns(J, ["F_c", "J_M", "sigma", "m_L"], "linear")
    assert names == ["F_c", TOTAL, "sigma"]
    np.testing.assert_allclose(Jm[:, 1], J[:, 1] + J[:, 3])


def test_batch_means_covariance_of_correlated_residuals() -> None:
    # the mean of AR(1) noise: var = s^2 / n (1 + rho) / (1 - rho) for large n
    rng = np.random.default_rng(4)
    n, rho, reps = 4000, 0.8, 200
    est = []
    for _ in range(reps):
        e = np.empty(n)
        e[0] = rng.normal()
        for i in range(1, n):
            e[i] = rho * e[i - 1] + math.sqrt(1 - rho * rho) * rng.normal()
        r = e - e.mean()  # the residual at the fitted mean
        est.append(batch_means_covariance(np.ones((n, 1)), r, 1)[0, 0])
    want = (1 + rho) / (1 - rho) / n
    assert np.median(est) == pytest.approx(want, rel=0.2)
    # white noise: s^2 / n, and two signals sampled at the same instants are one score
    r = rng.normal(size=2 * n)
    J = np.ones((2 * n, 1))
    assert batch_means_covariance(J, r, 2)[0, 0] == pytest.approx(1 / (2 * n), rel=0.3)
    with pytest.raises(ValueError, match="equal blocks"):
        batch_means_covariance(np.ones((5, 1)), np.zeros(5), 2)
