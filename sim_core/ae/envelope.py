"""Envelope of an AE record and its peaks (thesis sec. 7.2: envelope analysis)."""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray


def envelope(x: ArrayLike) -> NDArray[np.float64]:
    """Magnitude of the analytic signal ``|x + j H{x}|`` (``scipy.signal.hilbert``), V.

    Pass the band-passed record: the thesis takes "the magnitude of an analytic signal of a
    band-pass-filtered signal" (sec. 7.2).
    """
    return np.abs(scipy.signal.hilbert(np.asarray(x, dtype=np.float64)))


def envelope_peaks(
    env: ArrayLike,
    *,
    fs: float,
    height: float | None = None,
    min_separation_s: float = 1e-3,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Peaks of an envelope above ``height``, at least ``min_separation_s`` apart.

    Parameters
    ----------
    env
        Envelope, V.
    fs
        Sample rate of ``env``, Hz.
    height
        Smallest peak, V; default: 3 times the median envelope (a noise baseline, the way
        the thesis reads peaks "above baseline level", sec. 7.3).
    min_separation_s
        Smallest time between two peaks, s.

    Returns
    -------
    t_s : ndarray
        Peak times from the record start, s.
    value_v : ndarray
        Envelope at the peaks, V.
    """
    e = np.asarray(env, dtype=np.float64)
    if height is None:
        height = 3.0 * float(np.median(e))
    distance = max(1, round(min_separation_s * fs))
    idx, _ = scipy.signal.find_peaks(e, height=height, distance=distance)
    return idx / fs, e[idx]
