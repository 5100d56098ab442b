"""Min/max-preserving downsampling for display.

A long signal is cut into ``max_points // 2`` buckets of equal sample count; each bucket
contributes its minimum and its maximum, in time order. Every peak and every dip of the
original survives, so a zoomed-out chart looks like the full signal (what a plain
decimation would lose), and the output never exceeds ``max_points`` samples.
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
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points}")
    n = y.size
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    size = np.diff(edges)
    # Pad every bucket to the longest with NaN-safe edge values, then arg-min/max at once.
    width = int(size.max())
    index = edges[:-1, None] + np.minimum(np.arange(width)[None, :], size[:, None] - 1)
    block = y[index]
    i_min = index[np.arange(buckets), np.argmin(block, axis=1)]
    i_max = index[np.arange(buckets), np.argmax(block, axis=1)]
    keep = np.sort(np.concatenate([i_min, i_max]))
    keep = keep[np.concatenate([[True], np.diff(keep) > 0])]  # a flat bucket: one sample
    return t[keep], y[keep]


def window(t: FloatArray, t_min: float | None, t_max: float | None) -> slice:
    """The index range of samples with ``t_min <= t <= t_max`` (open ends when None)."""
    lo = 0 if t_min is None else int(np.searchsorted(t, t_min, side="left"))
    hi = t.size if t_max is None else int(np.searchsorted(t, t_max, side="right"))
    return slice(max(lo - 1, 0), min(hi + 1, t.size))  # one sample beyond each edge
