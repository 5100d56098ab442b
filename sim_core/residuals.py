"""Model-referenced residuals: replay a recorded setpoint, compare, score the moves (ch. 5, 9).

The residual ``r = measured - model`` of a signal is the axis's health signal (SPEC sec. 3).
:func:`replay` drives the reference model with the set position of a trace, on the trace's
own time grid; :func:`compare` forms the residuals of every measured signal and scores them
with :func:`residual_metrics` and :func:`move_metrics`. Everything is SI (m | rad, s, A, N m).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._kernel import SIGNALS
from .control import SolverConfig
from .machines import Axis
from .profiles import LoadTable, Sampled
from .results import SimulationResult
from .simulation import MAX_DURATION_S, simulate

STOP_LIMIT_FINE = {"linear": 1e-5, "rotary": math.radians(0.01)}
"""Default settling band of :func:`compare`, m | rad: the SINUMERIK "exact stop fine" window
(MD36010 STOP_LIMIT_FINE, factory value 0.01 mm / 0.01 deg)."""

STOP_MIN_S = 0.01
"""Shortest setpoint rest counted as a stop, s; shorter rests are passed through (a direct
reversal of a sine or triangle rests for a sample or two)."""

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
_POSITION_RATE = ("x_ref", "e")
_SPEED_RATE = ("w_ref", "tau_ref", "w_meas")
_CURRENT_RATE = ("u_d", "u_q")


def _trace_arrays(t: Any, x: Any, name: str = "x_ref") -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t: a 1-D time grid of at least 2 samples is required, got {t.shape}")
    if x.shape != t.shape:
        raise ValueError(f"{name}: shape {x.shape} differs from t {t.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ValueError("t: must be finite and strictly increasing")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: non-finite sample at t = {t[~np.isfinite(x)][0]:g} s")
    return t, x


def replay(
    axis: Axis,
    t: np.ndarray,
    x_ref: np.ndarray,
    *,
    x_start: float | None = None,
    loads: Sequence[LoadTable] | None = None,
    solver: SolverConfig | None = None,
) -> SimulationResult:
    """Drive the model of ``axis`` with a recorded set position; results on the trace's grid.

    Parameters
    ----------
    axis : Axis
        The model, e.g. ``GEISS_AXES["X"]`` or a calibrated copy (``with_overrides``).
    t : ndarray
        Trace time stamps, s, strictly increasing; need not start at 0 (the model starts at
        ``t[0]``, at rest) and need not be uniform.
    x_ref : ndarray
        Set position at ``t`` (m | rad), interpolated linearly between samples.
    x_start : float, optional
        Load position at ``t[0]`` (m | rad), at rest; default ``x_ref[0]``. Pass the first
        measured position when the axis was not exactly on its setpoint.
    loads : sequence of LoadTable, optional
        External loads, times in s from ``t[0]``.
    solver : SolverConfig, optional
        Rates of the model; the recording period is chosen here (the trace's median step,
        at most one position-control period) and ``T_rec`` is ignored.

    Returns
    -------
    SimulationResult
        ``.t`` is the trace's ``t``; every signal resampled onto it. ``x_ref`` is the input
        itself; ``x_ref``/``e`` (position rate), ``w_ref``/``tau_ref``/``w_meas`` (speed
        rate) and ``u_d``/``u_q`` are aligned to the controller tick that computed them,
        so ``e = x_ref - x_meas`` holds at each stamp as in a SINUMERIK trace.

    Raises
    ------
    ValueError
        Bad grid or setpoint, or a trace longer than ``MAX_DURATION_S`` (split it).
    """
    t, x_ref = _trace_arrays(t, x_ref)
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
    x0 = float(x_ref[0]) if x_start is None else float(x_start)
    res = simulate(axis, Sampled(tau, x_ref), duration, x_start=x0, loads=loads, solver=cfg)
    stamp = res.t
    raw = res.data[:, 0, :]
    out = np.empty((t.size, 1, len(SIGNALS)))
    start = np.zeros(len(SIGNALS))  # at rest, springs relaxed, no current
    start[SIGNALS.index("x_L")] = start[SIGNALS.index("x_M")] = x0
    for i, name in enumerate(SIGNALS):
        if name in _POSITION_RATE or name in _SPEED_RATE:
            T_s = T_x if name in _POSITION_RATE else T_w
            tick = T_s * np.floor((stamp - T_c) / T_s + 1e-9)
            tick, first = np.unique(tick, return_index=True)
            out[:, 0, i] = np.interp(tau, tick, raw[first, i])
        else:
            when = stamp - T_c if name in _CURRENT_RATE else stamp
            out[:, 0, i] = np.interp(tau, np.r_[0.0, when], np.r_[start[i], raw[:, i]])
    out[:, 0, SIGNALS.index("x_ref")] = x_ref
    return SimulationResult(t=t, data=out, axes=res.axes, kinds=res.kinds)


def residual_metrics(r: np.ndarray) -> dict[str, float]:
    """Summary numbers of a residual ``r`` (same unit as ``r``); non-finite samples skipped.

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


def _runs(s: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of equal values: ``(value, first, last)`` index-inclusive."""
    edges = np.flatnonzero(np.diff(s)) + 1
    first = np.r_[0, edges]
    last = np.r_[edges - 1, s.size - 1]
    return [(int(s[a]), int(a), int(b)) for a, b in zip(first, last, strict=True)]


def _segments(t: np.ndarray, x_ref: np.ndarray, v_tol: float) -> list[tuple[int, int, int]]:
    """Moves of the setpoint ``(direction, first, last)``: runs of one direction of motion,
    with rests shorter than ``STOP_MIN_S`` between same-direction runs merged in."""
    v = np.empty_like(x_ref)
    v[:-1] = np.diff(x_ref) / np.diff(t)  # forward: a move starts at its start position
    v[-1] = v[-2]
    s = np.where(np.abs(v) > v_tol, np.sign(v), 0.0).astype(np.int64)
    moves: list[list[int]] = []
    for d, a, b in _runs(s):
        if d == 0:
            continue
        if moves and moves[-1][0] == d and t[a] - t[moves[-1][2]] <= STOP_MIN_S:
            moves[-1][2] = b
        else:
            moves.append([d, a, b])
    return [(d, a, b) for d, a, b in moves]


def _settling(t: np.ndarray, err: np.ndarray, band: float) -> float:
    """Time from ``t[0]`` until ``err`` enters ``band`` for good (linear between samples);
    NaN when it is still outside at the end."""
    out = np.flatnonzero(err > band)
    if out.size == 0:
        return 0.0
    k = int(out[-1])
    if k == err.size - 1:
        return math.nan
    frac = (err[k] - band) / (err[k] - err[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]) - t[0])


def move_metrics(
    t: np.ndarray,
    x_ref: np.ndarray,
    x: np.ndarray,
    *,
    v_tol: float | None = None,
    band: float | None = None,
) -> dict[str, Any]:
    """Positioning quality of every move of a trace (m | rad, s).

    The setpoint is cut into moves where its speed (forward difference) exceeds ``v_tol``
    (default 1e-4 of its peak speed) in one direction; a setpoint rest of at least
    ``STOP_MIN_S`` after a move is a *stop*, a change of direction is a *reversal*.

    Per move followed by a stop, with target ``x_T`` (setpoint at the stop), direction ``d``
    and the stop window ``[t_stop, t_next]`` (setpoint at rest):

    * ``overshoot = max(0, max d (x - x_T))`` over the window, and ``overshoot_pct`` of the
      move distance;
    * ``settling_time``: from ``t_stop`` until ``|x - x_T| <= band`` for the rest of the
      window (interpolated between samples); NaN (and ``settled`` False) if never.
      ``band`` default: 2 % of the move distance.

    Per stop: ``error`` = steady-state error ``mean(x_ref - x)`` over the last quarter of
    the window (the following-error sign), at time ``t`` (end of the window) and position
    ``x`` (the target). The rest before the first move is not a stop.

    Per reversal (directions ``d`` then ``-d``): ``error = d (x_ref_turn - x_turn)``, how far
    the actual turning point ``x_turn = d max(d x)`` falls short of the commanded one
    ``x_ref_turn = d max(d x_ref)``, both searched from the middle of the move before to the
    middle of the move after (negative: it went past); ``delay`` = time of the actual
    extremum minus that of the commanded one. Friction and lost motion make it grow.

    Returns
    -------
    dict
        ``moves``, ``stops``, ``reversals`` (lists of dicts) and ``summary``: counts,
        ``settling_time_max``/``_mean`` (settled moves), ``n_unsettled``,
        ``overshoot_max``, ``steady_state_error_max_abs``, ``reversal_error_max_abs``,
        ``reversal_error_mean`` (NaN when there is nothing to measure), plus the
        ``v_tol`` and ``band`` used (``band`` None when relative).
    """
    t, x_ref = _trace_arrays(t, x_ref)
    _, x = _trace_arrays(t, x, "x")
    v_peak = float(np.max(np.abs(np.diff(x_ref) / np.diff(t))))
    tol = 1e-4 * v_peak if v_tol is None else float(v_tol)
    if not tol > 0.0 and v_peak > 0.0:
        raise ValueError(f"v_tol = {v_tol!r}: must be > 0")
    segs = _segments(t, x_ref, tol) if v_peak > 0.0 else []
    n = t.size
    moves: list[dict[str, Any]] = []
    stops: list[dict[str, Any]] = []
    reversals: list[dict[str, Any]] = []
    for m, (d, a, b) in enumerate(segs):
        nxt = segs[m + 1][1] if m + 1 < len(segs) else n
        k0, k1 = b + 1, nxt - 1  # setpoint at rest between the moves
        target = float(x_ref[min(b + 1, n - 1)])
        dist = target - float(x_ref[a])
        move: dict[str, Any] = {
            "t_start": float(t[a]),
            "t_end": float(t[min(b + 1, n - 1)]),
            "x_start": float(x_ref[a]),
            "x_end": target,
            "distance": dist,
            "direction": d,
            "settling_time": math.nan,
            "settled": False,
            "overshoot": math.nan,
            "overshoot_pct": math.nan,
        }
        if k1 >= k0 and t[k1] - t[k0] >= STOP_MIN_S:
            w = slice(k0, k1 + 1)
            tgt = float(x_ref[k1])
            over = max(0.0, float(np.max(d * (x[w] - tgt))))
            bnd = 0.02 * abs(dist) if band is None else float(band)
            ts = _settling(t[w], np.abs(x[w] - tgt), bnd)
            move.update(
                settling_time=ts,
                settled=not math.isnan(ts),
                overshoot=over,
                overshoot_pct=100.0 * over / abs(dist) if dist else math.nan,
            )
            q = k1 + 1 - max(1, (k1 + 1 - k0) // 4)
            stops.append(
                {
                    "t": float(t[k1]),
                    "t_start": float(t[k0]),
                    "x": tgt,
                    "error": float(np.mean(x_ref[q : k1 + 1] - x[q : k1 + 1])),
                }
            )
        moves.append(move)
        if m + 1 < len(segs) and segs[m + 1][0] != d:
            lo, hi = (a + b) // 2, (segs[m + 1][1] + segs[m + 1][2]) // 2 + 1
            i_ref = lo + int(np.argmax(d * x_ref[lo:hi]))
            i_act = lo + int(np.argmax(d * x[lo:hi]))
            reversals.append(
                {
                    "t": float(t[i_ref]),
                    "x_ref": float(x_ref[i_ref]),
                    "x": float(x[i_act]),
                    "error": float(d * (x_ref[i_ref] - x[i_act])),
                    "delay": float(t[i_act] - t[i_ref]),
                }
            )
    return {
        "moves": moves,
        "stops": stops,
        "reversals": reversals,
        "summary": _move_summary(moves, stops, reversals),
        "v_tol": tol,
        "band": None if band is None else float(band),
    }


def _agg(values: list[float], how: str) -> float:
    v = np.array([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return math.nan
    if how == "mean":
        return float(np.mean(v))
    return float(np.max(np.abs(v) if how == "max_abs" else v))


def _move_summary(
    moves: list[dict[str, Any]], stops: list[dict[str, Any]], reversals: list[dict[str, Any]]
) -> dict[str, float]:
    judged = [m for m in moves if not math.isnan(m["overshoot"])]
    settle = [m["settling_time"] for m in judged]
    rev = [r["error"] for r in reversals]
    return {
        "n_moves": float(len(moves)),
        "n_stops": float(len(stops)),
        "n_reversals": float(len(reversals)),
        "n_unsettled": float(sum(not m["settled"] for m in judged)),
        "settling_time_max": _agg(settle, "max"),
        "settling_time_mean": _agg(settle, "mean"),
        "overshoot_max": _agg([m["overshoot"] for m in judged], "max"),
        "steady_state_error_max_abs": _agg([s["error"] for s in stops], "max_abs"),
        "reversal_error_max_abs": _agg(rev, "max_abs"),
        "reversal_error_mean": _agg(rev, "mean"),
    }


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

    def to_payload(self, max_points: int | None = None) -> dict[str, Any]:
        """A JSON-safe dict: units, metrics, move metrics (NaN as None); with ``max_points``
        also the signals decimated by an integer stride (keeping the last sample)."""
        col = 0 if self.kind == "linear" else 1
        out: dict[str, Any] = {
            "kind": self.kind,
            "signals": list(self.residuals),
            "units": {s: UNITS.get(s, ("SI", "SI"))[col] for s in self.residuals},
            "position_signal": self.position_signal,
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
    v_tol, band : float, optional
        Passed to :func:`move_metrics`; ``band`` default ``STOP_LIMIT_FINE`` of the axis kind.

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
        meas[name] = _trace_arrays(t, values, f"measured[{name!r}]")[1]
    same = model.t.shape == t.shape and bool(np.allclose(model.t, t, rtol=0.0, atol=1e-9))
    t_mod = _trace_arrays(model.t, model.t, "model.t")[0]

    def mod(name: str) -> np.ndarray:
        sig = model.signal(name)
        return np.asarray(sig if same else np.interp(t, t_mod, sig), dtype=float)

    x_ref = meas.pop("x_ref") if "x_ref" in meas else mod("x_ref")
    model_sig = {s: mod(s) for s in meas}
    residuals = {s: meas[s] - model_sig[s] for s in meas}
    metrics = {s: residual_metrics(r) for s, r in residuals.items()}
    kind = model.kinds[0]
    bnd = STOP_LIMIT_FINE[kind] if band is None else band
    pos = next((s for s in ("x_L", "x_M", "e") if s in meas), None)
    if pos is None:
        none: dict[str, Any] = {"moves": [], "stops": [], "reversals": []}
        none.update(summary=_move_summary([], [], []), v_tol=v_tol, band=bnd)
        mv_meas, mv_mod = none, dict(none)
    else:

        def position(sig: Mapping[str, np.ndarray]) -> np.ndarray:
            return x_ref - sig["e"] if pos == "e" else sig[pos]

        mv_meas = move_metrics(t, x_ref, position(meas), v_tol=v_tol, band=bnd)
        mv_mod = move_metrics(t, x_ref, position(model_sig), v_tol=v_tol, band=bnd)
    return Comparison(
        t=t,
        kind=kind,
        x_ref=x_ref,
        measured=meas,
        model=model_sig,
        residuals=residuals,
        metrics=metrics,
        moves_measured=mv_meas,
        moves_model=mv_mod,
        position_signal=pos,
    )
