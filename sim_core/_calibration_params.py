"""Fitted parameters of a calibration (for :mod:`sim_core.calibration`): their scaled values,
bounds and ties, and the motor and load inertia fitted as one (``J_total``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

_NON_NEGATIVE = ("F_c", "F_s", "sigma", "T_f", "B_M", "k_Td", "F_gw0", "mu_gw", "c_gw")
_BOUND = 10.0  # parameters may move within [1/10, 10] x their initial value (friction: [0, 10])

INERTIA = {"linear": ("J_M", "m_L"), "rotary": ("J_M", "J_L")}
"""Motor and load inertia of each axis kind; ``J_total`` is their sum at the motor."""

TOTAL = "J_total"


def inertia_gains(kind: str, initial: Mapping[str, float]) -> dict[str, float]:
    """``d J_total / d p`` of the inertia members: ``J_total = J_M + J_nut / i_belt^2 +
    m_L (lead / (2 pi i_belt))^2`` (linear, eq. 3-51..3-52: everything at the motor) or
    ``J_M + J_L / i_g^2`` (rotary)."""
    if kind == "linear":
        r = initial["lead"] / (2.0 * np.pi * initial["i_belt"])
        return {"J_M": 1.0, "m_L": r * r}
    return {"J_M": 1.0, "J_L": 1.0 / initial["i_g"] ** 2}


def total_inertia(kind: str, values: Mapping[str, float]) -> float:
    """Whole inertia at the motor, kg m^2 (:func:`inertia_gains`)."""
    g = inertia_gains(kind, values)
    fixed = values["J_nut"] / values["i_belt"] ** 2 if kind == "linear" else 0.0
    return fixed + sum(g[p] * values[p] for p in g)


def tied(initial: Mapping[str, float], values: Mapping[str, float]) -> dict[str, float]:
    """Overrides for ``values``; a fitted Coulomb level drags an unfitted Stribeck level
    along (keeping ``F_s / F_c``), a fitted one is kept ``>= F_c``."""
    out = dict(values)
    if "F_c" in out and "F_s" in initial:
        if "F_s" in out:
            out["F_s"] = max(out["F_s"], out["F_c"])
        elif initial["F_c"] > 0.0:
            out["F_s"] = out["F_c"] * initial["F_s"] / initial["F_c"]
        else:
            out["F_s"] = max(initial["F_s"], out["F_c"])
    return out


@dataclass(frozen=True)
class ParameterMap:
    """Fitted names and their scaled values ``u`` (1 at the start).

    ``p = u p_start``, except: with ``F_c`` and ``F_s`` fitted, ``u`` of ``F_s`` scales the
    ratio ``F_s / F_c`` (so ``F_s >= F_c`` is a box bound and a worn nut's common rise is one
    direction); ``J_total`` scales motor and load inertia together (their split kept as at
    the start) and is reported as the whole inertia at the motor.
    """

    names: tuple[str, ...]
    initial: Mapping[str, float] = field(repr=False)
    kind: str

    @property
    def members(self) -> tuple[str, ...]:
        return INERTIA[self.kind] if TOTAL in self.names else ()

    def start(self, name: str) -> float:
        return total_inertia(self.kind, self.initial) if name == TOTAL else self.initial[name]

    def flat(self, u: np.ndarray) -> dict[str, float]:
        """Flat parameter values (no tie) of ``u``."""
        v: dict[str, float] = {}
        for n, x in zip(self.names, u, strict=True):
            if n == TOTAL:
                v.update({m: float(x) * self.initial[m] for m in self.members})
            else:
                v[n] = float(x) * self.initial[n]
        if "F_c" in v and "F_s" in v:
            i = self.names.index("F_s")
            v["F_s"] = float(u[i] * self.initial["F_s"] / self.initial["F_c"] * v["F_c"])
        return v

    def overrides(self, u: np.ndarray) -> dict[str, float]:
        return tied(self.initial, self.flat(u))

    def values(self, u: np.ndarray) -> dict[str, float]:
        """SI values of the fitted names (``J_total`` the whole inertia, kg m^2)."""
        flat = self.flat(u)
        out = {n: flat[n] for n in self.names if n != TOTAL}
        if TOTAL in self.names:
            out[TOTAL] = total_inertia(self.kind, {**self.initial, **flat})
        return {n: out[n] for n in self.names}

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        """``d values / d u`` (carries a covariance from ``u`` to SI)."""
        G = np.diag([self._slope(n) for n in self.names])
        if "F_c" in self.names and "F_s" in self.names:
            i, c = self.names.index("F_s"), self.names.index("F_c")
            G[i, i] = self.initial["F_s"] * u[c]
            G[i, c] = u[i] * self.initial["F_s"]
        return G

    def _slope(self, n: str) -> float:
        if n != TOTAL:
            return self.initial[n]
        g = inertia_gains(self.kind, self.initial)
        return sum(g[m] * self.initial[m] for m in self.members)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box on ``u``: within ``[1/_BOUND, _BOUND]`` of the start (friction down to 0);
        ``F_s`` never below ``F_c``."""
        lo = np.array([0.0 if p in _NON_NEGATIVE else 1.0 / _BOUND for p in self.names])
        hi = np.full(len(self.names), _BOUND)
        if "F_s" in self.names and self.initial["F_s"] > 0.0:
            lo[self.names.index("F_s")] = self.initial["F_c"] / self.initial["F_s"]
        return lo, hi
