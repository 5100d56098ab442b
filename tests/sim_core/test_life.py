"""Ballscrew life (ISO 3408-5 form, eq. 8-1..8-4), Palmgren-Miner, and the RUL trend."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from sim_core.life import (
    A1_ISO_281_2007,
    A1_ISO_3408_5,
    BallscrewParams,
    Duty,
    DutyPhase,
    FAR_32x32,
    a1_weibull,
    accumulate_consumed,
    basic_life,
    consumed_fraction,
    duty_from_phases,
    duty_from_series,
    fit_trend,
    forecast_crossing,
    life_hours,
    mean_speed,
    nut_speed_rpm,
    reliability_factor,
    remaining_life_hours,
    remaining_useful_life,
    trend_band,
)

C_A = 15_000.0
THREE_STEP = [  # (F_a N, n rpm, t s)
    DutyPhase(2000.0, 500.0, 30.0),
    DutyPhase(4000.0, 1500.0, 50.0),
    DutyPhase(1000.0, 3000.0, 20.0),
]


def test_constant_load_and_speed_by_hand() -> None:
    duty = duty_from_phases([DutyPhase(3000.0, 1000.0, 60.0)])
    assert duty.F_m == pytest.approx(3000.0, rel=1e-12)
    assert duty.n_m_rpm == pytest.approx(1000.0, rel=1e-12)
    assert duty.revolutions == pytest.approx(1000.0, rel=1e-12)
    L_rev = basic_life(C_A, duty.F_m)
    assert L_rev == pytest.approx(125e6, rel=1e-9)  # (15000 / 3000)^3 x 10^6
    assert life_hours(L_rev, duty.n_m_rpm) == pytest.approx(125e6 / 60_000.0, rel=1e-9)


def test_three_step_duty_cycle_by_hand() -> None:
    duty = duty_from_phases(THREE_STEP)
    # revolutions 250, 1250, 1000; F_m^3 = (2000^3 250 + 4000^3 1250 + 1000^3 1000) / 2500
    F_m3 = (8e9 * 250 + 6.4e10 * 1250 + 1e9 * 1000) / 2500  # = 3.32e10 N^3
    assert duty.revolutions == pytest.approx(2500.0, rel=1e-12)
    assert duty.F_m == pytest.approx(3.32e10 ** (1 / 3), rel=1e-9)
    assert F_m3 == pytest.approx(3.32e10, rel=1e-12)
    # n_m = (500 x 30 + 1500 x 50 + 3000 x 20) / 100 = 1500 rpm (time-weighted)
    assert duty.n_m_rpm == pytest.approx(1500.0, rel=1e-12)
    L_rev = basic_life(C_A, duty.F_m)
    assert L_rev == pytest.approx(15000.0**3 / 3.32e10 * 1e6, rel=1e-9)
    assert life_hours(L_rev, duty.n_m_rpm) == pytest.approx(
        15000.0**3 / 3.32e10 * 1e6 / 90_000.0, rel=1e-9
    )


def test_life_hours_is_the_operating_time_to_use_up_L() -> None:
    """Repeating the duty cycle, L revolutions take exactly L_h hours (ISO weighting by time;
    eq. 8-4 as printed, weighting by distance, would give 1500 -> 2100 rpm and fail this)."""
    cycle = [*THREE_STEP, DutyPhase(0.0, 0.0, 40.0)]  # with a 40 s dwell
    duty = duty_from_phases(cycle)
    L_rev = basic_life(C_A, duty.F_m)
    cycles = L_rev / duty.revolutions
    assert life_hours(L_rev, duty.n_m_rpm) == pytest.approx(
        cycles * duty.duration / 3600.0, rel=1e-9
    )
    assert duty.F_m == pytest.approx(duty_from_phases(THREE_STEP).F_m, rel=1e-12)  # dwell: no load
    distance_weighted = float(np.sum([p.n_rpm**2 * p.t for p in cycle]) / 2500.0 / 60.0)
    assert abs(distance_weighted - duty.n_m_rpm) > 100.0


def test_series_with_zero_order_hold_equals_phases() -> None:
    t = np.array([0.0, 30.0, 80.0, 100.0])
    duty = duty_from_series(t, [2000.0, -4000.0, 1000.0, 9e9], [500.0, -1500.0, 3000.0, 0.0])
    ref = duty_from_phases(THREE_STEP)
    for name in ("F_m", "n_m_rpm", "revolutions", "duration"):
        assert getattr(duty, name) == pytest.approx(getattr(ref, name), rel=1e-9)
    fine = np.linspace(0.0, 100.0, 1001)  # boundaries at samples 300 and 800
    F = np.select([fine < 30, fine < 80], [2000.0, 4000.0], 1000.0)
    n = np.select([fine < 30, fine < 80], [500.0, 1500.0], 3000.0)
    d2 = duty_from_series(fine, F, n)
    assert d2.F_m == pytest.approx(ref.F_m, rel=1e-9)
    assert d2.n_m_rpm == pytest.approx(ref.n_m_rpm, rel=1e-9)
    with pytest.raises(ValueError):
        duty_from_series([0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0])


@given(st.floats(100.0, 1e5), st.floats(1.01, 10.0))
def test_life_falls_with_the_cube_of_load(F: float, k: float) -> None:
    assert basic_life(C_A, k * F) / basic_life(C_A, F) == pytest.approx(k**-3, rel=1e-12)
    assert basic_life(C_A, k * F) < basic_life(C_A, F)


@given(st.floats(100.0, 1e5), st.floats(1.0, 2.5))
def test_f_w_multiplies_the_load(F: float, f_w: float) -> None:
    assert basic_life(C_A, F, f_w) == pytest.approx(basic_life(C_A, f_w * F), rel=1e-12)
    assert basic_life(C_A, F, f_w) == pytest.approx(basic_life(C_A, F) / f_w**3, rel=1e-12)


def _zero_or(lo: float, hi: float) -> st.SearchStrategy[float]:
    """0 or a value of physical size (subnormal floats say nothing about the duty)."""
    size = st.floats(lo, hi)
    return st.one_of(st.just(0.0), size, size.map(lambda x: -x))


phase = st.builds(DutyPhase, _zero_or(1e-3, 2e4), _zero_or(1e-3, 3000.0), st.floats(1e-3, 100.0))


@given(st.lists(phase, min_size=2, max_size=8), st.integers(1, 7))
def test_cubic_mean_bounds_and_miner_split_invariance(phases: list[DutyPhase], cut: int) -> None:
    cut = min(cut, len(phases) - 1)
    assume(sum(p.t for p in phases[:cut]) > 0 and sum(p.t for p in phases[cut:]) > 0)
    whole = duty_from_phases(phases)
    assume(whole.revolutions > 0)
    R = np.array([abs(p.n_rpm) * p.t / 60.0 for p in phases])
    F = np.array([abs(p.F_a) for p in phases])
    mean_F = float(np.sum(F * R) / R.sum())
    assert mean_F * (1 - 1e-9) <= whole.F_m <= F[R > 0].max() * (1 + 1e-9)  # power means
    parts = [duty_from_phases(phases[:cut]), duty_from_phases(phases[cut:])]
    total = accumulate_consumed(parts, 1.3, C_A)[-1]
    assert total == pytest.approx(consumed_fraction(whole, C_A, 1.3), rel=1e-9, abs=1e-300)


def test_reliability_factors_match_their_weibull_models() -> None:
    for table, t0 in ((A1_ISO_3408_5, 0.0), (A1_ISO_281_2007, 0.05)):
        for r, a1 in table.items():
            assert a1 == pytest.approx(a1_weibull(r, t0=t0), abs=0.005)  # tables round to 0.01
    assert reliability_factor(0.90) == 1.0
    assert reliability_factor(0.99) == 0.21
    assert reliability_factor(0.95, "ISO 281:2007") == 0.64
    assert basic_life(C_A, 3000.0, a_1=0.21) == pytest.approx(0.21 * 125e6, rel=1e-12)
    with pytest.raises(ValueError):
        reliability_factor(0.93)


def test_miner_sum_is_invariant_to_splitting_records() -> None:
    a = duty_from_phases(THREE_STEP[:2])
    b = duty_from_phases(THREE_STEP[2:])
    whole = duty_from_phases(THREE_STEP)
    acc = accumulate_consumed([a, b], 1.2, C_A)
    assert acc[-1] == pytest.approx(consumed_fraction(whole, C_A, 1.2), rel=1e-12)
    assert acc[0] < acc[1]
    # per-record f_w: each record consumes (f_w)^3 times more
    acc2 = accumulate_consumed([a, b], [1.0, 2.0], C_A)
    assert acc2[-1] == pytest.approx(consumed_fraction(a, C_A) + 8 * consumed_fraction(b, C_A))
    # a duty of exactly L revolutions uses up the whole life
    L = basic_life(C_A, 3000.0, 1.5)
    full = Duty(3000.0, 1000.0, L, L / 1000.0 * 60.0)
    assert consumed_fraction(full, C_A, 1.5) == pytest.approx(1.0, rel=1e-12)
    assert remaining_life_hours(0.25, full, C_A, 1.5) == pytest.approx(0.75 * L / 60_000.0)
    assert remaining_life_hours(1.2, full, C_A, 1.5) == 0.0


def test_far_unit_and_nut_speed() -> None:
    assert FAR_32x32.lead == 0.032 and FAR_32x32.C_a > 0
    # SPEC sec. 1: 50000 mm/min / 32 mm lead = 1563 rpm at the nut
    assert float(nut_speed_rpm(50.0 / 60.0, FAR_32x32.lead)) == pytest.approx(1562.5)
    assert mean_speed([-100.0, 100.0], [1.0, 1.0]) == 100.0  # direction does not matter
    with pytest.raises(ValueError):
        BallscrewParams(C_a=0.0, lead=0.032)


# -- RUL ------------------------------------------------------------------------------------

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
    down = remaining_useful_life(t, 2.0 - 0.001 * t + rng.normal(0, 0.1, 30), Y_TH)
    assert down.rul is None and down.crossing.t is None and down.crossing.upper is None
    weak = 2.0 + 0.001 * t + rng.normal(0, 0.3, 30)
    flat = remaining_useful_life(t, weak, Y_TH, model="linear")
    assert flat.crossing.upper == math.inf and flat.rul_upper == math.inf
    assert flat.rul is not None and flat.rul > 0


def test_rul_is_time_from_now_and_zero_once_crossed() -> None:
    t, y = _series(0)
    f = remaining_useful_life(t, y, Y_TH)
    assert f.t_now == t[-1]
    assert f.crossing.t is not None and f.rul == pytest.approx(f.crossing.t - t[-1])
    past = remaining_useful_life(t, y, 1.5)  # crossed near t = 25
    assert past.rul == 0.0
    with pytest.raises(ValueError):
        fit_trend([0.0, 1.0], [1.0, 2.0])
