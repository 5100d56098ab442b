"""The load factor's GUM budget, the record repeatability and the "normal work" rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from sim_core import health
from sim_core.health import (
    FEED_LAW_TABLE_7_3,
    NORMAL_WORK_FEED_M_S,
    Repeatability,
    WorkState,
    assess_load_factor,
    fit_feed_law,
    load_factor,
    load_factor_budget,
    load_factor_estimate,
    normal_work,
    record_repeatability,
)
from sim_core.sensor_health import PLBCheck, sensor_health
from sim_core.uncertainty import ABSOLUTE_TERMS, Estimate, effective_dof
from tests.sim_core.test_health import FEEDS, TABLE_7_3


def test_table_7_3_feed_law_is_the_fit_of_the_table() -> None:
    f = np.tile(FEEDS, 4)
    rms = np.concatenate([TABLE_7_3[k] for k in TABLE_7_3])
    law = fit_feed_law(f / 60e3, rms, np.repeat(list(TABLE_7_3), 5))
    assert law.k == pytest.approx(FEED_LAW_TABLE_7_3.k, abs=1e-4)
    assert law.u_k == pytest.approx(FEED_LAW_TABLE_7_3.u_k, abs=1e-4)  # 0.058
    assert law.dof == FEED_LAW_TABLE_7_3.dof == 15  # 20 values - 4 intercepts - k
    assert law.rms_ref == pytest.approx(FEED_LAW_TABLE_7_3.rms_ref, rel=1e-3)
    # the default of load_factor_estimate now carries u_k: 3x the feed adds ln(3) 0.058
    rms_e, base = Estimate(0.022, 0.0), Estimate(0.004, 0.0)
    a = load_factor_estimate(rms_e, base, feed_m_s=0.5, baseline_feed_m_s=10000.0 / 60e3)
    u_b = math.hypot(0.081, 0.016)
    assert a.u_rel == pytest.approx(math.hypot(u_b, math.log(3.0) * 0.0581), rel=1e-12)


def test_budget_rows_by_hand() -> None:
    rep = Repeatability(0.10, 3.0, 4, "capture")
    base = Estimate(0.004, 0.004 * 0.04)
    b = load_factor_budget(
        0.022, base, repeatability=rep, baseline_n=5, feed_m_s=0.5,
        baseline_feed_m_s=10000.0 / 60e3,
    )  # fmt: skip
    a = 5.5 / 3.0**FEED_LAW_TABLE_7_3.k
    rows = {r.symbol: r for r in b.rows}
    assert b.estimate.value == pytest.approx(a, rel=1e-12)
    assert rows["RMS"].sensitivity == pytest.approx(a / 0.022)
    assert rows["RMS"].contribution == pytest.approx(a * 0.10)
    assert rows["RMS_0"].sensitivity == pytest.approx(-a / 0.004) and rows["RMS_0"].dof == 4
    assert rows["k"].sensitivity == pytest.approx(-a * math.log(3.0))
    assert rows["k"].u == 0.0581 and "Table 7-3" in rows["k"].source
    # every Table 6-5 row is listed; those common to record and baseline cancel (c = 0)
    t65 = {s.removeprefix("K_"): r for s, r in rows.items() if s.startswith("K_")}
    assert set(t65) == set(ABSOLUTE_TERMS)
    assert {n for n, r in t65.items() if r.sensitivity} == {"temperature", "couplant_stability"}
    assert "cancels" in t65["remounting"].source and t65["temperature"].contribution > 0
    parts = [0.10, 0.04, math.log(3.0) * 0.0581, 0.081, 0.016]
    assert b.estimate.u_rel == pytest.approx(math.sqrt(sum(p * p for p in parts)), rel=1e-12)
    nu = b.estimate.u_rel**4 / (0.10**4 / 3 + 0.04**4 / 4 + parts[2] ** 4 / 15)
    assert b.dof == pytest.approx(nu, rel=1e-12) == effective_dof(b.rows)
    k95 = stats.t.ppf(0.975, nu)
    assert b.coverage_factor == pytest.approx(k95)
    s = math.sqrt(math.log1p(b.estimate.u_rel**2))
    assert b.interval == pytest.approx((a * math.exp(-k95 * s), a * math.exp(k95 * s)))
    # the same feed: the exponent row stays, with sensitivity 0
    same = load_factor_budget(0.008, base, repeatability=rep, baseline_n=5)
    assert next(r for r in same.rows if r.symbol == "k").contribution == 0.0
    with pytest.raises(ValueError, match="unknown budget terms"):
        load_factor_budget(0.008, base, repeatability=rep, terms=("humidity",))


def test_repeatability_from_the_capture_else_the_baseline() -> None:
    capture = [0.010, 0.012, 0.011, 0.0, 0.013]  # a zero (spike/empty) record is left out
    rep = record_repeatability(capture)
    x = np.array([0.010, 0.012, 0.011, 0.013])
    assert rep.u_rel == pytest.approx(x.std(ddof=1) / x.mean()) and rep.dof == 3 and rep.n == 4
    base = Estimate(0.004, 0.0002)  # s / sqrt(6): s_rel = 5 % sqrt(6)
    one = record_repeatability([0.011], base, 6)
    assert one.u_rel == pytest.approx(0.05 * math.sqrt(6)) and one.dof == 5
    assert "baseline" in one.source
    with pytest.raises(ValueError, match="repeatability"):
        record_repeatability([0.011])


def test_few_degrees_of_freedom_make_no_class_more_certain() -> None:
    a = Estimate(6.0, 0.6)
    sure, few = assess_load_factor(a), assess_load_factor(a, dof=3.0)
    assert abs(few.p_exceed[2] - 0.5) < abs(sure.p_exceed[2] - 0.5)
    assert few.f_w_low <= sure.f_w_low and few.f_w_high >= sure.f_w_high and few.dof == 3.0


@pytest.mark.parametrize(
    ("feed", "a", "state"),
    [
        (30000.0, 2.0, WorkState.NORMAL),  # both limits inclusive ("not higher")
        (30001.0, 1.0, WorkState.FLAGGED),
        (10000.0, 2.01, WorkState.FLAGGED),
        (50000.0, None, WorkState.FLAGGED),  # the feed alone already fails
        (None, 1.0, WorkState.UNKNOWN),
        (10000.0, None, WorkState.UNKNOWN),
    ],
)
def test_normal_work_rule(feed: float | None, a: float | None, state: WorkState) -> None:
    got = normal_work(None if feed is None else feed / 60e3, a)  # feed in mm/min
    assert got.state is state
    assert (state is WorkState.NORMAL) == (got.reasons == ())


def test_table_7_3_is_normal_work_up_to_30000_mm_min() -> None:
    """Feed-normalised, every Table 7-3 record is within 2x; the feed limit then flags the
    40000 and 50000 mm/min runs the thesis calls "too excessive" (sec. 7.3)."""
    for rms in TABLE_7_3.values():
        for feed, r in zip(FEEDS, rms, strict=True):
            a = load_factor(r, 0.004, feed_m_s=feed / 60e3, baseline_feed_m_s=10000.0 / 60e3)
            want = WorkState.NORMAL if feed / 60e3 <= NORMAL_WORK_FEED_M_S else WorkState.FLAGGED
            assert normal_work(feed / 60e3, a).state is want


def test_sensor_health_moved_and_still_importable_from_health() -> None:
    # (``sim_core.sensor_health`` the attribute is the function sim_core exports, not the module)
    assert health.sensor_health is sensor_health and health.PLBCheck is PLBCheck
