"""Ballscrew fatigue life (ISO 3408-5 form; thesis sec. 8.1.4, eq. 8-1..8-4).

Basic rating life ``L = a_1 (C_a / (f_w F_m))^3 10^6`` revolutions (eq. 8-2 with the AE load
factor as ``f_w``, Table 8-3), in hours ``L_h = L / (60 n_m)`` (eq. 8-3). ``F_m`` is the
cubic-mean axial load weighted by revolutions, ``n_m`` the mean nut speed weighted by time
(ISO 3408-5; see :func:`mean_speed` for eq. 8-4 as printed). Consumed life adds up over the
recorded duty by the Palmgren-Miner rule, each record at the ``f_w`` valid at its own time
(:func:`f_w_at`, :func:`fatigue_life`): a later wear class changes what the nut spends from
then on, never what it spent before. Speeds in rpm (min^-1) as in the standard, with the
unit in the name; forces in N, times in s.

This is one of two lives. The other, the wear forecast (when the AE trend reaches the 5x
high-wear class), is :mod:`sim_core.wear_forecast`; the two answer different questions and
are reported side by side, never merged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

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
    C_a_source: str = param("-", "where C_a comes from (data sheet, or why it was chosen)", "")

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
    C_a_source="placeholder of catalogue order for 32 mm high-lead nuts, not a data-sheet value",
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


def f_w_at(
    t: ArrayLike, t_class: ArrayLike, f_w_class: ArrayLike, *, before: float = 1.0
) -> np.ndarray:
    """The life load factor valid at each time ``t``, 1: the ``f_w`` of the newest wear-class
    assessment at or before it (zero-order hold), ``before`` ahead of the first one.

    A duty record is spent at the condition the nut was in when it ran, so a later
    assessment never reaches back to records before it. ``before`` defaults to 1.0, the low
    end of Table 8-3's "smooth movement without wear" (1.0-1.2): before any AE capture
    nothing says the nut is worn.

    Parameters
    ----------
    t
        Times of the duty records (any unit; the same as ``t_class``).
    t_class
        Times of the assessments, non-decreasing.
    f_w_class
        f_w of each assessment, 1 (> 0; 1.0-2.5 in Table 8-3).
    before
        f_w of records before the first assessment, 1 (> 0).

    Examples
    --------
    >>> f_w_at([0.5, 1.0, 2.5, 9.0], [1.0, 2.0], [1.2, 1.6]).tolist()
    [1.0, 1.2, 1.6, 1.6]
    """
    tq = np.asarray(t, dtype=float)
    tc = np.asarray(t_class, dtype=float).ravel()
    fc = np.asarray(f_w_class, dtype=float).ravel()
    if tc.shape != fc.shape:
        raise ValueError(f"{tc.size} assessment times for {fc.size} f_w values")
    if not (np.all(np.isfinite(tq)) and np.all(np.isfinite(tc))):
        raise ValueError("times must be finite")
    if np.any(np.diff(tc) < 0):
        raise ValueError("t_class must be non-decreasing (oldest assessment first)")
    if not (np.all(fc > 0) and before > 0):
        raise ValueError("f_w values and before must be > 0")
    if tc.size == 0:
        return np.full(tq.shape, float(before))
    idx = np.searchsorted(tc, tq, side="right") - 1  # last assessment with t_class <= t
    return np.where(idx >= 0, fc[np.maximum(idx, 0)], float(before))


@dataclass(frozen=True)
class FatigueLife:
    """Fatigue life (ISO 3408-5) spent over recorded duty records, each at its own ``f_w``.

    ``consumed`` (1): the Palmgren-Miner sum ``D = sum_j R_j / L_j`` (1.0: the rating life
    used up); ``cumulative`` (1): ``D`` after each record. The records as one equivalent duty:
    ``F_m`` (N) cubic-mean load, ``f_w_m`` (1) equivalent load factor
    ``(sum_j R_j (f_w,j F_m,j)^3 / sum_j R_j F_m,j^3)^(1/3)`` (1 when nothing carried load),
    ``n_m_rpm`` (rpm) time-mean nut speed, ``revolutions`` (1), ``duration`` (s); ``L_h`` (h)
    the basic life ``L(F_m, f_w_m) / (60 n_m)`` of that duty (``inf`` without load or
    motion). ``consumed = duration / (3600 L_h)``: the recorded hours over the basic life.
    """

    consumed: float
    cumulative: tuple[float, ...]
    F_m: float
    f_w_m: float
    n_m_rpm: float
    revolutions: float
    duration: float
    L_h: float


def fatigue_life(
    duties: Sequence[Duty], f_w: Sequence[float] | float, C_a: float, a_1: float = 1.0
) -> FatigueLife:
    """Consumed fatigue life and basic life of recorded duty records (eq. 8-2..8-4, Miner).

    Parameters
    ----------
    duties
        The recorded duty records, oldest first (:func:`duty_from_series` of each trace).
    f_w
        Load factor of each record at its own time (:func:`f_w_at`), or one for all, 1.
    C_a
        Dynamic axial load rating, N.
    a_1
        Reliability factor, 1 (:func:`reliability_factor`; 1.0 for 90 %).

    Examples
    --------
    Nine records at f_w 1.0 and one at 1.6, each 1000 revolutions at 3 kN on a 15 kN nut
    (L = 125e6 rev at f_w 1.0): ``D = (9 + 1.6^3) 1000 / 125e6``.

    >>> d = Duty(F_m=3000.0, n_m_rpm=1000.0, revolutions=1000.0, duration=60.0)
    >>> life = fatigue_life([d] * 10, [1.0] * 9 + [1.6], 15_000.0)
    >>> round(life.consumed / 8e-6, 3), round(life.L_h)
    (13.096, 1591)
    """
    if not duties:
        raise ValueError("need at least one duty record")
    fw = np.full(len(duties), float(f_w)) if isinstance(f_w, int | float) else np.array(f_w)
    cumulative = accumulate_consumed(duties, fw.tolist(), C_a, a_1)
    R = np.array([d.revolutions for d in duties])
    F = np.array([d.F_m for d in duties])
    T = np.array([d.duration for d in duties])
    n_m = mean_speed([d.n_m_rpm for d in duties], T) if T.sum() > 0 else 0.0
    F_m = cubic_mean_load(F, R) if R.sum() > 0 else 0.0
    f_w_m = cubic_mean_load(fw * F, R) / F_m if F_m > 0 else 1.0
    L_h = life_hours(basic_life(C_a, F_m, f_w_m, a_1), n_m) if F_m > 0 and n_m > 0 else math.inf
    return FatigueLife(
        consumed=float(cumulative[-1]),
        cumulative=tuple(float(c) for c in cumulative),
        F_m=F_m,
        f_w_m=f_w_m,
        n_m_rpm=n_m,
        revolutions=float(R.sum()),
        duration=float(T.sum()),
        L_h=L_h,
    )


def remaining_life_hours(
    consumed: float, duty: Duty, C_a: float, f_w: float = 1.0, a_1: float = 1.0
) -> float:
    """Hours left at a given duty: ``(1 - D) L / (60 n_m)``, h (0 once ``D >= 1``)."""
    L = basic_life(C_a, duty.F_m, f_w, a_1)
    return max(0.0, 1.0 - consumed) * life_hours(L, duty.n_m_rpm)
