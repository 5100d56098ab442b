"""AE load factor and Table 8-3 classes, f_w, sensor-health Bayes, Table 8-2 and debounce."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from sim_core.failure_modes import (
    FAILURE_MODES,
    DebounceConfig,
    alarm_signal,
    debounce,
    likely_causes,
)
from sim_core.health import (
    CLASSES,
    FEED_EXPONENT_TABLE_7_3,
    FeedLaw,
    assess_load_factor,
    classify,
    f_w_from_load_factor,
    fit_feed_law,
    load_factor,
    load_factor_estimate,
)
from sim_core.sensor_health import (
    PLBCheck,
    SensorHealthConfig,
    bayes_update,
    plb_log_likelihood_ratio,
    sensor_health,
)
from sim_core.uncertainty import Estimate

FEEDS = (10000.0, 20000.0, 30000.0, 40000.0, 50000.0)
# Table 7-3 RMS (averaged, gantry), 10000 ... 50000 mm/min
TABLE_7_3 = {
    "slave Y-": (0.004, 0.006, 0.011, 0.014, 0.019),
    "slave Y+": (0.004, 0.007, 0.014, 0.020, 0.024),
    "master Y-": (0.004, 0.007, 0.012, 0.020, 0.028),
    "master Y+": (0.004, 0.0107, 0.022, 0.0286, 0.031),
}
# ratios to the 0.004 baseline: e.g. master Y+ 2.675, 5.5, 7.15, 7.75
EXPECTED = {
    "slave Y-": ("smooth", "smooth", "normal", "elevated", "elevated"),
    "slave Y+": ("smooth", "smooth", "elevated", "high_wear", "high_wear"),
    "master Y-": ("smooth", "smooth", "normal", "high_wear", "high_wear"),
    "master Y+": ("smooth", "normal", "high_wear", "high_wear", "high_wear"),
}


def test_table_7_3_gives_the_classes_the_thesis_describes() -> None:
    """Sec. 8.1.4 / Table 8-3 against the 10000 mm/min baseline 0.004: master Y+ at 20000 is
    above 2x (2.675), at 30000 above 5x (5.5: high wear); 40000-50000 "too excessive"."""
    assert load_factor(0.0107, 0.004) == pytest.approx(2.675, rel=1e-12)
    assert load_factor(0.022, 0.004) == pytest.approx(5.5, rel=1e-12)
    for series, rms in TABLE_7_3.items():
        got = tuple(classify(load_factor(r, 0.004)) for r in rms)
        assert got == EXPECTED[series], series
    # 0.02 / 0.004 and 0.012 / 0.004 are exactly 5.0 and 3.0 in floating point
    assert classify(5.0) == "high_wear" and classify(3.0) == "normal"
    assert classify(2.0) == "smooth" and classify(4.999) == "elevated"


def test_feed_law_fitted_to_table_7_3_and_normalisation() -> None:
    f = np.tile(FEEDS, 4)
    rms = np.concatenate([TABLE_7_3[k] for k in TABLE_7_3])
    groups = np.repeat(list(TABLE_7_3), 5)
    law = fit_feed_law(f / 60e3, rms, groups)
    assert law.k == pytest.approx(FEED_EXPONENT_TABLE_7_3, abs=1e-4)
    assert law.n == 20 and 0.0 < law.u_k < 0.2
    assert fit_feed_law(f / 60e3, rms).k == pytest.approx(law.k, abs=1e-9)  # equal intercepts here
    # taking the feed out leaves every Table 7-3 value within 2x of the baseline: a healthy
    # machine at its operating point, although the raw ratio says high wear
    for rms_s in TABLE_7_3.values():
        for feed, r in zip(FEEDS, rms_s, strict=True):
            a = load_factor(r, 0.004, feed_m_s=feed / 60e3, baseline_feed_m_s=10000.0 / 60e3)
            assert 0.6 < a <= 2.0
    assert load_factor(
        0.022, 0.004, feed_m_s=0.5, baseline_feed_m_s=10000.0 / 60e3, feed_exponent=0.0
    ) == pytest.approx(5.5)
    with pytest.raises(ValueError):
        load_factor(0.02, 0.004, feed_m_s=20000.0 / 60e3)


def test_feed_law_recovers_a_known_exponent() -> None:
    rng = np.random.default_rng(3)
    f = np.repeat([5000.0, 10000.0, 20000.0, 30000.0], 6)
    rms = 0.004 * (f / 10000.0) ** 1.4 * np.exp(rng.normal(0.0, 0.05, f.size))
    law = fit_feed_law(f / 60e3, rms)
    assert abs(law.k - 1.4) < 3 * law.u_k
    assert law.u_k < 0.05


def test_f_w_knots_and_class_ranges_of_table_8_3() -> None:
    assert [f_w_from_load_factor(a) for a in (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 7.5, 10.0, 50.0)] == [
        pytest.approx(v) for v in (1.0, 1.0, 1.2, 1.5, 1.5, 1.5, 2.0, 2.5, 2.5)
    ]
    ranges = {"smooth": (1.0, 1.2), "normal": (1.2, 1.5), "elevated": (1.5, 1.5)}
    ranges["high_wear"] = (1.5, 2.5)
    for a in np.linspace(0.0, 20.0, 401):
        lo, hi = ranges[classify(float(a))]
        assert lo - 1e-12 <= f_w_from_load_factor(float(a)) <= hi + 1e-12


@given(st.floats(0.0, 50.0), st.floats(0.0, 5.0))
def test_f_w_is_continuous_and_non_decreasing(a: float, da: float) -> None:
    f1, f2 = f_w_from_load_factor(a), f_w_from_load_factor(a + da)
    assert f1 <= f2 <= f1 + 0.3 * da + 1e-12  # steepest segment 0.3 per unit of a


def test_assessment_probabilities_by_hand() -> None:
    est = Estimate(5.5, 5.5 * 0.1)
    res = assess_load_factor(est, confidence=0.95)
    s = math.sqrt(math.log(1.01))
    p5 = float(stats.norm.sf(math.log(5.0 / 5.5) / s))
    assert res.p_exceed[2] == pytest.approx(p5, rel=1e-12)  # ~0.83: above 5x, not confidently
    assert res.cls == "high_wear" and res.confident_cls == "elevated"
    assert sum(res.p_class) == pytest.approx(1.0, abs=1e-12)
    assert res.f_w_low <= res.f_w <= res.f_w_high
    at = assess_load_factor(Estimate(5.0, 0.5))
    assert at.p_exceed[2] == pytest.approx(0.5, abs=1e-12)
    sure = assess_load_factor(Estimate(8.0, 0.08))
    assert sure.confident_cls == "high_wear" and sure.p_class[3] > 0.999


@given(st.floats(1.0, 10.0), st.floats(0.01, 0.3), st.floats(1.1, 5.0))
def test_more_uncertainty_never_makes_a_class_more_certain(a: float, u: float, g: float) -> None:
    tight = assess_load_factor(Estimate(a, a * u))
    wide = assess_load_factor(Estimate(a, a * u * g))
    for pt, pw in zip(tight.p_exceed, wide.p_exceed, strict=True):
        assert abs(pw - 0.5) <= abs(pt - 0.5) + 1e-12
    assert CLASSES.index(wide.confident_cls) <= CLASSES.index(tight.confident_cls)


def test_load_factor_uncertainty_by_hand() -> None:
    rms = Estimate(0.022, 0.022 * 0.03)  # mean of repeats, 3 %
    base = Estimate(0.004, 0.004 * 0.04)  # baseline mean, s / sqrt(n) = 4 %
    a = load_factor_estimate(rms, base)
    assert a.value == pytest.approx(5.5)
    assert a.u_rel == pytest.approx(math.sqrt(0.03**2 + 0.04**2 + 0.081**2 + 0.016**2), rel=1e-12)
    b = load_factor_estimate(rms, base, terms=("temperature", "remounting"))
    assert b.u_rel == pytest.approx(math.sqrt(0.03**2 + 0.04**2 + 0.081**2 + 0.31**2), rel=1e-12)
    law = FeedLaw(k=1.2, u_k=0.1, rms_ref=0.004, feed_ref_m_s=10000.0 / 60e3, n=20)
    c = load_factor_estimate(
        rms, base, feed_m_s=0.5, baseline_feed_m_s=10000.0 / 60e3, feed_law=law, terms=()
    )
    assert c.value == pytest.approx(5.5 / 3.0**1.2, rel=1e-12)
    assert c.u_rel == pytest.approx(math.sqrt(0.03**2 + 0.04**2 + (math.log(3) * 0.1) ** 2))


# -- sensor health ----------------------------------------------------------------------

REF = PLBCheck(1.0, 1e-3)


def _ln_normal_pdf(x: float, mu: float, s: float) -> float:
    return -0.5 * ((x - mu) / s) ** 2 - math.log(s * math.sqrt(2 * math.pi))


def test_bayes_hand_computed_case() -> None:
    """Prior 0.05, hazard 0.01, one check at half the amplitude and the same duration."""
    res = sensor_health([REF, PLBCheck(0.5, 1e-3)])
    x = math.log(0.5)
    llr = (
        _ln_normal_pdf(x, math.log(0.5), 0.5)
        - _ln_normal_pdf(x, 0.0, 0.12)
        + _ln_normal_pdf(0.0, math.log(0.6), 0.5)
        - _ln_normal_pdf(0.0, 0.0, 0.15)
    )
    lr = math.exp(llr)
    p = 0.05 + 0.95 * 0.01  # eq. 6-11 prior after the transition
    post = p * lr / (p * lr + (1 - p))
    assert res.llr_checks[0] == pytest.approx(llr, rel=1e-12)
    assert res.p_faulty == pytest.approx(post, rel=1e-12)
    assert res.history == (0.05, pytest.approx(post, rel=1e-12))
    assert res.doubtful
    assert bayes_update(0.2, math.log(3.0)) == pytest.approx(0.6 / 1.4, rel=1e-12)


def test_posterior_rises_with_failed_checks_and_falls_with_good_ones() -> None:
    bad, good = PLBCheck(0.6, 0.8e-3), PLBCheck(1.02, 1e-3)
    res = sensor_health([REF, good, bad, bad, good, good])
    h = res.history
    assert h[1] < h[0]  # a good check after mounting
    assert h[1] < h[2] < h[3]  # failed checks
    assert h[3] > h[4] > h[5]  # good ones again
    assert not sensor_health([REF, good, good]).doubtful


@given(st.floats(0.01, 1.0), st.floats(0.01, 1.0))
def test_a_weaker_burst_is_more_suspicious(r1: float, r2: float) -> None:
    lo, hi = min(r1, r2), max(r1, r2)
    p_lo = sensor_health([REF, PLBCheck(lo, 1e-3)]).p_faulty
    p_hi = sensor_health([REF, PLBCheck(hi, 1e-3)]).p_faulty
    assert p_lo >= p_hi - 1e-12


def test_snr_and_spikes_enter_the_posterior() -> None:
    base = sensor_health([REF])
    assert base.p_faulty == pytest.approx(0.05, rel=1e-12) and base.history == (0.05,)
    assert sensor_health([REF], snr=1.5).p_faulty > 0.05 > sensor_health([REF], snr=20).p_faulty
    noisy = sensor_health([REF], spikes=(10, 0.131))  # 10 EM spikes in a 131 ms record
    quiet = sensor_health([REF], spikes=(0, 0.131))
    assert noisy.p_faulty > 0.5 and quiet.p_faulty < 0.05
    assert noisy.llr_spikes == pytest.approx(10 * math.log(20.0) - 19.0 * 0.131, rel=1e-12)
    cfg = SensorHealthConfig(doubtful=0.9)
    two = sensor_health([REF], spikes=(2, 0.131))  # P(F) ~ 0.6
    assert two.doubtful and not sensor_health([REF], spikes=(2, 0.131), cfg=cfg).doubtful
    with pytest.raises(ValueError):
        SensorHealthConfig(prior=1.5)
    with pytest.raises(ValueError):
        PLBCheck(0.0, 1e-3)
    assert plb_log_likelihood_ratio(REF, REF) < 0  # identical to the reference: sound


# -- failure modes (Table 8-2) and debounce ---------------------------------------------


def test_table_8_2_rows_and_causes() -> None:
    keys = [m.key for m in FAILURE_MODES]
    assert keys == [
        "bearing_wear",
        "drive_shaft_wear",
        "seal_break",
        "drive_shaft_break",
        "ball_nut_rollers",
        "ballscrew_distortion",
        "ball_nut_jam",
        "return_tube",
        "motor_stall",
    ]
    ae = likely_causes([alarm_signal("ae_class", "high_wear")])
    assert {m.key for m in ae} == {
        "bearing_wear",
        "drive_shaft_wear",
        "ball_nut_rollers",
        "ballscrew_distortion",
        "ball_nut_jam",
        "return_tube",
    }
    pos = likely_causes(["ae", alarm_signal("residual", "e")])
    assert [m.key for m in pos[:2]] == ["ball_nut_jam", "return_tube"]  # seen on both
    drift = likely_causes([alarm_signal("drift", "F_c")])
    assert "ballscrew_distortion" in {m.key for m in drift}
    assert [m.key for m in likely_causes(["indicator"])] == ["drive_shaft_break", "motor_stall"]
    assert alarm_signal("residual", "tau_M") == "motor_current"
    with pytest.raises(ValueError):
        alarm_signal("residual", "colour")


def test_every_residual_and_fitted_parameter_names_a_signal() -> None:
    from sim_core import calibration

    for name in calibration.FIT_SIGNALS:
        assert alarm_signal("residual", name) in ("motor_current", "position")
    for names in calibration.CANDIDATES.values():
        for name in names:
            assert likely_causes([alarm_signal("drift", name)]), name


def test_debounce_n_of_m_raise_k_clear_by_hand() -> None:
    cfg = DebounceConfig(n=3, m=5, k=3)
    flags = [1, 0, 1, 0, 1, 0, 0, 0, 1, 1, 1]
    want = [0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 1]
    assert debounce([bool(f) for f in flags], cfg).tolist() == [bool(w) for w in want]
    with pytest.raises(ValueError):
        DebounceConfig(n=6, m=5)


@given(st.lists(st.booleans(), max_size=40), st.integers(1, 5), st.integers(0, 4))
def test_debounce_never_raises_on_fewer_than_n_exceedances(
    flags: list[bool], n: int, extra: int
) -> None:
    cfg = DebounceConfig(n=n, m=n + extra, k=2)
    out = debounce(flags, cfg)
    if sum(flags) < n:
        assert not out.any()
    for i in np.flatnonzero(out[1:] & ~out[:-1]) + 1:  # each raise needs n of the last m
        assert sum(flags[max(0, i + 1 - cfg.m) : i + 1]) >= n
    if flags and all(flags):
        assert out.tolist() == [i >= n - 1 for i in range(len(flags))]
