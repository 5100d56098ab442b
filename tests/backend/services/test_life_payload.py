"""The life payload of GET .../health, from hand-made duty records and AE assessments (no
server): fatigue life record by record at the f_w of its own time, the RUL from now."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest

from backend.services.life import DutyRecord, FatigueStatus, ForecastStatus, fatigue, forecast
from sim_core.life import Duty

DAY0 = datetime(2026, 3, 1, 8, 0, tzinfo=UTC)
D0 = Duty(F_m=3000.0, n_m_rpm=1000.0, revolutions=1000.0, duration=60.0)
d0 = 1000.0 / 125e6  # one record's share at f_w 1.0 (C_a 15 kN: L = 125e6 rev)


def day(n: float) -> datetime:
    return DAY0 + timedelta(days=n)


def capture(when: datetime, f_w: float, a: float = 1.0) -> dict[str, Any]:
    """An assessed AE record as health.axis_evaluations gives it."""
    return {"time": when.isoformat(), "a": a, "f_w": f_w, "f_w_band": [f_w, f_w], "spike": False}


RECORDS = [DutyRecord(upload_id=j, start=day(j), duty=D0) for j in range(1, 11)]


def test_each_duty_record_at_the_class_of_its_own_time() -> None:
    """Class f_w 1.0 from day 1 07:00, 1.6 from day 10 07:00: records 1..9 at 1.0, record 10
    at 1.6 (hand sum 9 + 1.6^3 = 13.096 shares), never 10 x 1.6^3 (the newest for all)."""
    classes = [
        capture(day(1) - timedelta(hours=1), 1.0),
        capture(day(10) - timedelta(hours=1), 1.6),
    ]
    out = fatigue(RECORDS, classes)
    assert out.status == FatigueStatus.OK and out.records == 10
    assert out.consumed_fraction == pytest.approx(13.096 * d0, rel=1e-12)
    assert [h.f_w for h in out.history] == [1.0] * 9 + [1.6]
    assert out.history[-1].f_w_from == day(10) - timedelta(hours=1)  # the capture it came from
    assert out.history[0].f_w_from == day(1) - timedelta(hours=1)
    assert sum(h.consumed_fraction for h in out.history) == pytest.approx(out.consumed_fraction)
    assert out.f_w_now == 1.6
    assert out.L_h == pytest.approx(125e6 / 1.3096 / 60_000.0, rel=1e-9)
    assert "from 10 duty records" in out.basis


def test_a_later_class_does_not_rewrite_the_past() -> None:
    classes = [capture(day(0), 1.0), capture(day(10) - timedelta(hours=1), 1.6)]
    first = fatigue(RECORDS, classes)
    worse = fatigue(RECORDS, [*classes, capture(day(11), 2.5, a=9.0)])  # after every record
    assert worse.consumed_fraction == first.consumed_fraction
    assert worse.f_w_now == 2.5  # what new duty will be spent at
    # a capture during record 10 (08:00:00-08:01:00) counts for it: its end is what counts
    during = fatigue(RECORDS, [classes[0], capture(day(10) + timedelta(seconds=30), 1.6)])
    assert during.consumed_fraction == pytest.approx(13.096 * d0, rel=1e-12)


def test_records_before_any_class_count_at_1_and_spikes_set_no_class() -> None:
    spike = {**capture(day(0), 2.5), "spike": True}
    out = fatigue(RECORDS[:3], [spike])
    assert out.records_before_first_class == 3 and out.f_w_now == 1.0
    assert out.consumed_fraction == pytest.approx(3 * d0, rel=1e-12)
    assert "3 before the first AE class, at f_w 1.0" in out.basis
    empty = fatigue([], [])
    assert empty.status == FatigueStatus.NO_DUTY and empty.consumed_fraction is None


LINE = [capture(day(10 * k), 1.0, a=1.0 + k) for k in range(4)]  # a = 1, 2, 3, 4: 5x on day 40


def test_rul_counted_from_now_with_the_crossing_ahead() -> None:
    out = forecast(LINE, now=day(35))
    assert out.status == ForecastStatus.AHEAD and not out.overdue
    assert out.rul_h == pytest.approx(5 * 24.0, abs=1e-6)  # day 40 - day 35, not 40 - 30
    assert out.crossing_date is not None and abs(out.crossing_date - day(40)) < timedelta(seconds=1)
    assert out.crossing_date > out.now
    assert out.captures == 4 and "AE trend of 4 captures to the 5x class" in out.basis


def test_a_forecast_crossing_in_the_past_is_overdue() -> None:
    out = forecast(LINE, now=day(49))
    assert out.status == ForecastStatus.OVERDUE and out.overdue
    assert out.rul_h == 0.0 and out.overdue_h == pytest.approx(9 * 24.0, abs=1e-6)
    assert out.crossing_date is not None and out.crossing_date < out.now


def test_too_few_captures_and_no_rise() -> None:
    few = forecast(LINE[:2], now=day(35))
    assert few.status == ForecastStatus.TOO_FEW_CAPTURES and few.rul_h is None
    falling = [capture(day(10 * k), 1.0, a=4.0 - k) for k in range(4)]
    down = forecast(falling, now=day(35))
    assert down.status == ForecastStatus.NO_UPWARD_TREND and down.crossing_date is None
