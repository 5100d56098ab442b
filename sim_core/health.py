"""Health decisions from AE: load factor with its uncertainty budget, Table 8-3 classes, f_w,
the "normal work" rule (ch. 6, 8).

AE load factor ``a = RMS / RMS_0`` against the baseline RMS ``RMS_0`` of the same axis and
direction (sec. 8.1.4: a steady 10000 mm/min run), optionally feed-normalised with a power
law ``RMS ~ feed^k`` fitted to baseline records; classes and life load factor ``f_w`` from
Table 8-3; the probability of each class given the measurement uncertainty
(:mod:`sim_core.uncertainty`, log scale). The Bayesian sensor-health estimate (eq. 6-11/6-12)
lives in :mod:`sim_core.sensor_health` (re-exported here for existing imports).

Feed normalisation. The thesis compares every record with the 10000 mm/min baseline, so a
faster feed counts as more load (Table 7-3 master Y+ at 30000 mm/min is 5.5x: high wear):
pass no feeds (or ``feed_exponent=0``) for that raw ratio. To track the *condition* at
another feed, compare with a baseline of the same feed band, or pass both feeds and the
baseline is scaled by ``(feed / feed_0)^k`` first (default ``k`` =
:data:`FEED_EXPONENT_TABLE_7_3`). For the life calculation the condition ratio is the safer
``f_w``: the model's axial force already carries the feed-dependent load, and ``f_w`` in ISO
3408-5 is an operating-condition factor; the raw ratio would count the feed twice.

Uncertainty budget (:func:`load_factor_budget`). Model
``a = RMS / (RMS_0 (feed/feed_0)^k) * prod K_j`` with the Table 6-5 influence factors
``K_j = 1``. Inputs: the record's repeatability (Type A, :func:`record_repeatability`), the
baseline mean (``s / sqrt(n)``, eq. 6-10), the feed exponent (``u_k`` of the Table 7-3 fit,
:data:`FEED_LAW_TABLE_7_3`; sensitivity ``-a ln(feed/feed_0)``) and every Table 6-5 row
(sensitivity ``a`` when the term differs between record and baseline, 0 when it is common to
both and cancels). Combined by the GUM law of propagation (eq. 10), the coverage factor from
the Welch-Satterthwaite degrees of freedom (GUM G.4); the 95 % interval is on the log scale.
``tests/sim_core/test_health_coverage.py`` checks by simulation that it covers the truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from enum import StrEnum
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ._fields import param, positive, require
from .sensor_health import (  # re-exported: they lived here before the issue 16 split
    PLBCheck as PLBCheck,
)
from .sensor_health import SensorHealth as SensorHealth
from .sensor_health import SensorHealthConfig as SensorHealthConfig
from .sensor_health import bayes_update as bayes_update
from .sensor_health import plb_log_likelihood_ratio as plb_log_likelihood_ratio
from .sensor_health import sensor_health as sensor_health
from .sensor_health import snr_log_likelihood_ratio as snr_log_likelihood_ratio
from .sensor_health import spike_log_likelihood_ratio as spike_log_likelihood_ratio
from .uncertainty import (
    SAME_MOUNTING_TERMS,
    Contribution,
    Estimate,
    UncertaintyBudget,
    combine,
    coverage_factor,
    effective_dof,
    exceedance_probability,
    log_sigma,
)

AEClass = Literal["smooth", "normal", "elevated", "high_wear"]

CLASSES: tuple[AEClass, ...] = ("smooth", "normal", "elevated", "high_wear")
"""Table 8-3 classes in rising order; "elevated" names the band the table leaves open."""

THRESHOLDS: tuple[float, float, float] = (2.0, 3.0, 5.0)
"""Upper limit of smooth (<= 2x), of normal (<= 3x), lower limit of high wear (>= 5x),
times the baseline (Table 8-3)."""

FEED_EXPONENT_TABLE_7_3 = 1.1762
"""Exponent k of RMS ~ feed^k: least squares on ln RMS vs ln feed over all 20 gantry values
of Table 7-3 (slave/master, Y-/Y+, 10000-50000 mm/min; per series 0.98 ... 1.34)."""

U_FEED_EXPONENT_TABLE_7_3 = 0.0581
"""Standard error of that k, 1: the same fit with one intercept per series and a common k
(20 values, 4 intercepts + k: 15 degrees of freedom); the residuals include Table 7-3's
rounding to 3 decimals. One common intercept would give 0.0905 (18 dof), but the four series
differ in level, so the per-series fit is the right model."""

NORMAL_WORK_FEED_M_S = 30000.0 / 60e3
"""Highest feed of "normal work", m/s (30000 mm/min). Sec. 8.1.4, beside Table 8-3: "Normal working
conditions occurs when federate is not higher than 30000 (mm/min) and load factor of AE is
not higher twice the baseline"; sec. 7.3 calls 40000-50000 mm/min "not common to use in
normal working operations"."""

NORMAL_WORK_LOAD_FACTOR = 2.0
"""Highest AE load factor of "normal work" (the same sentence of sec. 8.1.4; Table 8-3's
smooth limit, :data:`THRESHOLDS` [0])."""

# (a, f_w) knots of the piecewise-linear f_w(a). Table 8-3: smooth 1.0-1.2 up to 2x, normal
# 1.2-1.5 up to 3x, high wear 1.5-2.5 from 5x (sec. 8.1.4: "five times ... load factor ...
# will be 1.5"). Both ends of the elevated band 3x-5x sit at 1.5, so it maps to 1.5 flat.
# Chosen: a = 1 (the baseline) -> 1.0; high wear reaches 2.5 at 10x (twice its threshold);
# f_w is held at 1.0 below 1x and 2.5 above 10x.
F_W_KNOTS: tuple[tuple[float, float], ...] = (
    (1.0, 1.0),
    (2.0, 1.2),
    (3.0, 1.5),
    (5.0, 1.5),
    (10.0, 2.5),
)


@dataclass(frozen=True)
class FeedLaw:
    """Fitted feed dependence ``RMS = RMS_ref (feed / feed_ref)^k``.

    ``k`` (1) with its standard error ``u_k`` (1) and the fit's degrees of freedom ``dof``,
    ``rms_ref`` (V) at ``feed_ref_m_s`` (m/s; the geometric mean feed of the fit, where
    ``rms_ref`` is best determined), ``n`` records used, ``source`` for the budget.
    """

    k: float = param("1", "feed exponent")
    u_k: float = param("1", "standard error of k")
    rms_ref: float = param("V", "fitted RMS at feed_ref_m_s (first group)")
    feed_ref_m_s: float = param("m/s", "reference feed")
    n: int = param("-", "number of records in the fit")
    dof: float = param("1", "degrees of freedom of u_k (records - intercepts - 1)", math.inf)
    source: str = param("-", "where the law comes from", "fit_feed_law")

    def __post_init__(self) -> None:
        require(math.isfinite(self.k), self, "k", "finite")
        require(math.isfinite(self.u_k) and self.u_k >= 0, self, "u_k", ">= 0")
        positive(self, "rms_ref", "feed_ref_m_s")
        require(self.n >= 3, self, "n", ">= 3")
        require(self.dof > 0, self, "dof", "> 0")


FEED_LAW_TABLE_7_3 = FeedLaw(
    k=FEED_EXPONENT_TABLE_7_3,
    u_k=U_FEED_EXPONENT_TABLE_7_3,
    rms_ref=0.00932,  # slave Y- (first series) at the fit's geometric-mean feed
    feed_ref_m_s=26052.0 / 60e3,  # geometric mean of 10000 ... 50000 mm/min
    n=20,
    dof=15,
    source="Table 7-3 fit: ln RMS on ln feed, one intercept per series, 20 values, 15 dof",
)
"""The feed law of Table 7-3 (``fit_feed_law`` on its 20 RMS values, one group per series)."""


def fit_feed_law(feed_m_s: ArrayLike, rms: ArrayLike, groups: ArrayLike | None = None) -> FeedLaw:
    """Least-squares power law ``ln RMS = ln c_g + k ln feed`` over baseline records.

    Parameters
    ----------
    feed_m_s
        Feed of each record, m/s (> 0, at least two distinct values).
    rms
        AE RMS of each record, V (> 0).
    groups
        Optional label per record (e.g. axis and direction): one intercept per group, one
        common exponent ``k``. ``rms_ref`` is reported for the first group.
    """
    f = np.asarray(feed_m_s, dtype=float).ravel()
    y = np.asarray(rms, dtype=float).ravel()
    if f.shape != y.shape or f.size < 3:
        raise ValueError("need >= 3 (feed, rms) pairs of equal length")
    if np.any(~np.isfinite(f) | (f <= 0)) or np.any(~np.isfinite(y) | (y <= 0)):
        raise ValueError("feeds and RMS values must be finite and > 0")
    g = np.zeros(f.size, dtype=int) if groups is None else _codes(groups, f.size)
    n_g = int(g.max()) + 1
    x = np.log(f)
    f_ref = float(np.exp(x.mean()))
    A = np.zeros((f.size, n_g + 1))
    A[np.arange(f.size), g] = 1.0
    A[:, -1] = x - math.log(f_ref)
    dof = f.size - n_g - 1
    if dof < 1 or np.ptp(x) == 0:
        raise ValueError("need distinct feeds and more records than groups + 1")
    coef, *_ = np.linalg.lstsq(A, np.log(y), rcond=None)
    resid = np.log(y) - A @ coef
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    k, u_k = float(coef[-1]), math.sqrt(cov[-1, -1])
    return FeedLaw(k, u_k, float(np.exp(coef[0])), f_ref, f.size, dof=dof)


def _codes(groups: ArrayLike, n: int) -> np.ndarray:
    """Integer code per label, numbered in order of first appearance (first record -> 0)."""
    labels = np.asarray(groups).ravel()
    if labels.size != n:
        raise ValueError(f"groups has {labels.size} labels for {n} records")
    _, first, codes = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=int)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[codes.ravel()]


def load_factor(
    rms: float,
    baseline_rms: float,
    *,
    feed_m_s: float | None = None,
    baseline_feed_m_s: float | None = None,
    feed_exponent: float = FEED_EXPONENT_TABLE_7_3,
) -> float:
    """AE load factor ``a = RMS / (RMS_0 (feed / feed_0)^k)``, 1 (sec. 8.1.4, Table 8-3).

    Without feeds (or with equal feeds) this is the thesis's raw ratio to the baseline.

    Parameters
    ----------
    rms, baseline_rms
        RMS of the record and of the baseline, V (> 0).
    feed_m_s, baseline_feed_m_s
        Feeds of record and baseline, m/s; both or neither.
    feed_exponent
        ``k`` of ``RMS ~ feed^k`` (:func:`fit_feed_law`), 1.

    Examples
    --------
    Table 7-3, master Y+ at 30000 mm/min against the 10000 mm/min baseline 0.004:

    >>> a = load_factor(0.022, 0.004)
    >>> a, classify(a), f_w_from_load_factor(a)
    (5.5, 'high_wear', 1.6)
    >>> round(load_factor(0.0107, 0.004, feed_m_s=20000 / 60e3, baseline_feed_m_s=10000 / 60e3), 3)
    1.184
    """
    return rms / (baseline_rms * feed_scale(feed_m_s, baseline_feed_m_s, feed_exponent))


def feed_scale(feed_m_s: float | None, baseline_feed_m_s: float | None, k: float) -> float:
    """Baseline scaling ``(feed / feed_0)^k`` for a record at another feed, 1."""
    if (feed_m_s is None) != (baseline_feed_m_s is None):
        raise ValueError("give both feed_m_s and baseline_feed_m_s, or neither")
    if feed_m_s is None or baseline_feed_m_s is None:
        return 1.0
    if not (feed_m_s > 0 and baseline_feed_m_s > 0):
        raise ValueError("feeds must be > 0 m/s")
    return float((feed_m_s / baseline_feed_m_s) ** k)


@dataclass(frozen=True)
class Repeatability:
    """Relative standard uncertainty of one record's RMS from repeated records (Type A).

    ``u_rel`` (1) is the spread ``s / mean`` of single records (GUM 4.2.2: the experimental
    standard deviation of one observation, not of a mean), ``dof`` (1) its degrees of freedom
    ``n - 1``, ``n`` the records it was taken from, ``source`` a sentence for the budget.
    """

    u_rel: float = param("1", "relative standard uncertainty of one record's RMS")
    dof: float = param("1", "degrees of freedom (n - 1; inf when taken as known)")
    n: int = param("-", "records the spread comes from (0: given)")
    source: str = param("-", "where the spread comes from")

    def __post_init__(self) -> None:
        require(math.isfinite(self.u_rel) and self.u_rel >= 0, self, "u_rel", ">= 0")
        require(self.dof > 0, self, "dof", "> 0")


def record_repeatability(
    capture_rms: ArrayLike, baseline: Estimate | None = None, baseline_n: int = 0
) -> Repeatability:
    """Repeatability of a record's RMS: the spread of its capture's records, else the baseline's.

    Chosen: a capture holds records of one axis, direction and feed taken minutes apart (the
    thesis repeats every run at least twice, sec. 7.3), so the relative spread of their RMS
    (``ddof=1``) is the repeatability of a single record under these conditions, from the
    record's own data, including the variation along the screw (peaks at 80, 200, 800 mm,
    Fig. 7-3) and from run to run. The 10 ms windows of one 131 ms record are not used: they
    see ~20 mm of travel and none of the run-to-run variation, so their spread understates it.
    A capture of one record has no spread of its own; then the baseline's records give it as
    a pooled estimate of the same axis and sensor (GUM 4.2.4): ``s_0 / mean_0 =
    u_rel(RMS_0) sqrt(n_0)``.

    Parameters
    ----------
    capture_rms
        RMS of the usable records of the capture (spikes left out), V.
    baseline
        Baseline mean with its ``s / sqrt(n)`` (eq. 6-10), V; used for a one-record capture.
    baseline_n
        Number of baseline records (>= 2 for the fallback).
    """
    x = np.asarray(capture_rms, dtype=float).ravel()
    x = x[np.isfinite(x) & (x > 0)]
    if x.size >= 2:
        return Repeatability(
            float(x.std(ddof=1) / x.mean()),
            x.size - 1.0,
            int(x.size),
            f"spread of the capture's {x.size} records (Type A, one record)",
        )
    if baseline is not None and baseline_n >= 2 and baseline.value > 0:
        return Repeatability(
            baseline.u_rel * math.sqrt(baseline_n),
            baseline_n - 1.0,
            baseline_n,
            f"one-record capture: spread of the {baseline_n} baseline records (GUM 4.2.4)",
        )
    raise ValueError("no repeatability: need >= 2 capture records or >= 2 baseline records")


@dataclass(frozen=True)
class LoadFactorBudget:
    """The load factor with its GUM budget.

    ``estimate`` ``a`` (1) with ``u_c(a)``; ``rows`` every input (:class:`Contribution`:
    value, ``u``, sensitivity ``c_i = da/dx_i``, contribution ``|c_i| u``, dof, source);
    ``dof`` Welch-Satterthwaite ``nu_eff``; ``coverage_factor`` ``k`` for ``confidence``;
    ``interval`` ``a exp(-+ k sigma_ln)`` (1), the central ``confidence`` interval.
    """

    estimate: Estimate
    rows: tuple[Contribution, ...]
    dof: float
    confidence: float
    coverage_factor: float
    interval: tuple[float, float]


def load_factor_budget(
    rms: float,
    baseline: Estimate,
    *,
    repeatability: Repeatability,
    baseline_n: int | None = None,
    feed_m_s: float | None = None,
    baseline_feed_m_s: float | None = None,
    feed_law: FeedLaw = FEED_LAW_TABLE_7_3,
    budget: UncertaintyBudget | None = None,
    terms: Sequence[str] = SAME_MOUNTING_TERMS,
    confidence: float = 0.95,
) -> LoadFactorBudget:
    """Load factor of one record with its complete uncertainty budget (see module docstring).

    Parameters
    ----------
    rms
        RMS of the record, V (> 0).
    baseline
        Baseline mean RMS with ``s / sqrt(n)`` (eq. 6-10), V.
    repeatability
        Of one record's RMS (:func:`record_repeatability`).
    baseline_n
        Records in the baseline (its dof is ``n - 1``); ``None``: taken as exact.
    feed_m_s, baseline_feed_m_s
        Feeds of record and baseline, m/s; both or neither.
    feed_law
        ``k`` and ``u_k`` (default Table 7-3).
    budget
        Table 6-5 terms (default :class:`~sim_core.uncertainty.UncertaintyBudget`).
    terms
        The Table 6-5 terms that differ between record and baseline (default: same mounting,
        temperature and couplant); the others are listed with sensitivity 0.
    confidence
        Probability of the stated interval, 0.95 by default.

    Examples
    --------
    Master Y+ at 30000 mm/min against the 10000 mm/min baseline (Table 7-3), 10 % record
    spread from 4 records, a baseline of 5 records with 4 % ``s / sqrt(n)``:

    >>> b = load_factor_budget(0.022, Estimate(0.004, 0.00016), baseline_n=5,
    ...     repeatability=Repeatability(0.10, 3.0, 4, "capture"),
    ...     feed_m_s=30000 / 60e3, baseline_feed_m_s=10000 / 60e3)
    >>> round(b.estimate.value, 3), round(b.estimate.u_rel, 3), round(b.dof, 1)
    (1.511, 0.15, 14.4)
    """
    b = UncertaintyBudget() if budget is None else budget
    unknown = sorted(set(terms) - set(b.components()))
    if unknown:
        raise ValueError(f"unknown budget terms {unknown}; terms are {sorted(b.components())}")
    if not (rms > 0 and baseline.value > 0):
        raise ValueError(f"RMS {rms!r} and baseline {baseline.value!r} V must be > 0")
    k = feed_law.k
    scale = feed_scale(feed_m_s, baseline_feed_m_s, k)
    ln_f = 0.0  # feed_scale has checked: both feeds or neither
    if feed_m_s is not None and baseline_feed_m_s is not None:
        ln_f = math.log(feed_m_s / baseline_feed_m_s)
    a = rms / (baseline.value * scale)
    n0 = baseline_n
    rows = [
        Contribution(
            "record RMS (repeatability)", "RMS", rms, repeatability.u_rel * rms, "V", a / rms,
            repeatability.dof, "A", repeatability.source,
        ),
        Contribution(
            "baseline RMS (mean)", "RMS_0", baseline.value, baseline.u, "V", -a / baseline.value,
            math.inf if n0 is None else n0 - 1.0, "A",
            "s / sqrt(n) of the baseline records (eq. 6-10)"
            + ("" if n0 is None else f", n = {n0}"),
        ),
        Contribution(
            "feed exponent", "k", k, feed_law.u_k, "1", -a * ln_f, feed_law.dof, "A",
            feed_law.source + ("" if ln_f else "; same feed: no correction, sensitivity 0"),
        ),
    ]  # fmt: skip
    for f in fields(b):
        differs = f.name in terms
        rows.append(
            Contribution(
                f.metadata["doc"], f"K_{f.name}", 1.0, getattr(b, f.name), "1",
                a if differs else 0.0, math.inf, "B",
                "Keprt and Benes (2009) via Table 6-5"
                + ("" if differs else "; common to record and baseline: cancels in the ratio"),
            )
        )  # fmt: skip
    u_c = combine(rows)
    dof = effective_dof(rows, u_c)
    kp = coverage_factor(dof, confidence)
    half = kp * log_sigma(u_c / a)
    return LoadFactorBudget(
        Estimate(a, u_c),
        tuple(rows),
        dof,
        confidence,
        kp,
        (a * math.exp(-half), a * math.exp(half)),
    )


def load_factor_estimate(
    rms: Estimate,
    baseline: Estimate,
    *,
    feed_m_s: float | None = None,
    baseline_feed_m_s: float | None = None,
    feed_law: FeedLaw | None = None,
    budget: UncertaintyBudget | None = None,
    terms: Sequence[str] = SAME_MOUNTING_TERMS,
) -> Estimate:
    """Load factor with its standard uncertainty (GUM first-order, relative terms in RSS).

    ``u_rel(a)^2 = u_rel(RMS)^2 + u_rel(RMS_0)^2 + u_B^2 + (ln(feed/feed_0) u_k)^2``: the
    record's ``u`` as given, the baseline mean (eq. 6-10), the budget ``terms`` that do not
    cancel in the ratio (default: same mounting), and the feed law's exponent uncertainty
    (``feed_law=None``: :data:`FEED_LAW_TABLE_7_3`, ``u_k`` = 0.058). The budget with degrees
    of freedom and sources is :func:`load_factor_budget`.
    """
    rep = Repeatability(rms.u_rel, math.inf, 0, "given")
    return load_factor_budget(
        rms.value,
        baseline,
        repeatability=rep,
        feed_m_s=feed_m_s,
        baseline_feed_m_s=baseline_feed_m_s,
        feed_law=FEED_LAW_TABLE_7_3 if feed_law is None else feed_law,
        budget=budget,
        terms=terms,
    ).estimate


def classify(a: float) -> AEClass:
    """Table 8-3 class of a load factor: smooth <= 2, normal <= 3, elevated < 5, else high wear."""
    if not math.isfinite(a) or a < 0:
        raise ValueError(f"load factor {a!r}: must be finite and >= 0")
    if a <= THRESHOLDS[0]:
        return "smooth"
    if a <= THRESHOLDS[1]:
        return "normal"
    return "elevated" if a < THRESHOLDS[2] else "high_wear"


def f_w_from_load_factor(a: float) -> float:
    """Life load factor ``f_w`` for an AE load factor (Table 8-3, knots :data:`F_W_KNOTS`), 1.

    Piecewise linear between the knots, so ``f_w`` is continuous and non-decreasing in ``a``:
    smooth 1.0-1.2, normal 1.2-1.5, elevated 1.5, high wear 1.5-2.5 (2.5 from 10x up).
    """
    if not math.isfinite(a) or a < 0:
        raise ValueError(f"load factor {a!r}: must be finite and >= 0")
    xs, ys = zip(*F_W_KNOTS, strict=True)
    return float(np.interp(a, xs, ys))


@dataclass(frozen=True)
class LoadFactorAssessment:
    """A load factor judged against Table 8-3 with its uncertainty.

    ``a`` (1) and ``u_rel`` (1) with ``dof`` (Student's t, inf: normal); ``cls`` the class
    of the measured value; ``confident_cls`` the highest class whose lower limit is exceeded
    with probability >= ``confidence`` (JCGM 106 decision, else "smooth"); ``p_exceed``
    P(true a > 2, 3, 5); ``p_class`` the probability of each class in :data:`CLASSES` order;
    ``f_w`` at ``a`` and ``f_w_low`` / ``f_w_high`` at the ends of the central
    ``confidence`` interval of ``a``.
    """

    a: float
    u_rel: float
    dof: float
    confidence: float
    cls: AEClass
    confident_cls: AEClass
    p_exceed: tuple[float, float, float]
    p_class: tuple[float, float, float, float]
    f_w: float
    f_w_low: float
    f_w_high: float


def assess_load_factor(
    a: Estimate, confidence: float = 0.95, *, dof: float = math.inf
) -> LoadFactorAssessment:
    """Class, class probabilities, confident class and f_w band of a load factor (log scale).

    ``confidence`` (0.5 ... 1) chosen 0.95 by default: an alarm at "5x" then needs a measured
    value about ``5 exp(1.645 sigma_ln)``, 5.7x for the 8.3 % same-mounting budget. ``dof``
    (:attr:`LoadFactorBudget.dof`) widens the tails when ``u`` rests on few repeats.
    """
    if not 0.5 <= confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}: must be in [0.5, 1)")
    if not a.value > 0:
        raise ValueError(f"load factor {a.value!r}: must be > 0")
    p2, p3, p5 = (exceedance_probability(a.value, a.u, lim, dof=dof) for lim in THRESHOLDS)
    p_class = (1.0 - p2, p2 - p3, p3 - p5, p5)
    confident: AEClass = "smooth"
    for cls, p in zip(CLASSES[1:], (p2, p3, p5), strict=True):
        if p >= confidence:
            confident = cls
    half = coverage_factor(dof, confidence) * log_sigma(a.u_rel)
    return LoadFactorAssessment(
        a=a.value,
        u_rel=a.u_rel,
        dof=dof,
        confidence=confidence,
        cls=classify(a.value),
        confident_cls=confident,
        p_exceed=(p2, p3, p5),
        p_class=p_class,
        f_w=f_w_from_load_factor(a.value),
        f_w_low=f_w_from_load_factor(a.value * math.exp(-half)),
        f_w_high=f_w_from_load_factor(a.value * math.exp(half)),
    )


class WorkState(StrEnum):
    """Outcome of the thesis's "normal work" rule for one record."""

    NORMAL = "normal"
    FLAGGED = "flagged"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class NormalWork:
    """The "normal work" rule applied to one record (sec. 8.1.4).

    ``state``; ``feed_ok`` / ``ae_ok`` each criterion (``None``: not known); ``reasons``
    one sentence per criterion that failed or could not be judged.
    """

    state: WorkState
    feed_ok: bool | None
    ae_ok: bool | None
    reasons: tuple[str, ...]


def normal_work(
    feed_m_s: float | None,
    a: float | None,
    *,
    feed_limit_m_s: float = NORMAL_WORK_FEED_M_S,
    load_factor_limit: float = NORMAL_WORK_LOAD_FACTOR,
) -> NormalWork:
    """Normal work: feed <= 30000 mm/min and AE <= 2x baseline (sec. 8.1.4); else flagged.

    ``a`` is the load factor the class is judged on (feed-normalised when record and
    baseline feeds differ). Chosen over the raw ratio to a 10000 mm/min baseline: the feed
    criterion already bounds the feed, and the raw ratio would flag every healthy Table 7-3
    record at 30000 mm/min (2.75x ... 5.5x) so the feed limit would never bind. A failed
    criterion flags the record; an unknown one (no feed, no baseline) leaves it ``unknown``.

    >>> normal_work(30000 / 60e3, 1.8).state, normal_work(40000 / 60e3, 1.1).reasons
    (<WorkState.NORMAL: 'normal'>, ('feed 40000 mm/min above 30000 mm/min',))
    """
    reasons = []
    feed_ok = None if feed_m_s is None else bool(feed_m_s <= feed_limit_m_s)
    ae_ok = None if a is None else bool(a <= load_factor_limit)
    if feed_m_s is None:
        reasons.append("feed unknown")
    elif not feed_ok:
        reasons.append(  # in mm/min, the unit of the CNC program and of sec. 8.1.4
            f"feed {feed_m_s * 60e3:.0f} mm/min above {feed_limit_m_s * 60e3:.0f} mm/min"
        )
    if ae_ok is None:
        reasons.append("no load factor (no baseline)")
    elif not ae_ok:
        reasons.append(f"AE {a:.2f}x baseline above {load_factor_limit:g}x")
    if feed_ok is False or ae_ok is False:
        state = WorkState.FLAGGED
    else:
        state = WorkState.NORMAL if feed_ok and ae_ok else WorkState.UNKNOWN
    return NormalWork(state, feed_ok, ae_ok, tuple(reasons))
