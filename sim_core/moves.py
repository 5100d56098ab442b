"""Positioning quality of the moves of a trace: settling, overshoot, stop and reversal errors.

The set position is cut into moves, stops and reversals; the actual position (measured or
modelled) is scored against it the way a machine's acceptance test would (SI: m | rad, s).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

STOP_LIMIT_FINE = {"linear": 1e-5, "rotary": math.radians(0.01)}
"""Default settling band of :func:`sim_core.residuals.compare`, m | rad: the SINUMERIK
"exact stop fine" window (MD36010 STOP_LIMIT_FINE, factory value 0.01 mm / 0.01 deg)."""

STOP_MIN_S = 0.01
"""Shortest setpoint rest counted as a stop, s; shorter rests are passed through (a direct
reversal of a sine or triangle rests for a sample or two)."""


def trace_arrays(t: Any, x: Any, name: str = "x_ref") -> tuple[np.ndarray, np.ndarray]:
    """``t`` and ``x`` as float arrays, checked: 1-D, same shape, finite, ``t`` increasing."""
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

    Parameters
    ----------
    t : ndarray
        Time stamps, s, strictly increasing.
    x_ref : ndarray
        Set position at ``t``, m | rad.
    x : ndarray
        Actual position at ``t`` (measured or modelled), m | rad.
    v_tol : float, optional
        Setpoint speed above which it moves, m/s | rad/s; default 1e-4 of its peak speed
        (an NC setpoint at rest is exactly constant).
    band : float, optional
        Settling band, m | rad; default 2 % of each move's distance.

    The setpoint is cut into moves where its speed (forward difference) exceeds ``v_tol``
    in one direction; a setpoint rest of at least
    ``STOP_MIN_S`` after a move is a *stop*, a change of direction is a *reversal*.

    Per move followed by a stop, with target ``x_T`` (setpoint at the stop), direction ``d``
    and the stop window ``[t_stop, t_next]`` (setpoint at rest):

    * ``overshoot = max(0, max d (x - x_T))`` over the window, and ``overshoot_pct`` of the
      move distance;
    * ``settling_time``: from ``t_stop`` until ``|x - x_T| <= band`` for the rest of the
      window (interpolated between samples); NaN (and ``settled`` False) if never.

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
    t, x_ref = trace_arrays(t, x_ref)
    _, x = trace_arrays(t, x, "x")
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
        "summary": move_summary(moves, stops, reversals),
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


def move_summary(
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
