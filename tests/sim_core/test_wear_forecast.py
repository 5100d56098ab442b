"""Wear forecast: trend of a degradation indicator to a threshold, RUL counted from now."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.wear_forecast import (
    fit_trend,
    forecast_crossing,
    remaining_useful_life,
    trend_band,
)

B, S, Y0, Y_TH = 0.02, 0.15, 1.0, 5.0  # slope 1/unit, noise, start, threshold
T_TRUE = (Y_TH - Y0) / B  # 200


def _series(seed: int, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 5.0
    return t, Y0 + B * t + rng.normal(0.0, S, n)


def test_true_crossing_lies_in_the_band_at_its_stated_coverage() -> None:
    """95 % bands from the first 20 records (t <= 95, crossing at 200), 300 seeds: the
    trend band covers the true crossing at >= 90 % (binomial s.e. ~1.3 %), the wider
    prediction band at >= 95 %; the forecast itself always lies inside its band."""
    hit_c = hit_p = 0
    for seed in range(300):
        t, y = _series(seed, 20)
        fit = fit_trend(t, y, "linear")
        c = forecast_crossing(fit, Y_TH, 0.95, "confidence")
        p = forecast_crossing(fit, Y_TH, 0.95, "prediction")
        assert c.t is not None and c.lower is not None and c.upper is not None
        assert p.lower is not None and p.upper is not None
        assert c.lower <= c.t <= c.upper and p.lower <= c.lower and c.upper <= p.upper
        hit_c += c.lower <= T_TRUE <= c.upper
        hit_p += p.lower <= T_TRUE <= p.upper
    assert hit_c / 300 >= 0.90
    assert hit_p / 300 >= 0.95


def test_band_narrows_as_data_accumulate() -> None:
    widths: dict[int, list[float]] = {10: [], 20: [], 40: []}
    for seed in range(100):
        t, y = _series(seed)
        for n, w in widths.items():
            cr = forecast_crossing(fit_trend(t[:n], y[:n], "linear"), Y_TH)
            assert cr.lower is not None and cr.upper is not None
            w.append(cr.upper - cr.lower)
    med = {n: float(np.median(w)) for n, w in widths.items()}
    assert med[10] > med[20] > med[40]  # medians 150, 49, 32 time units here


def test_model_choice_by_aic_and_exponential_crossing() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(30) * 5.0
    y = np.exp(0.01 * t) * np.exp(rng.normal(0.0, 0.05, t.size))
    fit = fit_trend(t, y)
    assert fit.model == "exponential"
    assert fit.b1 == pytest.approx(0.01, rel=0.1)
    hits = 0
    for seed in range(100):  # true crossing ln(5) / 0.01 = 161 inside the 95 % trend band
        y_s = np.exp(0.01 * t) * np.exp(np.random.default_rng(seed).normal(0.0, 0.05, t.size))
        cr = forecast_crossing(fit_trend(t, y_s, "exponential"), 5.0, 0.95, "confidence")
        assert cr.lower is not None and cr.upper is not None
        hits += cr.lower <= math.log(5.0) / 0.01 <= cr.upper
    assert hits >= 88  # binomial(100, 0.95): P(< 88) ~ 0.1 %
    t_lin, y_lin = _series(3)
    assert fit_trend(t_lin, y_lin).model == "linear"
    mean, lo, hi = trend_band(fit, [0.0, 300.0])
    assert np.all(lo < mean) and np.all(mean < hi) and np.all(lo > 0)


def test_no_upward_trend_returns_none_and_weak_trend_an_open_band() -> None:
    t = np.arange(30) * 5.0
    rng = np.random.default_rng(1)
    down = remaining_useful_life(t, 2.0 - 0.001 * t + rng.normal(0, 0.1, 30), Y_TH, now=t[-1])
    assert down.rul is None and down.crossing.t is None and down.crossing.upper is None
    weak = 2.0 + 0.001 * t + rng.normal(0, 0.3, 30)
    flat = remaining_useful_life(t, weak, Y_TH, now=t[-1], model="linear")
    assert flat.crossing.upper == math.inf and flat.rul_upper == math.inf
    assert flat.rul is not None and flat.rul > 0


def test_rul_is_counted_from_now_by_hand() -> None:
    """A noise-free line y = 1 + 0.1 t reaches 5 at t = 40 exactly (band of zero width)."""
    t, y = [0.0, 10.0, 20.0, 30.0], [1.0, 2.0, 3.0, 4.0]
    at_last = remaining_useful_life(t, y, 5.0, now=30.0, model="linear")
    assert at_last.crossing.t == pytest.approx(40.0, abs=1e-9)
    assert at_last.rul == pytest.approx(10.0, abs=1e-9) and not at_last.overdue
    later = remaining_useful_life(t, y, 5.0, now=36.5, model="linear")
    assert later.rul == pytest.approx(3.5, abs=1e-9)  # 40 - 36.5: time since the last record
    assert later.rul_lower == pytest.approx(3.5, abs=1e-9)  # is gone from the RUL and its band
    assert later.rul_upper == pytest.approx(3.5, abs=1e-9)
    assert later.now == 36.5 and later.crossing.t == at_last.crossing.t  # the forecast itself


def test_past_crossing_is_overdue_with_rul_zero() -> None:
    t, y = [0.0, 10.0, 20.0, 30.0], [1.0, 2.0, 3.0, 4.0]
    late = remaining_useful_life(t, y, 5.0, now=52.0, model="linear")
    assert late.overdue and late.rul == 0.0 and late.rul_upper == 0.0
    assert late.crossing.t is not None and 52.0 - late.crossing.t == pytest.approx(12.0)
    exactly = remaining_useful_life(t, y, 5.0, now=40.0 + 1e-9, model="linear")
    assert exactly.overdue
    crossed = remaining_useful_life(t, y, 2.5, now=30.0, model="linear")  # y passed 2.5 at 15
    assert crossed.overdue and crossed.rul == 0.0
    with pytest.raises(ValueError, match="now"):
        remaining_useful_life(t, y, 5.0, now=math.nan)


def test_band_ends_are_counted_from_now_too() -> None:
    t, y = _series(0)  # crossing 199.2 in the band 186.7 ... 212.0 here
    c = remaining_useful_life(t, y, Y_TH, now=float(t[-1])).crossing
    assert c.t is not None and c.lower is not None and c.upper is not None
    now = 190.0
    assert c.lower < now < c.t  # "now" inside the band, before the forecast crossing
    inside = remaining_useful_life(t, y, Y_TH, now=now)
    assert inside.rul == pytest.approx(c.t - now) and not inside.overdue
    assert inside.rul_lower == 0.0  # the band's early end is already past
    assert inside.rul_upper == pytest.approx(c.upper - now)
    with pytest.raises(ValueError):
        fit_trend([0.0, 1.0], [1.0, 2.0])


def test_examples_run() -> None:
    import doctest

    from sim_core import life, wear_forecast

    for mod in (life, wear_forecast):
        failed, tried = doctest.testmod(mod)
        assert tried > 0 and failed == 0, mod.__name__
