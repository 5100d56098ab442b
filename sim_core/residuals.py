"""Model-referenced residuals: replay a recorded setpoint, compare, score the moves (ch. 5, 9).

The residual ``r = measured - model`` of a signal is the axis's health signal (SPEC sec. 3).
:func:`replay` drives the reference model with the set position of a trace, on the trace's
own time grid; :func:`compare` forms the residuals of every measured signal and scores them
with :func:`residual_metrics` and :func:`~sim_core.moves.move_metrics` (re-exported here).
Everything is SI (m | rad, s, A, N m).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._kernel import SIGNALS
from .control import SolverConfig
from .machines import Axis, GantryParams
from .moves import STOP_LIMIT_FINE, move_metrics, move_summary, trace_arrays
from .profiles import LoadTable, Sampled
from .results import SimulationResult
from .simulation import MAX_DURATION_S, simulate

__all__ = [
    "STOP_LIMIT_FINE",
    "UNITS",
    "Comparison",
    "compare",
    "explained_metrics",
    "json_safe",
    "move_metrics",
    "replay",
    "residual_metrics",
]

UNITS = {
    "x_ref": ("m", "rad"),
    "x_L": ("m", "rad"),
    "x_M": ("m", "rad"),
    "e": ("m", "rad"),
    "v_L": ("m/s", "rad/s"),
    "w_M": ("rad/s", "rad/s"),
    "w_ref": ("rad/s", "rad/s"),
    "w_meas": ("rad/s", "rad/s"),
    "i_d": ("A", "A"),
    "i_q": ("A", "A"),
    "u_d": ("V", "V"),
    "u_q": ("V", "V"),
    "tau_M": ("N m", "N m"),
    "tau_ref": ("N m", "N m"),
    "F_f": ("N", "N m"),
    "tau_f": ("N m", "N m"),
    "F_a": ("N", "N m"),
    "F_c": ("N", "N m"),
}
"""SI unit of each signal, (linear axis, rotary axis)."""

# Signals the kernel computes at a controller tick and holds until the next one; they are
# recorded at the end of a later period, so replay moves them back to the tick they belong to.
# (``x_ref`` and ``e`` are recorded at their own time, like the states.)
_SPEED_RATE = ("w_ref", "tau_ref", "w_meas")
_CURRENT_RATE = ("u_d", "u_q")


def replay(
    axis: Axis | Sequence[Axis],
    t: np.ndarray,
    x_ref: np.ndarray,
    *,
    x_start: float | Sequence[float] | None = None,
    loads: Sequence[LoadTable] | None = None,
    solver: SolverConfig | None = None,
    gantry: GantryParams | None = None,
) -> SimulationResult:
    """Drive the model of ``axis`` with a recorded set position; results on the trace's grid.

    Parameters
    ----------
    axis : Axis or (Axis, Axis)
        The model, e.g. ``GEISS_AXES["X"]`` or a calibrated copy (``with_overrides``); a
        gantry's (master, slave) pair with ``gantry``: one setpoint drives both, the
        master's scale closes both loops, the beam couples the carriages.
    t : ndarray
        Trace time stamps, s, strictly increasing; need not start at 0 (the model starts at
        ``t[0]``, at rest) and need not be uniform.
    x_ref : ndarray
        Set position at ``t`` (m | rad), interpolated linearly between samples.
    x_start : float or sequence, optional
        Load position(s) at ``t[0]`` (m | rad), at rest; default ``x_ref[0]``. Pass the
        first measured position when the axis was not exactly on its setpoint.
    loads : sequence of LoadTable, optional
        External loads, times in s from ``t[0]``.
    solver : SolverConfig, optional
        Rates of the model; the recording period is chosen here (the trace's median step,
        at most one position-control period) and ``T_rec`` is ignored.
    gantry : GantryParams, optional
        The beam joining a (master, slave) pair given as ``axis``.

    Returns
    -------
    SimulationResult
        ``.t`` is the trace's ``t``; every signal resampled onto it. ``x_ref`` is the input
        itself; ``e = x_ref - x_meas`` at each stamp as in a SINUMERIK trace (the kernel
        records it at its own time, like the states); ``w_ref``/``tau_ref``/``w_meas``
        (speed rate) and ``u_d``/``u_q`` are aligned to the controller tick that computed
        them.

    Raises
    ------
    ValueError
        Bad grid or setpoint, or a trace longer than ``MAX_DURATION_S`` (split it).
    """
    t, x_ref = trace_arrays(t, x_ref)
    base = solver or SolverConfig()
    tau = t - t[0]
    dt = float(np.median(np.diff(tau)))
    n_dec = max(1, min(base.n_position, math.floor(dt / base.T_c + 1e-9)))
    T_rec = n_dec * base.T_c
    T_x, T_w, T_c = base.T_x, base.T_w, base.T_c
    duration = float(tau[-1]) + T_x + 2.0 * T_rec
    if duration > MAX_DURATION_S:
        raise ValueError(
            f"t: the trace spans {tau[-1]:.1f} s, longer than the {MAX_DURATION_S:g} s a replay "
            "accepts; split it into windows that start at rest"
        )
    cfg = SolverConfig(
        T_c=T_c,
        n_speed=base.n_speed,
        n_position=base.n_position,
        n_sub=base.n_sub,
        pwm=base.pwm,
        f_pwm=base.f_pwm,
        n_sub_pwm=base.n_sub_pwm,
        T_rec=T_rec,
    )
    axes = [axis] if isinstance(axis, Axis) else list(axis)
    if gantry is not None and len(axes) != 2:
        raise ValueError(f"gantry: replay a (master, slave) pair, got {len(axes)} axes")
    n = len(axes)
    x0 = np.broadcast_to(
        np.asarray(x_ref[0] if x_start is None else x_start, dtype=float), (n,)
    ).copy()
    res = simulate(
        axes,
        Sampled(tau, x_ref),
        duration,
        x_start=x0.tolist(),
        loads=loads,
        solver=cfg,
        check_travel=False,
        gantry=gantry,
        gantry_pair=(axes[0].name, axes[-1].name),
    )
    stamp = res.t
    out = np.empty((t.size, n, len(SIGNALS)))
    for a in range(n):
        raw = res.data[:, a, :]
        start = np.zeros(len(SIGNALS))  # at rest, springs relaxed, no current
        start[SIGNALS.index("x_L")] = start[SIGNALS.index("x_M")] = x0[a]
        start[SIGNALS.index("e")] = x_ref[0] - x0[a]
        for i, name in enumerate(SIGNALS):
            if name in _SPEED_RATE:
                tick = T_w * np.floor((stamp - T_c) / T_w + 1e-9)
                tick, first = np.unique(tick, return_index=True)
                out[:, a, i] = np.interp(tau, tick, raw[first, i])
            else:
                when = stamp - T_c if name in _CURRENT_RATE else stamp
                out[:, a, i] = np.interp(tau, np.r_[0.0, when], np.r_[start[i], raw[:, i]])
    out[:, :, SIGNALS.index("x_ref")] = x_ref[:, None]
    return SimulationResult(t=t, data=out, axes=res.axes, kinds=res.kinds, gantry=res.gantry)


def residual_metrics(r: np.ndarray) -> dict[str, float]:
    """Summary numbers of a residual ``r`` (same unit as ``r``); non-finite samples skipped.

    Parameters
    ----------
    r : ndarray
        Residual samples, e.g. ``measured - model`` of one signal (any shape, flattened).

    Notes
    -----

    ``rms = sqrt(mean(r^2))``, ``mean``, ``std`` (population, ``rms^2 = mean^2 + std^2``),
    ``max_abs = max|r|`` and ``p50``/``p95``/``p99`` the 50/95/99th percentiles of ``|r|``
    (linear interpolation between order statistics, numpy's default). All NaN when empty.

    Examples
    --------
    >>> m = residual_metrics(np.array([3.0, -4.0]))
    >>> m["rms"], m["mean"], m["max_abs"], m["p50"]
    (3.5355339059327378, -0.5, 4.0, 3.5)
    """
    r = np.asarray(r, dtype=float).ravel()
    r = r[np.isfinite(r)]
    keys = ("rms", "mean", "std", "max_abs", "p50", "p95", "p99")
    if r.size == 0:
        return dict.fromkeys(keys, math.nan)
    a = np.abs(r)
    p50, p95, p99 = np.percentile(a, [50.0, 95.0, 99.0])
    return {
        "rms": float(np.sqrt(np.mean(r * r))),
        "mean": float(np.mean(r)),
        "std": float(np.std(r)),
        "max_abs": float(a.max()),
        "p50": float(p50),
        "p95": float(p95),
        "p99": float(p99),
    }


_POSITIONS = ("x_L", "x_M")
"""Measured positions, in order of preference (linear scale, then motor encoder)."""


def explained_metrics(r: np.ndarray, q: np.ndarray) -> dict[str, float]:
    """:func:`residual_metrics` of ``r`` plus how much of the quantity ``q`` the model explains.

    ``measured_rms = sqrt(mean(q^2))`` and ``explained = 1 - rms(r)^2 / measured_rms^2``, the
    fraction of the quantity's mean square the model accounts for (1 = perfect, 0 = no better
    than predicting zero, negative = worse); NaN when ``q`` is identically zero.

    Examples
    --------
    >>> m = explained_metrics(np.array([0.1, -0.1]), np.array([1.0, -1.0]))
    >>> round(m["measured_rms"], 3), round(m["explained"], 3)
    (1.0, 0.99)
    """
    out = residual_metrics(r)
    q = np.asarray(q, dtype=float).ravel()
    q = q[np.isfinite(q)]
    ms = float(np.mean(q * q)) if q.size else math.nan
    out["measured_rms"] = math.sqrt(ms) if q.size else math.nan
    out["explained"] = 1.0 - out["rms"] ** 2 / ms if q.size and ms > 0.0 else math.nan
    return out


def _explained_quantity(name: str, measured: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """What a signal's residual is held against: a position in machine coordinates is not
    the quantity to explain, its deviation from the setpoint is; other signals themselves."""
    return x_ref - measured if name in _POSITIONS else measured


def json_safe(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays as Python numbers/lists and NaN/inf as None."""
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return [json_safe(v) for v in obj.tolist()]
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


@dataclass(frozen=True)
class Comparison:
    """Measured vs model on one trace grid ``t`` (s); every array SI, shape ``(n,)``.

    ``residuals[s] = measured[s] - model[s]`` with ``metrics[s]`` its
    :func:`residual_metrics`; ``moves_measured`` / ``moves_model`` the :func:`move_metrics`
    of the measured / model position ``position_signal`` against the setpoint ``x_ref``.
    """

    t: np.ndarray = field(repr=False)
    kind: str
    x_ref: np.ndarray = field(repr=False)
    measured: dict[str, np.ndarray] = field(repr=False)
    model: dict[str, np.ndarray] = field(repr=False)
    residuals: dict[str, np.ndarray] = field(repr=False)
    metrics: dict[str, dict[str, float]]
    moves_measured: dict[str, Any] = field(repr=False)
    moves_model: dict[str, Any] = field(repr=False)
    position_signal: str | None
    e_derived: bool = False

    def to_payload(self, max_points: int | None = None) -> dict[str, Any]:
        """A JSON-safe dict: units, metrics, move metrics (NaN as None); with ``max_points``
        also the signals decimated by an integer stride (keeping the last sample)."""
        col = 0 if self.kind == "linear" else 1
        out: dict[str, Any] = {
            "kind": self.kind,
            "signals": list(self.residuals),
            "units": {s: UNITS.get(s, ("SI", "SI"))[col] for s in self.residuals},
            "position_signal": self.position_signal,
            "e_derived": self.e_derived,
            "duration_s": float(self.t[-1] - self.t[0]),
            "n_samples": int(self.t.size),
            "metrics": self.metrics,
            "moves_measured": self.moves_measured,
            "moves_model": self.moves_model,
        }
        if max_points is not None:
            if max_points < 2:
                raise ValueError(f"max_points = {max_points}: must be >= 2")
            step = max(1, math.ceil((self.t.size - 1) / (max_points - 1)))
            idx = np.unique(np.r_[np.arange(0, self.t.size, step), self.t.size - 1])
            out["series"] = {
                "t": self.t[idx],
                "x_ref": self.x_ref[idx],
                "measured": {s: v[idx] for s, v in self.measured.items()},
                "model": {s: v[idx] for s, v in self.model.items()},
                "residual": {s: v[idx] for s, v in self.residuals.items()},
            }
        return dict(json_safe(out))


def compare(
    t: np.ndarray,
    measured: Mapping[str, np.ndarray],
    model: SimulationResult,
    *,
    v_tol: float | None = None,
    band: float | None = None,
) -> Comparison:
    """Residuals ``measured - model`` of every measured signal, with metrics and move scores.

    Parameters
    ----------
    t : ndarray
        Trace time stamps, s.
    measured : mapping
        Model signal names (``sim_core._kernel.SIGNALS``) to arrays on ``t``, SI: ``x_L``
        load position (linear scale), ``x_M`` motor-encoder position as load-equivalent
        (m | rad), ``e`` following error, ``v_L``, ``w_M``, ``i_q``, ``tau_M``... any subset.
        ``x_ref`` (optional) is the setpoint for the move scores; no residual is formed.
    model : SimulationResult
        Normally ``replay(axis, t, x_ref)``; resampled onto ``t`` if on another grid.
    v_tol : float, optional
        Setpoint speed threshold of :func:`~sim_core.moves.move_metrics`, m/s | rad/s.
    band : float, optional
        Settling band of the move scores, m | rad; default ``STOP_LIMIT_FINE`` of the axis
        kind (10 um, 0.01 deg), the in-position window a SINUMERIK waits for.

    Returns
    -------
    Comparison
        The move scores use the measured ``x_L``, else ``x_M``, else ``x_ref - e``, and the
        model's same signal (``position_signal``; None if no position was measured).
    """
    t = np.asarray(t, dtype=float)
    unknown = [s for s in measured if s not in SIGNALS]
    if unknown:
        raise ValueError(f"measured: unknown signals {unknown}; names are {', '.join(SIGNALS)}")
    meas: dict[str, np.ndarray] = {}
    for name, values in measured.items():
        meas[name] = trace_arrays(t, values, f"measured[{name!r}]")[1]
    same = model.t.shape == t.shape and bool(np.allclose(model.t, t, rtol=0.0, atol=1e-9))
    t_mod = trace_arrays(model.t, model.t, "model.t")[0]

    def mod(name: str) -> np.ndarray:
        sig = model.signal(name)
        return np.asarray(sig if same else np.interp(t, t_mod, sig), dtype=float)

    x_ref = meas.pop("x_ref") if "x_ref" in meas else mod("x_ref")
    model_sig = {s: mod(s) for s in meas}
    e_derived = "e" not in meas and any(p in meas for p in _POSITIONS)
    if e_derived:  # no following-error signal: setpoint minus actual position, both sides
        p = next(p for p in _POSITIONS if p in meas)
        meas["e"], model_sig["e"] = x_ref - meas[p], x_ref - model_sig[p]
    residuals = {s: meas[s] - model_sig[s] for s in meas}
    metrics = {
        s: explained_metrics(r, _explained_quantity(s, meas[s], x_ref))
        for s, r in residuals.items()
    }
    kind = model.kinds[0]
    bnd = STOP_LIMIT_FINE[kind] if band is None else band
    pos = next((s for s in ("x_L", "x_M", "e") if s in meas), None)
    if pos is None:
        none: dict[str, Any] = {"moves": [], "stops": [], "reversals": []}
        none.update(summary=move_summary([], [], []), v_tol=v_tol, band=bnd)
        mv_meas, mv_mod = none, dict(none)
    else:

        def position(sig: Mapping[str, np.ndarray]) -> np.ndarray:
            return x_ref - sig["e"] if pos == "e" else sig[pos]

        mv_meas = move_metrics(t, x_ref, position(meas), v_tol=v_tol, band=bnd)
        mv_mod = move_metrics(t, x_ref, position(model_sig), v_tol=v_tol, band=bnd)
    return Comparison(
        t=t,
        kind=kind,
        e_derived=e_derived,
        x_ref=x_ref,
        measured=meas,
        model=model_sig,
        residuals=residuals,
        metrics=metrics,
        moves_measured=mv_meas,
        moves_model=mv_mod,
        position_signal=pos,
    )
