"""Replay of traces longer than one simulation: windows that start at standstill.

:func:`~sim_core.residuals.replay` simulates at most ``MAX_DURATION_S`` (its arrays are
sized for it) and starts the model at rest. A long trace (an hour of machining) is cut at
standstills of the set position, where the real axis is at rest as well: each window is
replayed from rest at the measured position there and the results are joined. A window
boundary is the last sample of a standstill (at least ``min_rest_s`` without setpoint
motion), so the model has settled before it and starts at rest after it, as the machine
did. A stretch of more than one simulation without any standstill cannot be split this way
and is refused (a window starting in motion would show a start-up transient that the
machine never had).
"""

from __future__ import annotations

import numpy as np

from .control import SolverConfig
from .machines import Axis
from .moves import trace_arrays
from .residuals import replay
from .results import SimulationResult
from .simulation import MAX_DURATION_S

#: Shortest setpoint standstill a window may start from, s. Chosen because 0.2 s is several
#: position-loop time constants (1 / Kv ~ 30 ms on the GEISS axes): the axis has settled.
MIN_REST_S = 0.2
#: Setpoint steps below this count as standstill (m | rad per sample): an encoder count.
REST_STEP = 1e-7
#: Room left in each window for the replay's own settling time, s.
_MARGIN_S = 1.0
#: Longest window, s: a trace up to this long is one replay.
MAX_WINDOW_S = MAX_DURATION_S - _MARGIN_S


def split_at_rest(
    t: np.ndarray,
    x_ref: np.ndarray,
    *,
    max_window_s: float = MAX_WINDOW_S,
    min_rest_s: float = MIN_REST_S,
) -> list[int]:
    """Start indices of the windows (the first is 0), each window at most ``max_window_s``.

    Raises
    ------
    ValueError
        If some stretch longer than ``max_window_s`` has no standstill of ``min_rest_s``.
    """
    still = np.abs(np.diff(x_ref)) <= REST_STEP  # step i: from sample i to i + 1
    edges = np.diff(np.r_[0, still.astype(np.int8), 0])
    first, stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    # samples first..stop rest; stop is the last before motion resumes (if it does)
    long_enough = (t[stop] - t[first] >= min_rest_s) & (stop < t.size - 1) & (stop > 0)
    candidates = stop[long_enough].astype(np.int64)
    starts = [0]
    while t[-1] - t[starts[-1]] > max_window_s:
        limit = t[starts[-1]] + max_window_s
        ok = candidates[(candidates > starts[-1]) & (t[candidates] <= limit)]
        if ok.size == 0:
            raise ValueError(
                f"t: no setpoint standstill of {min_rest_s:g} s between t = "
                f"{t[starts[-1]]:.1f} s and {limit:.1f} s to start a replay window at; "
                f"a stretch of over {max_window_s:g} s in motion cannot be replayed"
            )
        starts.append(int(ok[-1]))
    return starts


def replay_long(
    axis: Axis,
    t: np.ndarray,
    x_ref: np.ndarray,
    *,
    x_meas: np.ndarray | None = None,
    solver: SolverConfig | None = None,
) -> SimulationResult:
    """:func:`~sim_core.residuals.replay` of a trace of any length, window by window.

    Parameters
    ----------
    axis, t, x_ref, solver
        As for :func:`~sim_core.residuals.replay` (``t`` s, ``x_ref`` m | rad).
    x_meas
        The measured load position at every ``t`` (m | rad): each window starts at rest
        there; default the setpoint.

    Returns
    -------
    SimulationResult
        On the trace's ``t``, the windows' results joined.
    """
    t, x_ref = trace_arrays(t, x_ref)
    starts = split_at_rest(t, x_ref)
    ends = [*starts[1:], t.size]
    parts = []
    for a, b in zip(starts, ends, strict=True):
        x0 = None if x_meas is None else float(x_meas[a])
        stop = b + 1 if b < t.size else b  # one sample of overlap: the next window's start
        res = replay(axis, t[a:stop], x_ref[a:stop], x_start=x0, solver=solver)
        parts.append(res.data[: b - a])
    return SimulationResult(t=t, data=np.concatenate(parts), axes=res.axes, kinds=res.kinds)
