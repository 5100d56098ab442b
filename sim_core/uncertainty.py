"""Measurement uncertainty of AE readings and conformity decisions (thesis ch. 6, SPEC sec. 5).

GUM (JCGM 100:2008) budget of *relative* standard uncertainties with the thesis Table 6-5
values as defaults, root-sum-square combination (uncorrelated inputs, GUM eq. 10 for a product
model), Type A terms from repeats (eq. 6-10) and the JCGM 106:2012 decision rule: the
probability that the true value exceeds a limit given the measured value and its standard
uncertainty, guard-banded acceptance limits, and "alarm only when that probability reaches the
configured confidence".

Scale of the exceedance probability
-----------------------------------
AE amplitudes and their ratios are positive and the budget is relative (percent of the
value), i.e. the errors are multiplicative. The measurand's PDF is therefore taken lognormal
with median at the measured value and coefficient of variation ``u_rel``: on the log scale
``ln(true) ~ N(ln(measured), sigma_ln^2)`` with ``sigma_ln = sqrt(ln(1 + u_rel^2))``. A normal
on the linear scale would put probability on negative RMS values (about 1 % for the 44 %
all-terms budget) and make "2x" and "0.5x" deviations unequally likely; the log scale keeps a
measured value at the limit at exactly 50 % and is symmetric in ratios (JCGM 106:2012 sec. 7
allows any PDF for the measurand; its examples are normal). ``scale="linear"`` is available
for quantities that may be zero or negative (model residuals) and then ``u`` is absolute.

Budgets and degrees of freedom
------------------------------
:class:`Contribution` is one row of a GUM budget (JCGM 100:2008 H.1 layout: estimate, standard
uncertainty, sensitivity coefficient, contribution, degrees of freedom, source);
:func:`combine` applies the law of propagation (GUM eq. 10), :func:`effective_dof` the
Welch-Satterthwaite formula (GUM eq. G.2b) and :func:`coverage_factor` the Student-t factor
(GUM G.3) that makes a stated 95 % interval hold with few repeats. With ``dof`` the
exceedance probability uses the same t distribution on the chosen scale.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ._fields import non_negative, param, require

Scale = Literal["log", "linear"]

ABSOLUTE_TERMS: tuple[str, ...] = (
    "temperature",
    "couplant_stability",
    "mounting",
    "remounting",
    "sensitivity",
    "placement",
    "wave_path",
    "geometry",
)
"""Every Table 6-5 row: an absolute AE amplitude (the reciprocity-calibration context)."""

SAME_MOUNTING_TERMS: tuple[str, ...] = ("temperature", "couplant_stability")
"""A ratio of two records from one sensor left in place: sensor sensitivity, placement, wave
path and geometry are common to both and cancel (GUM 5.2.2 with r = 1 in a ratio); what
varies from record to record is temperature and the couplant's time stability."""

REMOUNTED_TERMS: tuple[str, ...] = (*SAME_MOUNTING_TERMS, "mounting", "remounting", "placement")
"""A ratio to a baseline taken before the sensor was remounted: coupling and position differ
too. Table 6-5 lists mounting, remounting and placement as separate rows; combining them as
independent is conservative (they may overlap)."""


@dataclass(frozen=True)
class UncertaintyBudget:
    """Relative standard uncertainties of an AE amplitude reading, 1 (0.081 = 8.1 %).

    Defaults: thesis Table 6-5 (Keprt and Benes 2009, reciprocity calibration).
    """

    temperature: float = param("1", "temperature influence (Table 6-5 row 1)", 0.081)
    couplant_stability: float = param("1", "couplant time stability, days (row 2)", 0.016)
    mounting: float = param("1", "mounting method / couplant (row 3)", 0.17)
    remounting: float = param("1", "remounting the sensor (row 4)", 0.31)
    sensitivity: float = param("1", "sensor sensitivity characteristic (row 5)", 0.05)
    placement: float = param("1", "incorrect placing of the sensor (row 6)", 0.217)
    wave_path: float = param("1", "wave travel path (row 7)", 0.10)
    geometry: float = param("1", "system geometry (row 8)", 0.08)

    def __post_init__(self) -> None:
        non_negative(self, *(f.name for f in fields(self)))

    def components(self) -> dict[str, float]:
        """The terms by name, 1."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def combined(self, terms: Iterable[str] = ABSOLUTE_TERMS) -> float:
        """Root-sum-square of the named terms, 1 (GUM eq. 10 for uncorrelated inputs)."""
        c = self.components()
        unknown = sorted(set(terms) - set(c))
        if unknown:
            raise ValueError(f"unknown budget terms {unknown}; terms are {sorted(c)}")
        return rss(*(c[t] for t in terms))


@dataclass(frozen=True)
class Estimate:
    """A measured value with its standard uncertainty.

    ``value`` in the quantity's unit, ``u`` standard uncertainty in the same unit (>= 0).
    """

    value: float = param("unit of the quantity", "measured (best) value")
    u: float = param("unit of the quantity", "standard uncertainty")

    def __post_init__(self) -> None:
        require(math.isfinite(self.value), self, "value", "finite")
        non_negative(self, "u")

    @property
    def u_rel(self) -> float:
        """Relative standard uncertainty ``u / |value|``, 1 (inf for a zero value)."""
        return self.u / abs(self.value) if self.value != 0 else math.inf


def rss(*u: float) -> float:
    """Root-sum-square ``sqrt(sum u_i^2)`` of standard uncertainties (GUM eq. 10, r = 0)."""
    return math.sqrt(math.fsum(x * x for x in u))


def mean_with_uncertainty(samples: ArrayLike) -> Estimate:
    """Mean of repeats and its Type A standard uncertainty ``s / sqrt(n)`` (eq. 6-10).

    The thesis prints eq. 6-10 as ``1 / (sqrt(n) s)``; the text ("standard deviation of these
    mean values", Mukhopadhyay 2012) and GUM 4.2.3 give ``s(x) / sqrt(n)``, used here, with
    ``s`` the sample standard deviation (``ddof=1``).

    Parameters
    ----------
    samples
        Repeated readings (n >= 2), any unit.
    """
    x = np.asarray(samples, dtype=float).ravel()
    if x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"need >= 2 finite repeats for a Type A uncertainty, got {x.size}")
    return Estimate(float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)))


def with_type_b(estimate: Estimate, u_rel_b: float) -> Estimate:
    """Combine a Type A estimate with a relative Type B term, root-sum-square.

    ``u^2 = u_A^2 + (u_rel_b |value|)^2`` (GUM 5.1.2, uncorrelated).
    """
    if not (math.isfinite(u_rel_b) and u_rel_b >= 0):
        raise ValueError(f"u_rel_b = {u_rel_b!r}: must be >= 0")
    return Estimate(estimate.value, rss(estimate.u, u_rel_b * abs(estimate.value)))


def ratio(num: Estimate, den: Estimate, u_rel_b: float = 0.0) -> Estimate:
    """Ratio ``num / den`` with first-order GUM propagation for uncorrelated inputs.

    ``u_rel^2 = u_rel(num)^2 + u_rel(den)^2 + u_rel_b^2`` (GUM 5.1.6, product model), where
    ``u_rel_b`` adds Type B terms that belong to the ratio (e.g. the budget terms that do not
    cancel, :data:`SAME_MOUNTING_TERMS`).
    """
    if den.value == 0 or num.value == 0:
        raise ValueError("ratio needs a non-zero numerator and denominator")
    r = num.value / den.value
    return Estimate(r, abs(r) * rss(num.u_rel, den.u_rel, u_rel_b))


def log_sigma(u_rel: float) -> float:
    """Standard deviation on the log scale of a lognormal with CV ``u_rel``, 1.

    ``sigma_ln = sqrt(ln(1 + u_rel^2))`` (about ``u_rel`` for small ``u_rel``).
    """
    if not (math.isfinite(u_rel) and u_rel >= 0):
        raise ValueError(f"u_rel = {u_rel!r}: must be finite and >= 0")
    return math.sqrt(math.log1p(u_rel * u_rel))


@dataclass(frozen=True)
class Contribution:
    """One input of a GUM uncertainty budget (JCGM 100:2008, H.1 layout).

    The output ``y`` is linearised at the estimates: ``u_i(y) = |c_i| u(x_i)`` with the
    sensitivity coefficient ``c_i = dy/dx_i`` (GUM 5.1.3). A common factor that cancels in
    the model (e.g. the sensor sensitivity in a ratio of two readings of one sensor) is
    listed with ``c_i = 0``, so the budget shows what was left out and why.
    """

    name: str = param("-", "what the input is")
    symbol: str = param("-", "its symbol in the model")
    value: float = param("unit", "estimate x_i")
    u: float = param("unit", "standard uncertainty u(x_i)")
    unit: str = param("-", "unit of x_i and u(x_i)")
    sensitivity: float = param("unit of y / unit", "sensitivity coefficient c_i = dy/dx_i")
    dof: float = param("1", "degrees of freedom of u(x_i); inf: taken as exactly known")
    kind: str = param("-", "'A' (from repeats) or 'B' (other information), GUM 4.2 / 4.3")
    source: str = param("-", "where the value and its uncertainty come from")

    def __post_init__(self) -> None:
        require(math.isfinite(self.value), self, "value", "finite")
        non_negative(self, "u")
        require(math.isfinite(self.sensitivity), self, "sensitivity", "finite")
        require(self.dof > 0, self, "dof", "> 0 (inf for exactly known)")
        require(self.kind in ("A", "B"), self, "kind", "'A' or 'B'")

    @property
    def contribution(self) -> float:
        """``u_i(y) = |c_i| u(x_i)``, unit of the output (GUM eq. 10 term)."""
        return abs(self.sensitivity) * self.u


def combine(rows: Iterable[Contribution]) -> float:
    """Combined standard uncertainty ``u_c(y) = sqrt(sum (c_i u(x_i))^2)`` (GUM eq. 10).

    First-order law of propagation for uncorrelated inputs.
    """
    return rss(*(r.contribution for r in rows))


def effective_dof(rows: Iterable[Contribution], u_c: float | None = None) -> float:
    """Welch-Satterthwaite ``nu_eff = u_c^4 / sum(u_i^4 / nu_i)`` (GUM eq. G.2b), 1.

    ``inf`` when every contributing input is exactly known (Type B with ``dof = inf``) or
    ``u_c`` is zero. ``u_c`` defaults to :func:`combine` of the rows.
    """
    rows = list(rows)
    uc = combine(rows) if u_c is None else u_c
    den = math.fsum(r.contribution**4 / r.dof for r in rows if math.isfinite(r.dof))
    if uc == 0.0 or den == 0.0:
        return math.inf
    return uc**4 / den


def coverage_factor(dof: float, p: float = 0.95) -> float:
    """Coverage factor ``k_p = t_((1+p)/2)(nu)`` of a central interval of probability ``p``.

    Student's t for ``dof`` degrees of freedom (GUM G.3.4); the normal quantile (1.960 at
    95 %) for ``dof = inf``.

    Examples
    --------
    >>> round(coverage_factor(math.inf), 3), round(coverage_factor(4), 3)
    (1.96, 2.776)
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p = {p!r}: must be in (0, 1)")
    if not dof > 0:
        raise ValueError(f"dof = {dof!r}: must be > 0")
    q = 0.5 + p / 2.0
    return float(stats.norm.ppf(q) if math.isinf(dof) else stats.t.ppf(q, dof))


def _sf(z: float, dof: float) -> float:
    """``P(Z > z)`` of the standard normal (``dof = inf``) or Student's t."""
    if not dof > 0:
        raise ValueError(f"dof = {dof!r}: must be > 0")
    return float(stats.norm.sf(z) if math.isinf(dof) else stats.t.sf(z, dof))


def _z(value: float, u: float, limit: float, scale: Scale) -> float:
    """Standardised distance ``(limit - value) / sigma`` on the chosen scale."""
    if scale == "log":
        if value <= 0 or limit <= 0:
            raise ValueError(f"log scale needs value > 0 and limit > 0, got {value}, {limit}")
        s, d = log_sigma(u / value), math.log(limit / value)
    elif scale == "linear":
        s, d = u, limit - value
    else:
        raise ValueError(f"scale = {scale!r}: must be 'log' or 'linear'")
    if s == 0:
        return math.inf if d > 0 else (-math.inf if d < 0 else 0.0)
    return d / s


def exceedance_probability(
    value: float, u: float, limit: float, *, scale: Scale = "log", dof: float = math.inf
) -> float:
    """Probability that the true value exceeds ``limit`` given a measurement, 1.

    ``P = 1 - Phi((ln(limit) - ln(value)) / sigma_ln)`` on the log scale (see the module
    docstring), ``1 - Phi((limit - value) / u)`` on the linear scale (JCGM 106:2012 eq. 7,
    the complement of the conformance probability for an upper tolerance limit). Exactly 0.5
    when ``value == limit``; a larger ``u`` moves it toward 0.5.

    Parameters
    ----------
    value
        Measured value (> 0 on the log scale).
    u
        Its standard uncertainty, same unit.
    limit
        Tolerance (threshold) limit, same unit.
    scale
        ``"log"`` (lognormal measurand, ``u`` relative to ``value``) or ``"linear"``.
    dof
        Effective degrees of freedom of ``u`` (:func:`effective_dof`): Student's t in place
        of the normal (GUM G.3), wider tails when ``u`` rests on few repeats.

    Examples
    --------
    A load factor measured at 5.5x with 10 % uncertainty is above 5x with 83 % probability:

    >>> round(exceedance_probability(5.5, 0.55, 5.0), 3)
    0.83
    >>> exceedance_probability(5.0, 0.5, 5.0)
    0.5
    """
    return _sf(_z(value, u, limit, scale), dof)


def acceptance_limit(
    limit: float, u: float, confidence: float, *, scale: Scale = "log", side: str = "exceed"
) -> float:
    """Guard-banded acceptance limit for a decision at ``confidence`` (JCGM 106:2012 sec. 8).

    ``side="exceed"``: the measured value at or above which the true value exceeds ``limit``
    with probability >= ``confidence`` (alarm limit ``limit exp(+z_p sigma_ln)``, above the
    tolerance limit: guarded rejection). ``side="conform"``: the value at or below which the
    true value is below ``limit`` with that probability (``limit exp(-z_p sigma_ln)``: guarded
    acceptance). ``u`` is the standard uncertainty *at the limit* (relative ``u / limit`` on
    the log scale, absolute on the linear scale); ``z_p = Phi^-1(confidence)``.

    Examples
    --------
    >>> round(acceptance_limit(5.0, 0.5, 0.95), 3)  # alarm on "5x" at 95 %, u_rel 10 %
    5.892
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}: must be in (0, 1)")
    if side not in ("exceed", "conform"):
        raise ValueError(f"side = {side!r}: must be 'exceed' or 'conform'")
    sign = 1.0 if side == "exceed" else -1.0
    z = float(stats.norm.ppf(confidence))
    if scale == "log":
        if not (math.isfinite(limit) and limit > 0):
            raise ValueError(f"limit = {limit!r}: must be > 0 on the log scale")
        return limit * math.exp(sign * z * log_sigma(u / limit))
    if scale == "linear":
        return limit + sign * z * u
    raise ValueError(f"scale = {scale!r}: must be 'log' or 'linear'")


def confident_exceedance(
    value: float,
    u: float,
    limit: float,
    confidence: float,
    *,
    scale: Scale = "log",
    dof: float = math.inf,
) -> bool:
    """Decision rule: ``True`` (alarm) only when ``P(true > limit) >= confidence``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}: must be in (0, 1)")
    return exceedance_probability(value, u, limit, scale=scale, dof=dof) >= confidence


def exceedance_probabilities(
    value: float, u: float, limits: Sequence[float], *, scale: Scale = "log"
) -> tuple[float, ...]:
    """:func:`exceedance_probability` for each limit, in the given order."""
    return tuple(exceedance_probability(value, u, lim, scale=scale) for lim in limits)
