"""Setpoint profiles and load tables, as data.

A profile is a frozen dataclass; :meth:`sample` evaluates position, velocity and acceleration
(SI: m | rad, per s, per s^2) on a time grid, and :attr:`t_end` is when the move is over.
Load profiles are breakpoint tables (:class:`LoadTable`), not callables, so they pack into the
jitted kernel and serialise as JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._fields import non_negative, positive, require

Samples = tuple[np.ndarray, np.ndarray, np.ndarray]


def _finite(record: object, *names: str) -> None:
    for name in names:
        v = getattr(record, name)
        require(isinstance(v, int | float) and math.isfinite(v), record, name, "finite")


@dataclass(frozen=True)
class Step:
    """Jump from ``x0`` to ``target`` at ``t0`` (m | rad, s)."""

    target: float
    x0: float = 0.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "target", "x0")
        non_negative(self, "t0")

    @property
    def t_end(self) -> float:
        return self.t0

    def sample(self, t: np.ndarray) -> Samples:
        x = np.where(t >= self.t0, self.target, self.x0).astype(float)
        return x, np.zeros_like(x), np.zeros_like(x)


@dataclass(frozen=True)
class Ramp:
    """Constant-velocity move from ``x0`` at speed ``v`` (m/s | rad/s) starting at ``t0``,
    stopping at ``target`` (no acceleration limit: the velocity steps)."""

    target: float
    v: float
    x0: float = 0.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "target", "x0")
        positive(self, "v")
        non_negative(self, "t0")

    @property
    def t_end(self) -> float:
        return self.t0 + abs(self.target - self.x0) / self.v

    def sample(self, t: np.ndarray) -> Samples:
        s = math.copysign(1.0, self.target - self.x0)
        tau = np.clip(t - self.t0, 0.0, self.t_end - self.t0)
        x = self.x0 + s * self.v * tau
        moving = (t >= self.t0) & (t < self.t_end)
        return x, np.where(moving, s * self.v, 0.0), np.zeros_like(x)


@dataclass(frozen=True)
class Triangle:
    """Back-and-forth between ``x0`` and ``x0 + amplitude`` at speed ``v``, ``cycles`` times."""

    amplitude: float
    v: float
    x0: float = 0.0
    cycles: int = 1
    t0: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "amplitude", "x0")
        require(self.amplitude != 0.0, self, "amplitude", "non-zero")
        positive(self, "v")
        require(isinstance(self.cycles, int) and self.cycles >= 1, self, "cycles", "int >= 1")
        non_negative(self, "t0")

    @property
    def t_end(self) -> float:
        return self.t0 + 2.0 * self.cycles * abs(self.amplitude) / self.v

    def sample(self, t: np.ndarray) -> Samples:
        T_half = abs(self.amplitude) / self.v
        tau = np.clip(t - self.t0, 0.0, self.t_end - self.t0)
        ph = np.mod(tau, 2.0 * T_half)
        up = ph < T_half
        frac = np.where(up, ph, 2.0 * T_half - ph) / T_half
        frac = np.where(tau >= self.t_end - self.t0, 0.0, frac)
        s = math.copysign(1.0, self.amplitude)
        moving = (t >= self.t0) & (t < self.t_end)
        vel = np.where(moving, np.where(up, 1.0, -1.0) * s * self.v, 0.0)
        return self.x0 + self.amplitude * frac, vel, np.zeros_like(frac)


def _trapezoid(dist: float, v_max: float, a_max: float) -> tuple[float, float, float]:
    """(t_acc, t_const, v_peak) of a rest-to-rest trapezoid velocity profile over |dist|."""
    d = abs(dist)
    t_acc = v_max / a_max
    if a_max * t_acc**2 >= d:  # triangle: never reaches v_max
        t_acc = math.sqrt(d / a_max)
        return t_acc, 0.0, a_max * t_acc
    return t_acc, (d - a_max * t_acc**2) / v_max, v_max


@dataclass(frozen=True)
class Trapezoid:
    """Rest-to-rest move with limited velocity and acceleration (m, m/s, m/s^2 | rad ...)."""

    target: float
    v_max: float
    a_max: float
    x0: float = 0.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "target", "x0")
        positive(self, "v_max", "a_max")
        non_negative(self, "t0")

    @property
    def t_end(self) -> float:
        t_acc, t_c, _ = _trapezoid(self.target - self.x0, self.v_max, self.a_max)
        return self.t0 + 2.0 * t_acc + t_c

    def sample(self, t: np.ndarray) -> Samples:
        t_acc, t_c, v_p = _trapezoid(self.target - self.x0, self.v_max, self.a_max)
        s = math.copysign(1.0, self.target - self.x0)
        a = self.a_max
        tau = np.clip(t - self.t0, 0.0, 2.0 * t_acc + t_c)
        t2 = t_acc + t_c
        x = np.where(
            tau < t_acc,
            0.5 * a * tau**2,
            np.where(
                tau < t2,
                0.5 * a * t_acc**2 + v_p * (tau - t_acc),
                0.5 * a * t_acc**2 + v_p * t_c + v_p * (tau - t2) - 0.5 * a * (tau - t2) ** 2,
            ),
        )
        vel = np.where(tau < t_acc, a * tau, np.where(tau < t2, v_p, v_p - a * (tau - t2)))
        acc = np.where(tau < t_acc, a, np.where(tau < t2, 0.0, -a))
        done = (t < self.t0) | (t >= self.t_end)
        return self.x0 + s * x, np.where(done, 0.0, s * vel), np.where(done, 0.0, s * acc)

    def integral(self, t: np.ndarray) -> np.ndarray:
        """``int_{t0}^{t} (x - x0) dt`` in closed form (m s | rad s), for window averages."""
        t_acc, t_c, v_p = _trapezoid(self.target - self.x0, self.v_max, self.a_max)
        s = math.copysign(1.0, self.target - self.x0)
        a = self.a_max
        t2, t3 = t_acc + t_c, 2.0 * t_acc + t_c
        x1 = 0.5 * a * t_acc**2
        x2 = x1 + v_p * t_c
        X1 = a * t_acc**3 / 6.0
        X2 = X1 + x1 * t_c + 0.5 * v_p * t_c**2
        X3 = X2 + x2 * t_acc + 0.5 * v_p * t_acc**2 - a * t_acc**3 / 6.0
        d = x2 + v_p * t_acc - 0.5 * a * t_acc**2
        tau = np.maximum(np.asarray(t, dtype=float) - self.t0, 0.0)
        u2, u3 = tau - t_acc, tau - t2
        X = np.where(
            tau < t_acc,
            a * tau**3 / 6.0,
            np.where(
                tau < t2,
                X1 + x1 * u2 + 0.5 * v_p * u2**2,
                np.where(
                    tau < t3,
                    X2 + x2 * u3 + 0.5 * v_p * u3**2 - a * u3**3 / 6.0,
                    X3 + d * (tau - t3),
                ),
            ),
        )
        return s * X


@dataclass(frozen=True)
class JerkLimited:
    """Rest-to-rest move with limited velocity, acceleration and jerk.

    Built as the trapezoid averaged over a sliding window ``T_j = a_max / j_max`` (in closed
    form): the acceleration becomes a trapezoid with jerk ``j_max``, i.e. the 7-segment
    profile whenever the trapezoid holds ``a_max`` for at least ``T_j``; the move takes ``T_j``
    longer than the trapezoid.
    """

    target: float
    v_max: float
    a_max: float
    j_max: float
    x0: float = 0.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "target", "x0")
        positive(self, "v_max", "a_max", "j_max")
        non_negative(self, "t0")

    @property
    def T_j(self) -> float:
        return self.a_max / self.j_max

    @property
    def t_end(self) -> float:
        base = Trapezoid(self.target, self.v_max, self.a_max, self.x0, self.t0)
        return base.t_end + self.T_j

    def sample(self, t: np.ndarray) -> Samples:
        base = Trapezoid(self.target, self.v_max, self.a_max, self.x0, self.t0)
        t = np.asarray(t, dtype=float)
        T_j = self.T_j
        X_now, X_then = base.integral(t), base.integral(t - T_j)
        x_now, v_now, _ = base.sample(t)
        x_then, v_then, _ = base.sample(t - T_j)
        x = self.x0 + (X_now - X_then) / T_j
        return x, (x_now - x_then) / T_j, (v_now - v_then) / T_j


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude sin(2 pi f (t - t0) + phi)`` for ``t >= t0`` (m | rad, Hz, rad),
    held at its ``t0`` value before and, if ``cycles`` is given, after that many periods."""

    amplitude: float
    f: float
    offset: float = 0.0
    t0: float = 0.0
    phi: float = 0.0
    cycles: int | None = None

    def __post_init__(self) -> None:
        _finite(self, "amplitude", "offset", "phi")
        positive(self, "f")
        non_negative(self, "t0")
        if self.cycles is not None:
            require(isinstance(self.cycles, int) and self.cycles >= 1, self, "cycles", "int >= 1")

    @property
    def t_end(self) -> float:
        """End of the last cycle (one period if endless)."""
        return self.t0 + (self.cycles or 1) / self.f

    def sample(self, t: np.ndarray) -> Samples:
        w = 2.0 * math.pi * self.f
        tau = np.maximum(t - self.t0, 0.0)
        if self.cycles is not None:
            tau = np.minimum(tau, self.cycles / self.f)
        ph = w * tau + self.phi
        on = (t >= self.t0) & ((self.cycles is None) | (t < self.t_end))
        x = self.offset + self.amplitude * np.sin(ph)
        v = np.where(on, self.amplitude * w * np.cos(ph), 0.0)
        a = np.where(on, -self.amplitude * w * w * np.sin(ph), 0.0)
        return x, v, a

    @property
    def x0(self) -> float:
        """Position before ``t0``."""
        return self.offset + self.amplitude * math.sin(self.phi)


@dataclass(frozen=True)
class G01Moves:
    """A list of linear moves ``(position, feed)`` (m, m/s) from ``x0``, each a trapezoid
    with exact stop (G60) and acceleration ``a_max``, starting at ``t0``."""

    moves: tuple[tuple[float, float], ...]
    a_max: float
    x0: float = 0.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        require(len(self.moves) >= 1, self, "moves", "a non-empty list of (position, feed)")
        for pos, feed in self.moves:
            require(math.isfinite(pos) and feed > 0.0, self, "moves", "finite positions, feed > 0")
        positive(self, "a_max")
        non_negative(self, "t0")

    def _segments(self) -> list[Trapezoid]:
        segs = []
        x, t = self.x0, self.t0
        for pos, feed in self.moves:
            seg = Trapezoid(pos, feed, self.a_max, x, t)
            segs.append(seg)
            x, t = pos, seg.t_end
        return segs

    @property
    def t_end(self) -> float:
        return self._segments()[-1].t_end

    def sample(self, t: np.ndarray) -> Samples:
        t = np.asarray(t, dtype=float)
        x = np.full(t.shape, self.x0)
        v = np.zeros(t.shape)
        a = np.zeros(t.shape)
        for seg in self._segments():
            xs, vs, as_ = seg.sample(t)
            sel = t >= seg.t0
            x = np.where(sel, xs, x)
            v = np.where(sel, vs, v)
            a = np.where(sel, as_, a)
        return x, v, a


@dataclass(frozen=True)
class Sampled:
    """An arbitrary sampled setpoint, e.g. the set position of an uploaded trace.

    ``t`` strictly increasing (s), ``x`` positions (m | rad); linear interpolation in between,
    held beyond the ends. Velocity and acceleration (for feedforward) by finite differences.
    """

    t: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        x = np.asarray(self.x, dtype=float)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)
        ok = t.ndim == 1 and t.shape == x.shape and t.size >= 2
        require(ok, self, "x", "1-D with the same length as t, at least 2 samples")
        require(bool(np.all(np.isfinite(t)) and np.all(np.isfinite(x))), self, "x", "finite")
        require(bool(np.all(np.diff(t) > 0)), self, "t", "strictly increasing")

    @property
    def x0(self) -> float:
        return float(self.x[0])

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def sample(self, t: np.ndarray) -> Samples:
        x = np.interp(t, self.t, self.x)
        v_k = np.gradient(self.x, self.t)
        a_k = np.gradient(v_k, self.t)
        return x, np.interp(t, self.t, v_k), np.interp(t, self.t, a_k)


Profile = Step | Ramp | Triangle | Trapezoid | JerkLimited | Sine | G01Moves | Sampled


@dataclass(frozen=True)
class LoadTable:
    """Breakpoint table of an external load: piecewise-linear in time, held beyond the ends;
    repeat a time to make a step.

    ``at``: ``"motor"`` for a torque on the motor shaft (N m, as in the thesis's gantry test)
    or ``"load"`` for a force on the carriage (N) / torque on the table (N m).
    """

    t: tuple[float, ...]
    value: tuple[float, ...]
    at: str = "load"

    def __post_init__(self) -> None:
        require(len(self.t) == len(self.value) >= 1, self, "value", "as long as t, >= 1 entry")
        require(all(b >= a for a, b in zip(self.t, self.t[1:], strict=False)), self, "t", "sorted")
        require(all(math.isfinite(v) for v in (*self.t, *self.value)), self, "value", "finite")
        require(self.at in ("motor", "load"), self, "at", "'motor' or 'load'")

    @classmethod
    def steps(cls, times: tuple[float, ...], values: tuple[float, ...], at: str = "load"):
        """Piecewise-constant load: ``values[i]`` from ``times[i]`` on, zero before."""
        t: list[float] = [0.0]
        v: list[float] = [0.0]
        for ti, vi in zip(times, values, strict=True):
            t += [ti, ti]
            v += [v[-1], vi]
        return cls(tuple(t), tuple(v), at)
