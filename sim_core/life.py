"""Ballscrew fatigue life (ISO 3408-5 form; thesis sec. 8.1.4, eq. 8-1..8-4).

Basic rating life ``L = a_1 (C_a / (f_w F_m))^3 10^6`` revolutions (eq. 8-2 with the AE load
factor as ``f_w``, Table 8-3), in hours ``L_h = L / (60 n_m)`` (eq. 8-3). ``F_m`` is the
cubic-mean axial load weighted by revolutions, ``n_m`` the mean nut speed weighted by time
(ISO 3408-5; see :func:`mean_speed` for eq. 8-4 as printed). Consumed life adds up over the
recorded duty by the Palmgren-Miner rule. Speeds in rpm (min^-1) as in the standard, with the
unit in the name; forces in N, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ._fields import non_negative, param, positive, require

ReliabilityTable = Literal["ISO 3408-5", "ISO 281:2007"]

A1_ISO_3408_5: dict[float, float] = {
    0.90: 1.0,
    0.95: 0.62,
    0.96: 0.53,
    0.97: 0.44,
    0.98: 0.33,
    0.99: 0.21,
}
"""Life modification factor a_1 for reliability of ball screws (ISO 3408-5:2006; the same
values as ISO 281:1990, DIN 69051-4 and ball screw catalogues). Default. Recalled, not read
from the standard's text here: they equal the two-parameter Weibull form of
:func:`a1_weibull` (slope 1.5) to within the rounding, which the tests check."""

A1_ISO_281_2007: dict[float, float] = {
    0.90: 1.0,
    0.95: 0.64,
    0.96: 0.55,
    0.97: 0.47,
    0.98: 0.37,
    0.99: 0.25,
}
"""a_1 of ISO 281:2007 (rolling bearings; the values the issue quotes): Weibull with a
minimum life of 0.05 L_10, :func:`a1_weibull` with ``t0=0.05``. Slightly higher than the
ball screw values; choose it with ``table="ISO 281:2007"``."""


@dataclass(frozen=True)
class BallscrewParams:
    """Dynamic axial load rating and lead of a ballscrew nut."""

    C_a: float = param("N", "basic dynamic axial load rating (ISO 3408-5)")
    lead: float = param("m", "lead h_S")
    name: str = param("-", "designation", "")

    def __post_init__(self) -> None:
        positive(self, "C_a", "lead")


FAR_32x32 = BallscrewParams(
    # C_a chosen: the thesis gives none (App. C lists only dimensions, motor and inertia of
    # the FAR unit, Table C-4) and no data sheet was at hand. 15 kN is of the order catalogues
    # give for 32 mm high-lead nuts with small (3.969 mm) balls, not a looked-up value:
    # replace it with the unit's data-sheet C_a. Lives scale with C_a^3 (10 % -> 33 %).
    C_a=15_000.0,
    lead=0.032,  # m, size 32x32 (Table C-4)
    name="Rexroth FAR 32x32Rx3.969-3",
)
"""The GEISS linear axes' driven-nut unit (Table C-4)."""


@dataclass(frozen=True)
class DutyPhase:
    """One phase of a duty cycle: axial nut force ``F_a`` (N), nut speed ``n_rpm`` (rpm),
    duration ``t`` (s)."""

    F_a: float = param("N", "axial nut force")
    n_rpm: float = param("rpm", "nut speed")
    t: float = param("s", "duration")

    def __post_init__(self) -> None:
        require(math.isfinite(self.F_a), self, "F_a", "finite")
        require(math.isfinite(self.n_rpm), self, "n_rpm", "finite")
        non_negative(self, "t")


@dataclass(frozen=True)
class Duty:
    """Equivalent duty: ``F_m`` (N), ``n_m_rpm`` (rpm), ``revolutions`` (1) and
    ``duration`` (s) of a duty cycle or record."""

    F_m: float = param("N", "cubic-mean axial load")
    n_m_rpm: float = param("rpm", "time-mean nut speed (eq. 8-4, ISO 3408-5)")
    revolutions: float = param("1", "nut revolutions")
    duration: float = param("s", "duration")

    def __post_init__(self) -> None:
        non_negative(self, "F_m", "n_m_rpm", "revolutions", "duration")


def cubic_mean_load(F_a: ArrayLike, revolutions: ArrayLike) -> float:
    """Equivalent load ``F_m = (sum |F_i|^3 R_i / sum R_i)^(1/3)``, N (ISO 3408-5).

    Parameters
    ----------
    F_a
        Axial nut force of each phase or sample, N (sign: direction; the magnitude counts).
    revolutions
        Nut revolutions ``R_i = |n_i| t_i / 60`` during each, 1 (>= 0, not all zero).
    """
    F = np.abs(np.asarray(F_a, dtype=float))
    R = np.asarray(revolutions, dtype=float)
    if F.shape != R.shape or np.any(R < 0) or not R.sum() > 0:
        raise ValueError("need F_a and revolutions of equal shape, revolutions >= 0, sum > 0")
    F, R = F[R > 0], R[R > 0]
    F_max = float(F.max())
    if F_max == 0:
        return 0.0
    return F_max * float(np.cbrt(np.sum((F / F_max) ** 3 * R) / np.sum(R)))  # no under/overflow


def mean_speed(n_rpm: ArrayLike, t: ArrayLike) -> float:
    """Mean nut speed ``n_m = sum |n_i| t_i / sum t_i``, rpm (ISO 3408-5; eq. 8-4).

    Eq. 8-4 is printed with ``l_i`` "distance travelled at phase i" as the weight; weighting
    by distance (proportional to ``n_i t_i``) would make ``L / (60 n_m)`` not the hours in
    which ``L`` revolutions are run. The ISO form weights by time share, used here, so that
    ``L_h`` is exactly the operating time (dwells included) to reach ``L``.

    Parameters
    ----------
    n_rpm
        Nut speed of each phase or sample, rpm.
    t
        Duration of each, s (>= 0, sum > 0).
    """
    n = np.abs(np.asarray(n_rpm, dtype=float))
    w = np.asarray(t, dtype=float)
    if n.shape != w.shape or np.any(w < 0) or not w.sum() > 0:
        raise ValueError("need n_rpm and t of equal shape, t >= 0, sum > 0")
    return float(np.sum(n * w) / np.sum(w))


def _duty(F: np.ndarray, n: np.ndarray, dt: np.ndarray) -> Duty:
    R = np.abs(n) * dt / 60.0
    F_m = cubic_mean_load(F, R) if R.sum() > 0 else 0.0
    return Duty(F_m, mean_speed(n, dt), float(R.sum()), float(dt.sum()))


def duty_from_phases(phases: Sequence[DutyPhase]) -> Duty:
    """Equivalent duty (``F_m``, ``n_m``) of a list of phases (eq. 8-4, ISO 3408-5)."""
    if not phases:
        raise ValueError("need at least one duty phase")
    F = np.array([p.F_a for p in phases])
    n = np.array([p.n_rpm for p in phases])
    return _duty(F, n, np.array([p.t for p in phases]))


def duty_from_series(t: ArrayLike, F_a: ArrayLike, n_rpm: ArrayLike) -> Duty:
    """Equivalent duty of sampled signals (e.g. the model's axial nut force and nut speed).

    Each sample holds until the next one (zero-order hold, as a trace records value changes);
    the last sample closes the record.

    Parameters
    ----------
    t
        Sample times, s, strictly increasing.
    F_a
        Axial nut force, N.
    n_rpm
        Nut speed, rpm (:func:`nut_speed_rpm` from the carriage speed).
    """
    ts = np.asarray(t, dtype=float)
    F = np.asarray(F_a, dtype=float)
    n = np.asarray(n_rpm, dtype=float)
    if ts.ndim != 1 or ts.size < 2 or F.shape != ts.shape or n.shape != ts.shape:
        raise ValueError("t, F_a and n_rpm must be 1-D of equal length >= 2")
    dt = np.diff(ts)
    if np.any(dt <= 0) or not np.all(np.isfinite(F)) or not np.all(np.isfinite(n)):
        raise ValueError("t must increase strictly; F_a and n_rpm must be finite")
    return _duty(F[:-1], n[:-1], dt)


def nut_speed_rpm(v_L: ArrayLike, lead: float) -> np.ndarray:
    """Nut speed relative to the fixed screw, ``60 v_L / h_S``, rpm, from carriage speed m/s."""
    if not lead > 0:
        raise ValueError(f"lead = {lead!r}: must be > 0 m")
    return np.asarray(v_L, dtype=float) * 60.0 / lead


def a1_weibull(reliability: float, *, slope: float = 1.5, t0: float = 0.0) -> float:
    """Reliability factor from the Weibull life distribution, 1.

    ``a_1 = (1 - t0) (ln(1/R) / ln(1/0.9))^(1/slope) + t0``: ``t0=0`` gives the ball screw
    values of ISO 3408-5 (:data:`A1_ISO_3408_5`), ``t0=0.05`` those of ISO 281:2007.
    """
    if not 0.0 < reliability < 1.0:
        raise ValueError(f"reliability = {reliability!r}: must be in (0, 1)")
    x = math.log(1.0 / reliability) / math.log(1.0 / 0.9)
    return (1.0 - t0) * x ** (1.0 / slope) + t0


def reliability_factor(reliability: float, table: ReliabilityTable = "ISO 3408-5") -> float:
    """Tabulated ``a_1`` for 90, 95, 96, 97, 98 or 99 % reliability (eq. 8-1), 1."""
    tab = {"ISO 3408-5": A1_ISO_3408_5, "ISO 281:2007": A1_ISO_281_2007}.get(table)
    if tab is None:
        raise ValueError(f"table = {table!r}: must be 'ISO 3408-5' or 'ISO 281:2007'")
    for r, a1 in tab.items():
        if abs(r - reliability) < 1e-9:
            return a1
    raise ValueError(f"reliability {reliability!r} not tabulated; use one of {sorted(tab)}")


def basic_life(C_a: float, F_m: float, f_w: float = 1.0, a_1: float = 1.0) -> float:
    """Rating life ``L = a_1 (C_a / (f_w F_m))^3 10^6``, revolutions (eq. 8-2, ISO 3408-5).

    Parameters
    ----------
    C_a
        Dynamic axial load rating, N.
    F_m
        Cubic-mean axial load, N (> 0).
    f_w
        Load (operating-condition) factor, 1 (>= 1; from the AE load factor, Table 8-3).
    a_1
        Reliability factor, 1 (:func:`reliability_factor`).

    Examples
    --------
    >>> basic_life(15_000.0, 3000.0)  # (15 kN / 3 kN)^3 x 10^6
    125000000.0
    >>> round(life_hours(basic_life(15_000.0, 3000.0, f_w=1.5), 1000.0))  # at 1000 rpm
    617
    """
    if not (C_a > 0 and F_m > 0 and f_w > 0 and a_1 > 0):
        raise ValueError(f"need C_a, F_m, f_w, a_1 > 0, got {C_a}, {F_m}, {f_w}, {a_1}")
    with np.errstate(over="ignore"):  # a vanishing load gives an infinite life
        return a_1 * float(np.float64(C_a / (f_w * F_m)) ** 3) * 1e6


def life_hours(L: float, n_m_rpm: float) -> float:
    """Life in operating hours ``L_h = L / (60 n_m)``, h (eq. 8-3)."""
    if not (L >= 0 and n_m_rpm > 0):
        raise ValueError(f"need L >= 0 and n_m_rpm > 0, got {L}, {n_m_rpm}")
    return L / (60.0 * n_m_rpm)


def consumed_fraction(duty: Duty, C_a: float, f_w: float = 1.0, a_1: float = 1.0) -> float:
    """Share of the rating life used by one duty record, ``R / L(F_m, f_w)``, 1 (Miner).

    Equal to ``sum_i R_i (f_w F_i)^3 / (a_1 C_a^3 10^6)`` over the record's samples, so
    records can be split or joined without changing the sum.
    """
    if duty.revolutions == 0 or duty.F_m == 0:
        return 0.0
    return duty.revolutions / basic_life(C_a, duty.F_m, f_w, a_1)


def accumulate_consumed(
    duties: Sequence[Duty], f_w: Sequence[float] | float, C_a: float, a_1: float = 1.0
) -> np.ndarray:
    """Cumulative consumed life after each record (Palmgren-Miner: ``D = sum R_j / L_j``), 1.

    ``f_w`` one value for all records or one per record (each record's AE load factor class).
    1.0 means the rating life is used up.
    """
    fw = [float(f_w)] * len(duties) if isinstance(f_w, int | float) else list(f_w)
    if len(fw) != len(duties):
        raise ValueError(f"{len(fw)} f_w values for {len(duties)} duty records")
    d = [consumed_fraction(duty, C_a, w, a_1) for duty, w in zip(duties, fw, strict=True)]
    return np.cumsum(np.asarray(d, dtype=float))


def remaining_life_hours(
    consumed: float, duty: Duty, C_a: float, f_w: float = 1.0, a_1: float = 1.0
) -> float:
    """Hours left at a given duty: ``(1 - D) L / (60 n_m)``, h (0 once ``D >= 1``)."""
    L = basic_life(C_a, duty.F_m, f_w, a_1)
    return max(0.0, 1.0 - consumed) * life_hours(L, duty.n_m_rpm)


# -- remaining useful life: trend of a degradation indicator -------------------------------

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
    """Remaining useful life from a trend: ``rul``, ``rul_lower``, ``rul_upper`` time from
    ``t_now`` to the crossing and its band ends (0 if already past; ``inf`` if never; ``None``
    with no upward trend), plus the ``fit`` and ``crossing`` behind them."""

    rul: float | None
    rul_lower: float | None
    rul_upper: float | None
    t_now: float
    fit: TrendFit
    crossing: Crossing


def remaining_useful_life(
    t: ArrayLike,
    y: ArrayLike,
    threshold: float,
    *,
    t_now: float | None = None,
    model: TrendModel | Literal["auto"] = "auto",
    level: float = 0.95,
    interval: str = "prediction",
) -> RULForecast:
    """Fit the indicator's trend and forecast when it crosses ``threshold`` (e.g. 5x).

    ``t_now`` defaults to the last record's time. RUL values are in the unit of ``t``.

    Parameters
    ----------
    t
        Record times, e.g. s since the epoch (at least 3 distinct).
    y
        Degradation indicator per record (e.g. AE load factor, 1).
    threshold
        Level whose crossing ends the useful life (e.g. 5.0, high wear), unit of ``y``.
    t_now
        Time the RUL is counted from, unit of ``t``.
    model
        "linear", "exponential" or "auto" (lower AIC, :func:`fit_trend`).
    level
        Two-sided probability of the band, 1.
    interval
        "prediction" (where records will be) or "confidence" (where the trend is).

    Examples
    --------
    >>> days = [0.0, 10.0, 20.0, 30.0, 40.0]
    >>> f = remaining_useful_life(days, [1.0, 1.5, 2.1, 2.4, 3.0], 5.0, model="linear")
    >>> round(f.rul, 1), f.rul_lower < f.rul < f.rul_upper
    (41.2, True)
    """
    fit = fit_trend(t, y, model)
    cr = forecast_crossing(fit, threshold, level, interval)
    now = fit.t_last if t_now is None else float(t_now)

    def left(x: float | None) -> float | None:
        return None if x is None else max(0.0, x - now)

    return RULForecast(left(cr.t), left(cr.lower), left(cr.upper), now, fit, cr)
