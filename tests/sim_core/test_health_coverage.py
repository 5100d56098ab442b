"""The stated 95 % interval of the load factor means what it says: a simulation study.

Synthetic AE records with a known true load factor go through the product's path
(baseline mean, capture repeatability, feed correction, Table 6-5 terms, GUM budget) and the
stated interval must cover the truth in >= 90 % of the cases; the budget without the
repeatability and feed-exponent terms (the old u = 0, u_k = 0) must not, so the study can fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.health import (
    FEED_LAW_TABLE_7_3,
    FeedLaw,
    Repeatability,
    load_factor_budget,
    record_repeatability,
)
from sim_core.uncertainty import UncertaintyBudget, mean_with_uncertainty

N_CASES = 400  # binomial s.d. of a 95 % coverage: 1.1 %
N_BASE = 5  # baseline records
N_SAMPLES = 2048  # per record: finite-record RMS noise ~ 1 / sqrt(2 N) = 1.6 %
SIGMA_RECORD = 0.15  # chosen: run-to-run scatter of a record's RMS (ln scale), 15 %
RMS_0 = 0.004  # V, the Table 7-3 baseline at 10000 mm/min


def _cases(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Truth and simulated record RMS values of every case (vectorised)."""
    n = N_CASES
    tab = UncertaintyBudget()
    a_true = np.exp(rng.uniform(math.log(0.5), math.log(8.0), n))
    feed = rng.choice([10000.0, 20000.0, 30000.0], n)
    # the axis's true exponent: the Table 7-3 fit is only known to u_k
    k_true = FEED_LAW_TABLE_7_3.k + FEED_LAW_TABLE_7_3.u_k * rng.standard_normal(n)
    # Table 6-5 terms that differ between baseline and capture (same mounting)
    drift = np.exp(
        tab.temperature * rng.standard_normal(n) + tab.couplant_stability * rng.standard_normal(n)
    )
    n_cap = np.where(np.arange(n) % 2 == 0, 4, 1)  # half the captures hold a single record
    level = np.empty((n, N_BASE + 4))
    level[:, :N_BASE] = RMS_0
    level[:, N_BASE:] = (RMS_0 * a_true * (feed / 10000.0) ** k_true * drift)[:, None]
    level *= np.exp(SIGMA_RECORD * rng.standard_normal(level.shape))
    # the records themselves: band-limited noise is Gaussian; RMS over the samples
    x = rng.standard_normal((n, N_BASE + 4, N_SAMPLES), dtype=np.float32)
    rms = level * np.sqrt(np.mean(np.square(x, dtype=np.float64), axis=-1))
    return {"a_true": a_true, "feed": feed, "n_cap": n_cap, "rms": rms}


def _coverage(c: dict[str, np.ndarray], *, complete: bool) -> float:
    hits = 0
    no_k = FeedLaw(FEED_LAW_TABLE_7_3.k, 0.0, 0.00932, 26052.0, 20)
    for i in range(N_CASES):
        base_rms = c["rms"][i, :N_BASE]
        capture = c["rms"][i, N_BASE : N_BASE + int(c["n_cap"][i])]
        base = mean_with_uncertainty(base_rms)
        if complete:
            rep = record_repeatability(capture, base, N_BASE)
        else:
            rep = Repeatability(0.0, math.inf, 0, "old: u = 0")
        b = load_factor_budget(
            float(capture[0]),
            base,
            repeatability=rep,
            baseline_n=N_BASE,
            feed_m_s=float(c["feed"][i]) / 60e3,
            baseline_feed_m_s=10000.0 / 60e3,
            feed_law=FEED_LAW_TABLE_7_3 if complete else no_k,
        )
        lo, hi = b.interval
        hits += lo <= c["a_true"][i] <= hi
    return hits / N_CASES


@pytest.fixture(scope="module")
def cases() -> dict[str, np.ndarray]:
    return _cases(np.random.default_rng(20260315))


def test_stated_95_percent_interval_covers_the_true_load_factor(cases: dict) -> None:
    coverage = _coverage(cases, complete=True)
    print(f"coverage of the stated 95 % interval: {coverage:.3f}")
    assert 0.90 <= coverage <= 0.99  # neither over-confident nor padded


def test_the_old_budget_is_over_confident_on_the_same_records(cases: dict) -> None:
    coverage = _coverage(cases, complete=False)
    print(f"coverage without repeatability and u_k: {coverage:.3f}")
    assert coverage < 0.80
