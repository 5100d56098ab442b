"""Min/max-preserving downsampling for display.

A long signal is cut into ``max_points // 2`` buckets whose sample counts differ by at most
one (the samples left over are spread over the first buckets, not heaped on the last: a
last bucket of hundreds of samples drew as one long straight segment at the chart's right
edge); each bucket contributes its minimum and its maximum, in time order. Every peak and
every dip of the original survives, so a zoomed-out chart looks like the full signal (what
a plain decimation would lose), and the output never exceeds ``max_points`` samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[Any]  # any float dtype; returned as given


def minmax(t: FloatArray, y: FloatArray, max_points: int) -> tuple[FloatArray, FloatArray]:
    """Reduce ``(t, y)`` to at most ``max_points`` samples keeping each bucket's extremes.

    Parameters
    ----------
    t, y
        Sample times (increasing) and values, same shape (n,).
    max_points
        Upper bound on the returned length, >= 2.

    Returns
    -------
    t_out, y_out
        The kept samples, in time order; the input itself when it is short enough.
    """
    keep = minmax_indices(y, max_points)
    return (t, y) if keep.size == y.size else (t[keep], y[keep])


def minmax_indices(y: FloatArray, max_points: int) -> npt.NDArray[np.int64]:
    """The indices :func:`minmax` keeps, increasing (for a uniform grid: no time array)."""
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points}")
    n = y.size
    if n <= max_points:
        return np.arange(n, dtype=np.int64)
    buckets = max_points // 2
    # n = buckets * w + r: the first r buckets hold w + 1 samples, the others w; each part
    # is a strided view (no copy: a 50 MB record stays 50 MB).
    w, r = divmod(n, buckets)
    i_min: list[npt.NDArray[np.int64]] = []
    i_max: list[npt.NDArray[np.int64]] = []
    for first, width, count in ((0, w + 1, r), (r * (w + 1), w, buckets - r)):
        if count == 0:
            continue
        part = y[first : first + count * width].reshape(count, width)
        starts = first + np.arange(count, dtype=np.int64) * width
        i_min.append(starts + np.argmin(part, axis=1))
        i_max.append(starts + np.argmax(part, axis=1))
    keep = np.sort(np.concatenate(i_min + i_max))
    return keep[np.concatenate([[True], np.diff(keep) > 0])]  # a flat bucket: one sample


def window(t: FloatArray, t_min: float | None, t_max: float | None) -> slice:
    """The index range of samples with ``t_min <= t <= t_max`` (open ends when None)."""
    lo = 0 if t_min is None else int(np.searchsorted(t, t_min, side="left"))
    hi = t.size if t_max is None else int(np.searchsorted(t, t_max, side="right"))
    return slice(max(lo - 1, 0), min(hi + 1, t.size))  # one sample beyond each edge
