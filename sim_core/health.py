"""Health decisions from AE: load factor, Table 8-3 classes, f_w, sensor health (ch. 6, 8).

AE load factor ``a = RMS / RMS_0`` against the baseline RMS ``RMS_0`` of the same axis and
direction (sec. 8.1.4: a steady 10000 mm/min run), optionally feed-normalised with a power
law ``RMS ~ feed^k`` fitted to baseline records; classes and life load factor ``f_w`` from
Table 8-3; the probability of each class given the measurement uncertainty
(:mod:`sim_core.uncertainty`, log scale); and a Bayesian estimate (eq. 6-11/6-12) that the
sensor or its coupling is faulty.

Feed normalisation. The thesis compares every record with the 10000 mm/min baseline, so a
faster feed counts as more load (Table 7-3 master Y+ at 30000 mm/min is 5.5x: high wear):
pass no feeds (or ``feed_exponent=0``) for that raw ratio. To track the *condition* at
another feed, compare with a baseline of the same feed band, or pass both feeds and the
baseline is scaled by ``(feed / feed_0)^k`` first (default ``k`` =
:data:`FEED_EXPONENT_TABLE_7_3`). For the life calculation the condition ratio is the safer
``f_w``: the model's axial force already carries the feed-dependent load, and ``f_w`` in ISO
3408-5 is an operating-condition factor; the raw ratio would count the feed twice.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ._fields import param, positive, require
from .uncertainty import (
    SAME_MOUNTING_TERMS,
    Estimate,
    UncertaintyBudget,
    exceedance_probability,
    log_sigma,
)
from .uncertainty import ratio as _ratio

AEClass = Literal["smooth", "normal", "elevated", "high_wear"]

CLASSES: tuple[AEClass, ...] = ("smooth", "normal", "elevated", "high_wear")
"""Table 8-3 classes in rising order; "elevated" names the band the table leaves open."""

THRESHOLDS: tuple[float, float, float] = (2.0, 3.0, 5.0)
"""Upper limit of smooth (<= 2x), of normal (<= 3x), lower limit of high wear (>= 5x),
times the baseline (Table 8-3)."""

FEED_EXPONENT_TABLE_7_3 = 1.1762
"""Exponent k of RMS ~ feed^k: least squares on ln RMS vs ln feed over all 20 gantry values
of Table 7-3 (slave/master, Y-/Y+, 10000-50000 mm/min; per series 0.98 ... 1.34)."""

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

    ``k`` (1) with its standard error ``u_k`` (1), ``rms_ref`` (V) at ``feed_ref_mm_min``
    (mm/min; the geometric mean feed of the fit, where ``rms_ref`` is best determined), ``n``
    records used.
    """

    k: float = param("1", "feed exponent")
    u_k: float = param("1", "standard error of k")
    rms_ref: float = param("V", "fitted RMS at feed_ref_mm_min (first group)")
    feed_ref_mm_min: float = param("mm/min", "reference feed")
    n: int = param("-", "number of records in the fit")

    def __post_init__(self) -> None:
        require(math.isfinite(self.k), self, "k", "finite")
        require(math.isfinite(self.u_k) and self.u_k >= 0, self, "u_k", ">= 0")
        positive(self, "rms_ref", "feed_ref_mm_min")
        require(self.n >= 3, self, "n", ">= 3")


def fit_feed_law(
    feed_mm_min: ArrayLike, rms: ArrayLike, groups: ArrayLike | None = None
) -> FeedLaw:
    """Least-squares power law ``ln RMS = ln c_g + k ln feed`` over baseline records.

    Parameters
    ----------
    feed_mm_min
        Feed of each record, mm/min (> 0, at least two distinct values).
    rms
        AE RMS of each record, V (> 0).
    groups
        Optional label per record (e.g. axis and direction): one intercept per group, one
        common exponent ``k``. ``rms_ref`` is reported for the first group.
    """
    f = np.asarray(feed_mm_min, dtype=float).ravel()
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
    return FeedLaw(float(coef[-1]), math.sqrt(cov[-1, -1]), float(np.exp(coef[0])), f_ref, f.size)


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
    feed_mm_min: float | None = None,
    baseline_feed_mm_min: float | None = None,
    feed_exponent: float = FEED_EXPONENT_TABLE_7_3,
) -> float:
    """AE load factor ``a = RMS / (RMS_0 (feed / feed_0)^k)``, 1 (sec. 8.1.4, Table 8-3).

    Without feeds (or with equal feeds) this is the thesis's raw ratio to the baseline.

    Parameters
    ----------
    rms, baseline_rms
        RMS of the record and of the baseline, V (> 0).
    feed_mm_min, baseline_feed_mm_min
        Feeds of record and baseline, mm/min; both or neither.
    feed_exponent
        ``k`` of ``RMS ~ feed^k`` (:func:`fit_feed_law`), 1.

    Examples
    --------
    Table 7-3, master Y+ at 30000 mm/min against the 10000 mm/min baseline 0.004:

    >>> a = load_factor(0.022, 0.004)
    >>> a, classify(a), f_w_from_load_factor(a)
    (5.5, 'high_wear', 1.6)
    >>> round(load_factor(0.0107, 0.004, feed_mm_min=20000.0, baseline_feed_mm_min=10000.0), 3)
    1.184
    """
    return rms / (baseline_rms * feed_scale(feed_mm_min, baseline_feed_mm_min, feed_exponent))


def feed_scale(feed_mm_min: float | None, baseline_feed_mm_min: float | None, k: float) -> float:
    """Baseline scaling ``(feed / feed_0)^k`` for a record at another feed, 1."""
    if (feed_mm_min is None) != (baseline_feed_mm_min is None):
        raise ValueError("give both feed_mm_min and baseline_feed_mm_min, or neither")
    if feed_mm_min is None or baseline_feed_mm_min is None:
        return 1.0
    if not (feed_mm_min > 0 and baseline_feed_mm_min > 0):
        raise ValueError("feeds must be > 0 mm/min")
    return float((feed_mm_min / baseline_feed_mm_min) ** k)


def load_factor_estimate(
    rms: Estimate,
    baseline: Estimate,
    *,
    feed_mm_min: float | None = None,
    baseline_feed_mm_min: float | None = None,
    feed_law: FeedLaw | None = None,
    budget: UncertaintyBudget | None = None,
    terms: Sequence[str] = SAME_MOUNTING_TERMS,
) -> Estimate:
    """Load factor with its standard uncertainty (GUM first-order, relative terms in RSS).

    ``u_rel(a)^2 = u_rel(RMS)^2 + u_rel(RMS_0)^2 + u_B^2 + (ln(feed/feed_0) u_k)^2``: Type A
    of the record (if it is a mean of repeats) and of the baseline mean (eq. 6-10), the budget
    ``terms`` that do not cancel in the ratio (default: same mounting), and the feed law's
    exponent uncertainty. ``feed_law=None`` uses :data:`FEED_EXPONENT_TABLE_7_3` with
    ``u_k = 0``.
    """
    b = UncertaintyBudget() if budget is None else budget
    k, u_k = (FEED_EXPONENT_TABLE_7_3, 0.0) if feed_law is None else (feed_law.k, feed_law.u_k)
    scale = feed_scale(feed_mm_min, baseline_feed_mm_min, k)
    ln_f = 0.0  # feed_scale has checked: both feeds or neither
    if feed_mm_min is not None and baseline_feed_mm_min is not None:
        ln_f = math.log(feed_mm_min / baseline_feed_mm_min)
    u_feed = abs(ln_f) * u_k
    u_b = math.hypot(b.combined(terms), u_feed)
    return _ratio(rms, Estimate(baseline.value * scale, baseline.u * scale), u_b)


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

    ``a`` (1) and ``u_rel`` (1); ``cls`` the class of the measured value; ``confident_cls``
    the highest class whose lower limit is exceeded with probability >= ``confidence``
    (JCGM 106 decision, else "smooth"); ``p_exceed`` P(true a > 2, 3, 5); ``p_class`` the
    probability of each class in :data:`CLASSES` order; ``f_w`` at ``a`` and ``f_w_low`` /
    ``f_w_high`` at the ends of the central ``confidence`` interval of ``a``.
    """

    a: float
    u_rel: float
    confidence: float
    cls: AEClass
    confident_cls: AEClass
    p_exceed: tuple[float, float, float]
    p_class: tuple[float, float, float, float]
    f_w: float
    f_w_low: float
    f_w_high: float


def assess_load_factor(a: Estimate, confidence: float = 0.95) -> LoadFactorAssessment:
    """Class, class probabilities, confident class and f_w band of a load factor (log scale).

    ``confidence`` (0.5 ... 1) chosen 0.95 by default: an alarm at "5x" then needs a measured
    value about ``5 exp(1.645 sigma_ln)``, 5.7x for the 8.3 % same-mounting budget.
    """
    if not 0.5 <= confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}: must be in [0.5, 1)")
    if not a.value > 0:
        raise ValueError(f"load factor {a.value!r}: must be > 0")
    p2, p3, p5 = (exceedance_probability(a.value, a.u, lim) for lim in THRESHOLDS)
    p_class = (1.0 - p2, p2 - p3, p3 - p5, p5)
    confident: AEClass = "smooth"
    for cls, p in zip(CLASSES[1:], (p2, p3, p5), strict=True):
        if p >= confidence:
            confident = cls
    half = float(stats.norm.ppf(0.5 + confidence / 2.0)) * log_sigma(a.u_rel)
    return LoadFactorAssessment(
        a=a.value,
        u_rel=a.u_rel,
        confidence=confidence,
        cls=classify(a.value),
        confident_cls=confident,
        p_exceed=(p2, p3, p5),
        p_class=p_class,
        f_w=f_w_from_load_factor(a.value),
        f_w_low=f_w_from_load_factor(a.value * math.exp(-half)),
        f_w_high=f_w_from_load_factor(a.value * math.exp(half)),
    )


# -- sensor health: eq. 6-11 / 6-12 -------------------------------------------------------


@dataclass(frozen=True)
class PLBCheck:
    """One pencil-lead-break (Hsu-Nielsen) check on the nut housing (SPEC sec. 4).

    ``amplitude`` peak amplitude of the burst, V; ``duration`` burst duration, s.
    """

    amplitude: float = param("V", "peak amplitude of the burst")
    duration: float = param("s", "burst duration over the hit threshold")

    def __post_init__(self) -> None:
        positive(self, "amplitude", "duration")


@dataclass(frozen=True)
class SensorHealthConfig:
    """Priors and likelihood models of the sensor-health estimate (all chosen, see fields).

    Two states, sound (S) and faulty sensor or coupling (F); observations are conditionally
    independent given the state (a two-state dynamic Bayesian network, the thesis's Fig. 6-14
    reduced to its observation nodes). PLB amplitude and duration enter as log ratios to the
    first check after mounting: normal on the log scale, centred on 0 when sound and on a loss
    when faulty. SNR: lognormal per state. EM spikes: Poisson counts per state.
    """

    prior: float = param("1", "P(F) right after mounting; chosen 0.05 (1 in 20 bad mounts)", 0.05)
    hazard: float = param("1", "P(S -> F) between checks; chosen 0.01 (couplant ageing)", 0.01)
    # sound: Table 6-5 temperature 8.1 % and couplant 1.6 %, plus ~8 % lead-break repeatability
    # (chosen): rss = 0.115 -> 0.12
    sigma_amplitude_ok: float = param("1", "ln-scale spread of A/A_0, sound", 0.12)
    # faulty: chosen -6 dB (half amplitude), wide: a 3 dB drop is the usual re-check trigger
    amplitude_ratio_faulty: float = param("1", "median A/A_0, faulty", 0.5)
    sigma_amplitude_faulty: float = param("1", "ln-scale spread of A/A_0, faulty", 0.5)
    sigma_duration_ok: float = param("1", "ln-scale spread of D/D_0, sound (chosen)", 0.15)
    duration_ratio_faulty: float = param("1", "median D/D_0, faulty (chosen)", 0.6)
    sigma_duration_faulty: float = param("1", "ln-scale spread of D/D_0, faulty", 0.5)
    # SNR (eq. 6-8, RMS ratio): chosen 10 (20 dB) sound vs 2 (6 dB) faulty; the thesis reports
    # envelope peaks well above a ~100 mV noise baseline at 10000-30000 mm/min (sec. 7.3)
    snr_ok: float = param("1", "median SNR, sound", 10.0)
    snr_faulty: float = param("1", "median SNR, faulty", 2.0)
    sigma_snr: float = param("1", "ln-scale spread of SNR, both states", 0.5)
    # EM spikes (sec. 6.4.1.5) per second of record: chosen 1/s sound, 20/s with a loose cable
    spike_rate_ok: float = param("1/s", "EM spike rate, sound", 1.0)
    spike_rate_faulty: float = param("1/s", "EM spike rate, faulty", 20.0)
    doubtful: float = param("1", "P(F) above which alarms are flagged doubtful; chosen", 0.2)

    def __post_init__(self) -> None:
        positive(self, *(n for n in self.__dataclass_fields__ if n not in ("prior", "hazard")))
        for name in ("prior", "hazard", "doubtful"):
            v = getattr(self, name)
            require(0.0 <= v < 1.0, self, name, "in [0, 1)")
        require(self.prior > 0.0, self, "prior", "> 0")


def _log_normal_llr(x: float, mu_f: float, s_f: float, mu_ok: float, s_ok: float) -> float:
    """``ln N(x; mu_f, s_f) - ln N(x; mu_ok, s_ok)`` (log-likelihood ratio, F vs S)."""
    return float(stats.norm.logpdf(x, mu_f, s_f) - stats.norm.logpdf(x, mu_ok, s_ok))


def plb_log_likelihood_ratio(
    check: PLBCheck, reference: PLBCheck, cfg: SensorHealthConfig | None = None
) -> float:
    """``ln [P(check | F) / P(check | S)]`` from amplitude and duration vs the reference, 1."""
    c = SensorHealthConfig() if cfg is None else cfg
    la = math.log(check.amplitude / reference.amplitude)
    ld = math.log(check.duration / reference.duration)
    return _log_normal_llr(
        la, math.log(c.amplitude_ratio_faulty), c.sigma_amplitude_faulty, 0.0, c.sigma_amplitude_ok
    ) + _log_normal_llr(
        ld, math.log(c.duration_ratio_faulty), c.sigma_duration_faulty, 0.0, c.sigma_duration_ok
    )


def snr_log_likelihood_ratio(snr: float, cfg: SensorHealthConfig | None = None) -> float:
    """Log-likelihood ratio F vs S of a record's SNR (RMS ratio, eq. 6-8, > 0), 1."""
    c = SensorHealthConfig() if cfg is None else cfg
    if not snr > 0:
        raise ValueError(f"snr = {snr!r}: must be > 0 (an RMS ratio, not dB)")
    x = math.log(snr)
    return _log_normal_llr(x, math.log(c.snr_faulty), c.sigma_snr, math.log(c.snr_ok), c.sigma_snr)


def spike_log_likelihood_ratio(
    n_spikes: int, duration_s: float, cfg: SensorHealthConfig | None = None
) -> float:
    """Poisson log-likelihood ratio F vs S of ``n_spikes`` EM spikes in ``duration_s`` s, 1.

    ``n ln(lambda_F / lambda_S) - (lambda_F - lambda_S) T``.
    """
    c = SensorHealthConfig() if cfg is None else cfg
    if n_spikes < 0 or not duration_s > 0:
        raise ValueError("need n_spikes >= 0 and duration_s > 0")
    lf, lo = c.spike_rate_faulty, c.spike_rate_ok
    return n_spikes * math.log(lf / lo) - (lf - lo) * duration_s


def bayes_update(p: float, llr: float) -> float:
    """Posterior ``P(F | B)`` from prior ``p`` and ``ln [P(B|F)/P(B|S)]`` (eq. 6-11, 6-12).

    Eq. 6-12 with the two states as the whole parameter space: the integral in the
    denominator is the sum ``P(B|F) p + P(B|S) (1 - p)``; computed in log-odds for range.
    """
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p = {p!r}: must be in [0, 1]")
    if p in (0.0, 1.0):
        return p
    z = math.log(p / (1.0 - p)) + llr
    return float(1.0 / (1.0 + math.exp(-z))) if z > -700 else 0.0


@dataclass(frozen=True)
class SensorHealth:
    """``p_faulty`` P(sensor or coupling faulty), ``doubtful`` (p above the threshold),
    ``history`` P(F) after each PLB check (the first is the reference: the prior), and the
    log-likelihood ratios used (``llr_checks`` per later check, ``llr_snr``, ``llr_spikes``)."""

    p_faulty: float
    doubtful: bool
    history: tuple[float, ...]
    llr_checks: tuple[float, ...]
    llr_snr: float
    llr_spikes: float


def sensor_health(
    checks: Sequence[PLBCheck],
    *,
    snr: float | None = None,
    spikes: tuple[int, float] | None = None,
    cfg: SensorHealthConfig | None = None,
) -> SensorHealth:
    """P(sensor or coupling faulty) from the PLB history of one mounting, SNR and spikes.

    Forward filter of the two-state network: the first check after mounting is the reference
    (P = ``prior``); before each later check the state may turn faulty with ``hazard``
    (``p <- p + (1 - p) hazard``), then eq. 6-11 updates with the check's likelihood ratio.
    The current record's ``snr`` (RMS ratio) and ``spikes`` = (count, record duration s) are
    applied last.
    """
    c = SensorHealthConfig() if cfg is None else cfg
    if not checks:
        raise ValueError("need at least the reference PLB check of this mounting")
    ref, p = checks[0], c.prior
    history, llrs = [p], []
    for check in checks[1:]:
        llr = plb_log_likelihood_ratio(check, ref, c)
        p = bayes_update(p + (1.0 - p) * c.hazard, llr)
        history.append(p)
        llrs.append(llr)
    l_snr = 0.0 if snr is None else snr_log_likelihood_ratio(snr, c)
    l_spk = 0.0 if spikes is None else spike_log_likelihood_ratio(spikes[0], spikes[1], c)
    p = bayes_update(p, l_snr + l_spk)
    return SensorHealth(p, p > c.doubtful, tuple(history), tuple(llrs), l_snr, l_spk)
