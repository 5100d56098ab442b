"""GUM budget (Table 6-5), Type A (eq. 6-10) and the JCGM 106 exceedance decision rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from sim_core.uncertainty import (
    ABSOLUTE_TERMS,
    REMOUNTED_TERMS,
    SAME_MOUNTING_TERMS,
    Estimate,
    UncertaintyBudget,
    acceptance_limit,
    confident_exceedance,
    exceedance_probabilities,
    exceedance_probability,
    log_sigma,
    mean_with_uncertainty,
    ratio,
    rss,
    with_type_b,
)

values = st.floats(1e-3, 1e3)
u_rels = st.floats(1e-3, 2.0)


def test_table_6_5_defaults_and_combined_budget_by_hand() -> None:
    b = UncertaintyBudget()
    assert b.components() == {
        "temperature": 0.081,
        "couplant_stability": 0.016,
        "mounting": 0.17,
        "remounting": 0.31,
        "sensitivity": 0.05,
        "placement": 0.217,
        "wave_path": 0.10,
        "geometry": 0.08,
    }
    # 0.081^2 + 0.016^2 + 0.17^2 + 0.31^2 + 0.05^2 + 0.217^2 + 0.1^2 + 0.08^2, by hand
    hand = 0.006561 + 0.000256 + 0.0289 + 0.0961 + 0.0025 + 0.047089 + 0.01 + 0.0064
    assert hand == pytest.approx(0.197806, rel=1e-12)
    assert b.combined() == pytest.approx(math.sqrt(0.197806), rel=1e-12)  # 44.5 %
    assert b.combined(ABSOLUTE_TERMS) == b.combined()
    assert b.combined(SAME_MOUNTING_TERMS) == pytest.approx(math.sqrt(0.006817), rel=1e-12)
    remount = 0.006817 + 0.0289 + 0.0961 + 0.047089
    assert b.combined(REMOUNTED_TERMS) == pytest.approx(math.sqrt(remount), rel=1e-12)


def test_budget_is_configurable_and_validated() -> None:
    assert UncertaintyBudget(remounting=0.0).combined() == pytest.approx(
        math.sqrt(0.197806 - 0.0961), rel=1e-12
    )
    with pytest.raises(ValueError, match="temperature"):
        UncertaintyBudget(temperature=-0.01)
    with pytest.raises(ValueError, match="unknown budget terms"):
        UncertaintyBudget().combined(["humidity"])


def test_type_a_mean_eq_6_10() -> None:
    est = mean_with_uncertainty([1.0, 2.0, 3.0, 4.0])
    assert est.value == 2.5
    # s = sqrt(5/3), u = s / sqrt(4)
    assert est.u == pytest.approx(math.sqrt(5.0 / 3.0) / 2.0, rel=1e-12)
    with pytest.raises(ValueError):
        mean_with_uncertainty([1.0])


def test_type_a_and_type_b_combine_root_sum_square() -> None:
    est = with_type_b(Estimate(0.010, 0.0003), 0.04)  # 3 % Type A, 4 % Type B
    assert est.u == pytest.approx(0.0005, rel=1e-12)  # 3-4-5
    r = ratio(Estimate(6.0, 0.18), Estimate(2.0, 0.08), u_rel_b=0.0)  # 3 % and 4 %
    assert r.value == 3.0
    assert r.u == pytest.approx(3.0 * 0.05, rel=1e-12)


def test_ratio_propagation_against_monte_carlo() -> None:
    rng = np.random.default_rng(0)
    num = 0.02 * (1 + 0.03 * rng.standard_normal(200_000))
    den = 0.004 * (1 + 0.02 * rng.standard_normal(200_000))
    r = num / den
    est = ratio(Estimate(0.02, 0.02 * 0.03), Estimate(0.004, 0.004 * 0.02))
    assert est.u_rel == pytest.approx(np.std(r) / np.mean(r), rel=0.02)


@given(values, u_rels)
def test_exactly_at_the_limit_is_fifty_percent(value: float, u_rel: float) -> None:
    assert exceedance_probability(value, u_rel * value, value) == pytest.approx(0.5, abs=1e-12)
    p_lin = exceedance_probability(value, u_rel * value, value, scale="linear")
    assert p_lin == pytest.approx(0.5, abs=1e-12)


@given(values, st.floats(0.2, 5.0), u_rels, st.floats(1.01, 10.0))
def test_larger_uncertainty_moves_toward_fifty_percent(
    limit: float, frac: float, u_rel: float, grow: float
) -> None:
    value = limit * frac
    p1 = exceedance_probability(value, u_rel * value, limit)
    p2 = exceedance_probability(value, grow * u_rel * value, limit)
    assert abs(p2 - 0.5) <= abs(p1 - 0.5) + 1e-12
    if frac != 1.0:
        assert (p1 - 0.5) * (p2 - 0.5) >= 0  # never crosses to the other side


@given(values, u_rels, st.floats(1.0001, 3.0))
def test_exceedance_rises_with_the_measured_value(limit: float, u_rel: float, up: float) -> None:
    lo = exceedance_probability(limit / up, u_rel * limit / up, limit)
    hi = exceedance_probability(limit * up, u_rel * limit * up, limit)
    assert lo < 0.5 < hi
    assert lo == pytest.approx(1.0 - hi, abs=1e-12)  # symmetric in ratios on the log scale


def test_log_scale_against_scipy_lognormal() -> None:
    for value, u_rel, limit in [(5.5, 0.1, 5.0), (2.675, 0.445, 2.0), (1.0, 0.3, 3.0)]:
        s = math.sqrt(math.log(1 + u_rel**2))
        ref = stats.lognorm(s=s, scale=value)
        assert ref.std() / ref.mean() == pytest.approx(u_rel, rel=1e-10)  # CV = u_rel
        assert ref.median() == pytest.approx(value, rel=1e-12)
        assert exceedance_probability(value, u_rel * value, limit) == pytest.approx(
            float(ref.sf(limit)), rel=1e-10
        )
    assert log_sigma(0.01) == pytest.approx(0.01, rel=1e-4)


def test_linear_scale_is_the_normal_of_jcgm_106() -> None:
    assert exceedance_probability(4.0, 1.0, 5.0, scale="linear") == pytest.approx(
        float(stats.norm.sf(1.0)), rel=1e-12
    )
    assert exceedance_probability(-1.0, 0.5, 0.0, scale="linear") == pytest.approx(
        float(stats.norm.sf(2.0)), rel=1e-12
    )
    with pytest.raises(ValueError):
        exceedance_probability(-1.0, 0.5, 0.0)  # log scale needs positive values


@pytest.mark.parametrize("scale", ["log", "linear"])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_guard_banded_acceptance_limit_round_trip(scale: str, confidence: float) -> None:
    limit, u = 5.0, 0.5  # 10 % at the limit
    a_up = acceptance_limit(limit, u, confidence, scale=scale)  # type: ignore[arg-type]
    a_lo = acceptance_limit(limit, u, confidence, scale=scale, side="conform")  # type: ignore[arg-type]
    assert a_lo < limit < a_up
    # at the acceptance limit the measurand's uncertainty is u_rel of that value
    u_up = u / limit * a_up if scale == "log" else u
    u_lo = u / limit * a_lo if scale == "log" else u
    p_up = exceedance_probability(a_up, u_up, limit, scale=scale)  # type: ignore[arg-type]
    p_lo = exceedance_probability(a_lo, u_lo, limit, scale=scale)  # type: ignore[arg-type]
    assert p_up == pytest.approx(confidence, abs=1e-12)
    assert 1.0 - p_lo == pytest.approx(confidence, abs=1e-12)


def test_decision_rule_alarms_only_when_confident() -> None:
    limit, u_rel, conf = 5.0, 0.1, 0.95
    guard = acceptance_limit(limit, u_rel * limit, conf)
    assert guard == pytest.approx(5.0 * math.exp(1.6448536269514722 * log_sigma(0.1)), rel=1e-12)
    assert not confident_exceedance(5.5, 0.55, limit, conf)  # above 5x but not confidently
    assert confident_exceedance(guard * 1.001, guard * 1.001 * u_rel, limit, conf)
    assert not confident_exceedance(guard * 0.999, guard * 0.999 * u_rel, limit, conf)
    ps = exceedance_probabilities(2.675, 0.1 * 2.675, [2.0, 3.0, 5.0])
    assert ps[0] > 0.99 and ps[1] < 0.5 and ps[2] < 1e-6
    with pytest.raises(ValueError):
        confident_exceedance(5.5, 0.55, limit, 1.0)


def test_zero_uncertainty_is_a_hard_comparison() -> None:
    assert exceedance_probability(5.1, 0.0, 5.0) == 1.0
    assert exceedance_probability(4.9, 0.0, 5.0) == 0.0
    assert rss(3.0, 4.0) == 5.0


def test_examples_in_the_health_modules_run() -> None:
    import doctest

    from sim_core import failure_modes, health, life, uncertainty

    for mod in (uncertainty, health, life, failure_modes):
        failed, tried = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert tried > 0 and failed == 0, mod.__name__
