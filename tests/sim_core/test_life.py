"""Ballscrew fatigue life (ISO 3408-5 form, eq. 8-1..8-4) and Palmgren-Miner (the trend RUL
is tested in test_wear_forecast.py)."""

from __future__ import annotations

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
    f_w_at,
    fatigue_life,
    life_hours,
    mean_speed,
    nut_speed_rpm,
    reliability_factor,
    remaining_life_hours,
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


# -- each record at the f_w of its own time (issue 15) ---------------------------------------

D0 = Duty(F_m=3000.0, n_m_rpm=1000.0, revolutions=1000.0, duration=60.0)  # 1000 rev at 3 kN
d0 = 1000.0 / 125e6  # its share of L = (15 kN / 3 kN)^3 10^6 = 125e6 rev at f_w 1.0: 8e-6


def test_each_record_is_spent_at_its_own_f_w_by_hand() -> None:
    """9 records at f_w 1.0 and one at 1.6: D = (9 x 1.0^3 + 1 x 1.6^3) d0 = 13.096 d0. The
    newest f_w applied to all ten would give 10 x 4.096 d0, 3.13 times that."""
    life = fatigue_life([D0] * 10, [1.0] * 9 + [1.6], C_A)
    assert life.consumed == pytest.approx(13.096 * 8e-6, rel=1e-12)
    assert life.cumulative[8] == pytest.approx(9 * d0, rel=1e-12)
    assert life.cumulative[9] - life.cumulative[8] == pytest.approx(4.096 * d0, rel=1e-12)
    rescaled = fatigue_life([D0] * 10, 1.6, C_A).consumed
    assert rescaled / life.consumed == pytest.approx(40.96 / 13.096, rel=1e-12)
    # the records as one duty: F_m 3 kN, f_w_m = 1.3096^(1/3), 600 s at 1000 rpm
    assert life.F_m == pytest.approx(3000.0, rel=1e-12) and life.n_m_rpm == 1000.0
    assert life.f_w_m == pytest.approx(1.3096 ** (1 / 3), rel=1e-12)
    assert life.L_h == pytest.approx(125e6 / 1.3096 / 60_000.0, rel=1e-12)
    assert life.consumed == pytest.approx(life.duration / 3600.0 / life.L_h, rel=1e-12)


def test_f_w_valid_at_each_time_is_the_newest_class_at_or_before_it() -> None:
    t_class, f_class = [10.0, 20.0, 20.0, 30.0], [1.2, 1.5, 1.6, 2.5]
    got = f_w_at([5.0, 10.0, 15.0, 20.0, 29.9, 31.0], t_class, f_class, before=1.1)
    assert got.tolist() == [1.1, 1.2, 1.2, 1.6, 1.6, 2.5]  # equal times: the later one
    assert f_w_at([1.0, 2.0], [], []).tolist() == [1.0, 1.0]  # no class yet: 1.0
    with pytest.raises(ValueError, match="non-decreasing"):
        f_w_at([1.0], [2.0, 1.0], [1.0, 1.5])
    with pytest.raises(ValueError):
        f_w_at([1.0], [1.0], [0.0])


def test_a_class_change_does_not_rewrite_the_past() -> None:
    """Ten daily records; the class is 1.0 from day 0 and 1.6 from day 9.5. A new 2.5 class
    on day 10.5 and an eleventh record leave the first ten records' life as it was."""
    t_rec = np.arange(1.0, 11.0)
    before = fatigue_life([D0] * 10, f_w_at(t_rec, [0.0, 9.5], [1.0, 1.6]).tolist(), C_A)
    assert before.consumed == pytest.approx(13.096 * d0, rel=1e-12)
    t_rec = np.arange(1.0, 12.0)
    f_w = f_w_at(t_rec, [0.0, 9.5, 10.5], [1.0, 1.6, 2.5])
    after = fatigue_life([D0] * 11, f_w.tolist(), C_A)
    assert after.cumulative[:10] == before.cumulative  # exactly: nothing recomputed
    assert after.consumed - before.consumed == pytest.approx(2.5**3 * d0, rel=1e-12)
