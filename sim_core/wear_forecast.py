"""Wear forecast: the trend of a degradation indicator to a threshold (thesis ch. 8, 9).

The second of the two lives AxisWatch reports, beside the ISO 3408-5 fatigue life of
:mod:`sim_core.life`: a least-squares trend of an indicator recorded over time (the AE load
factor ``a`` of each capture, Table 8-3) is extrapolated to a wear threshold (``5x``, high
wear), with the Student-t band of where that crossing lies (Fieller's inverse regression).
The remaining useful life is counted from an explicit ``now``, never from the last record:
captures are sparse, and a forecast read days after the last one must not show time that has
already passed. Times in the caller's unit (the backend uses hours since the first capture).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

TrendModel = Literal["linear", "exponential"]


@dataclass(frozen=True)
class TrendFit:
    """Least-squares trend ``g(y) = b0 + b1 (t - t_mean) + e``, ``e ~ N(0, s^2)``.

    ``g`` is the identity (``model="linear"``) or ``ln`` (``"exponential"``: ``y = A e^(b1 t)``
    with multiplicative noise). ``t`` in the caller's unit (e.g. s since an epoch), ``b1`` per
    that unit; ``S_tt = sum (t_i - t_mean)^2``; ``aic`` of this model on the ``y`` scale.
    """

    model: TrendModel
    b0: float
    b1: float
    s: float
    n: int
    t_mean: float
    S_tt: float
    t_last: float
    aic: float


@dataclass(frozen=True)
class Crossing:
    """When the trend reaches a threshold: ``t`` the fitted trend's crossing, ``lower`` and
    ``upper`` the ends of the band at ``level`` (``inf`` when the bound never reaches it);
    all ``None`` when there is no upward trend. Same time unit as the data."""

    t: float | None
    lower: float | None
    upper: float | None
    level: float
    model: TrendModel


def _g(y: np.ndarray, model: TrendModel) -> np.ndarray:
    if model == "linear":
        return y
    if model == "exponential":
        if np.any(y <= 0):
            raise ValueError("the exponential model needs indicator values > 0")
        return np.log(y)
    raise ValueError(f"model = {model!r}: must be 'linear', 'exponential' or 'auto'")


def _fit(t: np.ndarray, y: np.ndarray, model: TrendModel) -> TrendFit:
    g = _g(y, model)
    tm = float(t.mean())
    d = t - tm
    S_tt = float(d @ d)
    b1 = float(d @ (g - g.mean()) / S_tt)
    b0 = float(g.mean())
    r = g - b0 - b1 * d
    n = t.size
    s = math.sqrt(float(r @ r) / (n - 2))
    # Gaussian log-likelihood at the ML variance, on the y scale (Jacobian -sum ln y for ln)
    s2_ml = max(float(r @ r) / n, 1e-300)
    ll = -0.5 * n * (math.log(2 * math.pi * s2_ml) + 1.0)
    if model == "exponential":
        ll -= float(np.sum(np.log(y)))
    return TrendFit(model, b0, b1, s, n, tm, S_tt, float(t.max()), 2 * 3 - 2 * ll)


def fit_trend(t: ArrayLike, y: ArrayLike, model: TrendModel | Literal["auto"] = "auto") -> TrendFit:
    """Fit a linear or exponential degradation trend; ``"auto"`` picks the lower AIC.

    Both models have three parameters (``b0``, ``b1``, ``s``), so AIC compares their
    likelihoods of the same ``y`` data (the exponential one with the Jacobian of ``ln``);
    the exponential model is only a candidate when every ``y > 0``.

    Parameters
    ----------
    t
        Times of the records (any unit, e.g. s), at least 3 distinct.
    y
        Indicator values (e.g. AE load factor, 1; or a residual metric).
    """
    ts = np.asarray(t, dtype=float).ravel()
    ys = np.asarray(y, dtype=float).ravel()
    if ts.shape != ys.shape or ts.size < 3 or np.ptp(ts) == 0:
        raise ValueError("need >= 3 (t, y) pairs of equal length over distinct times")
    if not (np.all(np.isfinite(ts)) and np.all(np.isfinite(ys))):
        raise ValueError("t and y must be finite")
    if model != "auto":
        return _fit(ts, ys, model)
    fits = [_fit(ts, ys, "linear")]
    if np.all(ys > 0):
        fits.append(_fit(ts, ys, "exponential"))
    return min(fits, key=lambda f: f.aic)


def _g0(interval: str, n: int) -> float:
    """Variance factor at ``d = 0``: ``1 + 1/n`` for a new record, ``1/n`` for the trend."""
    if interval == "prediction":
        return 1.0 + 1.0 / n
    if interval == "confidence":
        return 1.0 / n
    raise ValueError(f"interval = {interval!r}: must be 'prediction' or 'confidence'")


def _cs(fit: TrendFit, level: float) -> float:
    """``c s``: Student-t quantile (n - 2 dof, two-sided ``level``) times the residual s."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level = {level!r}: must be in (0, 1)")
    return float(stats.t.ppf(0.5 + level / 2.0, fit.n - 2)) * fit.s


def trend_band(
    fit: TrendFit, t: ArrayLike, level: float = 0.95, interval: str = "prediction"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trend and its band at times ``t``: (mean, lower, upper) on the ``y`` scale.

    ``interval="prediction"``: where a new record is expected (``s^2 (1 + 1/n + d^2/S_tt)``),
    ``"confidence"``: where the trend itself is; Student t with ``n - 2`` dof, two-sided.
    """
    d = np.asarray(t, dtype=float) - fit.t_mean
    m = fit.b0 + fit.b1 * d
    h = _cs(fit, level) * np.sqrt(_g0(interval, fit.n) + d**2 / fit.S_tt)
    if fit.model == "exponential":
        return np.exp(m), np.exp(m - h), np.exp(m + h)
    return m, m - h, m + h


def forecast_crossing(
    fit: TrendFit, threshold: float, level: float = 0.95, interval: str = "prediction"
) -> Crossing:
    """Time the trend reaches ``threshold``, with the band where the threshold lies inside
    the trend's ``level`` interval (Fieller's inverse-regression set, in closed form).

    Solves ``(b0 + b1 d - y*)^2 = c^2 s^2 (g0 + d^2 / S_tt)`` for ``d = t - t_mean``. When
    the slope is not significant at ``level`` (``b1^2 <= c^2 s^2 / S_tt``) the band has no
    upper end (``upper = inf``); with ``b1 <= 0`` there is no crossing (all ``None``).
    """
    y_star = float(_g(np.array([threshold], dtype=float), fit.model)[0])
    k2, g0 = _cs(fit, level) ** 2, _g0(interval, fit.n)
    if fit.b1 <= 0:
        return Crossing(None, None, None, level, fit.model)
    e = fit.b0 - y_star
    A = fit.b1**2 - k2 / fit.S_tt
    B = 2.0 * fit.b1 * e
    C = e * e - k2 * g0
    t_cross = fit.t_mean - e / fit.b1
    disc = B * B - 4.0 * A * C
    if A > 0:
        r = math.sqrt(max(disc, 0.0))
        lo, hi = sorted(((-B - r) / (2 * A), (-B + r) / (2 * A)))
        return Crossing(t_cross, fit.t_mean + lo, fit.t_mean + hi, level, fit.model)
    # not significant: the upper bound (slope b1 + c s / sqrt(S_tt) > 0) still rises through
    # the threshold; the lower bound may never reach it
    lower = -math.inf
    if disc >= 0 and A < 0:  # band = (-inf, r1] u [r2, inf): the future part starts at r2
        lower = fit.t_mean + (-B - math.sqrt(disc)) / (2 * A)
    return Crossing(t_cross, lower, math.inf, level, fit.model)


@dataclass(frozen=True)
class RULForecast:
    """Remaining useful life from a trend, counted from ``now``.

    ``rul``, ``rul_lower``, ``rul_upper``: time from ``now`` to the forecast crossing and to
    the ends of its band, in the unit of ``t`` (0 when already past; ``inf`` when the band has
    no upper end; ``None`` with no upward trend). ``overdue`` is true when the forecast
    crossing itself lies at or before ``now``: the trend says the threshold has been reached
    although no capture since may show it. ``fit`` and ``crossing`` (absolute times) are the
    numbers behind them.
    """

    rul: float | None
    rul_lower: float | None
    rul_upper: float | None
    now: float
    overdue: bool
    fit: TrendFit
    crossing: Crossing


def remaining_useful_life(
    t: ArrayLike,
    y: ArrayLike,
    threshold: float,
    *,
    now: float,
    model: TrendModel | Literal["auto"] = "auto",
    level: float = 0.95,
    interval: str = "prediction",
) -> RULForecast:
    """Fit the indicator's trend and forecast when it crosses ``threshold`` (e.g. 5x).

    The RUL is the time from ``now`` (the caller's clock, not the last record) to the
    crossing; ``now`` has no default, because the last record's time would hide the time
    passed since it was taken.

    Parameters
    ----------
    t
        Record times, e.g. h since the first capture (at least 3 distinct).
    y
        Degradation indicator per record (e.g. AE load factor, 1).
    threshold
        Level whose crossing ends the useful life (e.g. 5.0, high wear), unit of ``y``.
    now
        Time the RUL is counted from (e.g. the request time), unit of ``t``.
    model
        "linear", "exponential" or "auto" (lower AIC, :func:`fit_trend`).
    level
        Two-sided probability of the band, 1.
    interval
        "prediction" (where records will be) or "confidence" (where the trend is).

    Examples
    --------
    Five captures over 40 days, the linear trend reaches 5x at day 81.2:

    >>> days = [0.0, 10.0, 20.0, 30.0, 40.0]
    >>> f = remaining_useful_life(days, [1.0, 1.5, 2.1, 2.4, 3.0], 5.0, now=60.0, model="linear")
    >>> round(f.crossing.t, 1), round(f.rul, 1), f.overdue, f.rul_lower < f.rul < f.rul_upper
    (81.2, 21.2, False, True)
    >>> late = remaining_useful_life(days, [1.0, 1.5, 2.1, 2.4, 3.0], 5.0, now=90.0)
    >>> late.rul, late.overdue
    (0.0, True)
    """
    if not math.isfinite(now):
        raise ValueError(f"now = {now!r}: must be finite")
    fit = fit_trend(t, y, model)
    cr = forecast_crossing(fit, threshold, level, interval)

    def left(x: float | None) -> float | None:
        return None if x is None else max(0.0, x - now)

    overdue = cr.t is not None and cr.t <= now
    return RULForecast(left(cr.t), left(cr.lower), left(cr.upper), now, overdue, fit, cr)
