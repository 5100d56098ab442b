"""Where along the ballscrew AE comes from: record time mapped to nut position.

The thesis reads envelope peaks at ~80, 200 and 800 mm along the screw (Fig. 7-3); a record
taken over the stroke at constant feed maps time to position linearly, or through a paired
position trace when the feed is not constant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.ae.envelope import envelope_peaks


def nut_position(
    t_s: ArrayLike, *, x_start_m: float, direction: int, feed_m_s: float
) -> NDArray[np.float64]:
    """Nut position ``x_L = x_start + direction * feed * t`` at record times ``t_s``, m.

    Parameters
    ----------
    t_s
        Times from the record start (trigger), s.
    x_start_m
        Nut position at the record start, m.
    direction
        +1 or -1, the sense of travel (Y+ / Y-).
    feed_m_s
        Feed rate magnitude, m/s (``feed_mm_min / 60000``).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    if feed_m_s < 0:
        raise ValueError(f"feed_m_s is a magnitude, must be >= 0, got {feed_m_s}")
    return x_start_m + direction * feed_m_s * np.asarray(t_s, dtype=np.float64)


def nut_position_from_trace(
    t_s: ArrayLike, *, t_trace_s: ArrayLike, x_trace_m: ArrayLike
) -> NDArray[np.float64]:
    """Nut position at ``t_s`` interpolated linearly in a paired position trace, m.

    Parameters
    ----------
    t_s
        Times on the trace's clock, s.
    t_trace_s, x_trace_m
        Trace times (increasing), s, and positions, m.

    Raises
    ------
    ValueError
        If a time lies outside the trace (no extrapolation).
    """
    t = np.asarray(t_s, dtype=np.float64)
    tt = np.asarray(t_trace_s, dtype=np.float64)
    if t.size and (t.min() < tt[0] or t.max() > tt[-1]):
        raise ValueError(
            f"times {t.min()}..{t.max()} s lie outside the position trace {tt[0]}..{tt[-1]} s"
        )
    return np.interp(t, tt, np.asarray(x_trace_m, dtype=np.float64))


def envelope_peak_positions(
    env: ArrayLike,
    *,
    fs: float,
    x_start_m: float,
    direction: int,
    feed_m_s: float,
    envelope_step: int = 1,
    height: float | None = None,
    min_separation_s: float = 1e-3,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Envelope peaks of a record and the nut positions where they happened.

    Parameters
    ----------
    env
        Envelope, V, one value every ``envelope_step`` samples of the record.
    fs
        Sample rate of the record, Hz.
    x_start_m, direction, feed_m_s
        Nut position at the record start (m), sense of travel (+1/-1) and feed rate (m/s),
        as for :func:`nut_position`.
    envelope_step
        Record samples per envelope value (``AEFeatures.envelope_step``).
    height, min_separation_s
        As for :func:`~sim_core.ae.envelope.envelope_peaks` (V, s).

    Returns
    -------
    t_s : ndarray
        Peak times from the record start, s.
    x_m : ndarray
        Nut positions at the peaks, m.
    value_v : ndarray
        Envelope at the peaks, V.
    """
    t_s, value_v = envelope_peaks(
        env, fs=fs / envelope_step, height=height, min_separation_s=min_separation_s
    )
    x_m = nut_position(t_s, x_start_m=x_start_m, direction=direction, feed_m_s=feed_m_s)
    return t_s, x_m, value_v
