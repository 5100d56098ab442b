"""Compiled single passes over an AE record (numba); private.

Each kernel computes in one loop what the plain functions of :mod:`sim_core.ae.statistics`
and :mod:`sim_core.ae.hits` define; ``tests/sim_core/test_ae_kernels.py`` holds them equal.
``NUMBA_DISABLE_JIT=1`` runs the same code as Python; ``kernel.py_func`` is the Python body.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Reassociation lets the sums vectorise; NaN/inf semantics are kept (no "nnan"/"ninf").
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@njit(cache=True, fastmath=_FASTMATH)
def moments_pass(y, yh, mu, w):
    """Sums for the record statistics, windowed RMS and (if ``yh.size``) the envelope.

    Parameters
    ----------
    y : 1-D float array
        Samples, V.
    yh : 1-D float array
        Hilbert transform of ``y`` (same length), V, or an empty array for no envelope.
    mu : float
        Mean of ``y``, V (central moments are summed about it).
    w : int
        Samples per RMS window.

    Returns
    -------
    tuple
        ``(sum_sq, sum_abs, m2, m3, m4, y_max, y_min, max_step, rms_windows, envelope)``
        with ``sum_sq = sum y^2`` (V^2), ``sum_abs = sum |y|`` (V), the central moments
        ``m_k = (1/N) sum (y - mu)^k``, ``max_step = max |y_(i+1) - y_i|`` (V), the RMS per
        window (V) and ``sqrt(y^2 + yh^2)`` (V).
    """
    n = y.size
    n_full = n // w
    rest = n - n_full * w
    keep_rest = rest > 0 and (rest >= (w + 1) // 2 or n_full == 0)
    rms_win = np.empty(n_full + (1 if keep_rest else 0), dtype=np.float64)
    # three loops, each simple enough for LLVM to vectorise (the sums need "reassoc")
    sum_sq = 0.0
    sum_abs = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    for k in range(n_full + 1):
        lo = k * w
        hi = min(lo + w, n)
        win_sq = 0.0
        for i in range(lo, hi):
            v = np.float64(y[i])
            win_sq += v * v
            sum_abs += abs(v)
            d = v - mu
            d2 = d * d
            s2 += d2
            s3 += d2 * d
            s4 += d2 * d2
        sum_sq += win_sq
        if k < rms_win.size:
            rms_win[k] = np.sqrt(win_sq / (hi - lo))
    y_max = y[0]
    y_min = y[0]
    max_step = y.dtype.type(0.0)
    for i in range(1, n):
        v = y[i]
        y_max = v if v > y_max else y_max
        y_min = v if v < y_min else y_min
        step = abs(v - y[i - 1])
        max_step = step if step > max_step else max_step
    env = np.empty(n if yh.size == n else 0, dtype=y.dtype)
    for i in range(env.size):
        env[i] = np.sqrt(y[i] * y[i] + yh[i] * yh[i])
    return (
        sum_sq,
        sum_abs,
        s2 / n,
        s3 / n,
        s4 / n,
        float(y_max),
        float(y_min),
        float(max_step),
        rms_win,
        env,
    )


@njit(cache=True)
def hits_pass(y, threshold, hdt, hlt):
    """Hits by threshold with hit-definition ``hdt`` and lockout ``hlt`` (both in samples).

    The same rules as :func:`sim_core.ae.hits.detect_hits` (see that module's docstring).

    Returns
    -------
    tuple of arrays
        ``(start, stop, peak, counts, counts_to_peak, sum_sq, sum_abs)`` per hit; indices into
        ``y``, counts, ``sum y^2`` (V^2) and ``sum |y|`` (V) from first to last crossing.
    """
    n = y.size
    cap = n // (hdt + 1) + 1
    start = np.empty(cap, dtype=np.int64)
    stop = np.empty(cap, dtype=np.int64)
    peak = np.empty(cap, dtype=np.int64)
    cnt = np.empty(cap, dtype=np.int64)
    cnt_pk = np.empty(cap, dtype=np.int64)
    e_sq = np.empty(cap, dtype=np.float64)
    e_abs = np.empty(cap, dtype=np.float64)
    n_hits = 0
    in_hit = False
    locked_until = -1
    first = last = i_pk = 0
    amp = sq = ab = pend_sq = pend_ab = 0.0
    c = c_pk = 0
    prev = -np.inf
    for i in range(n):
        v = float(y[i])
        av = abs(v)
        if in_hit and i - last > hdt:
            start[n_hits] = first
            stop[n_hits] = last
            peak[n_hits] = i_pk
            cnt[n_hits] = c
            cnt_pk[n_hits] = c_pk
            e_sq[n_hits] = sq
            e_abs[n_hits] = ab
            n_hits += 1
            in_hit = False
            locked_until = last + hdt + hlt
        crossing = av >= threshold
        if in_hit:
            pend_sq += v * v
            pend_ab += av
            if crossing:
                sq += pend_sq
                ab += pend_ab
                pend_sq = pend_ab = 0.0
                last = i
                if v >= threshold and prev < threshold:
                    c += 1
                if av > amp:
                    amp = av
                    i_pk = i
                    c_pk = c
        elif crossing and i > locked_until:
            in_hit = True
            first = last = i_pk = i
            amp = av
            sq = v * v
            ab = av
            pend_sq = pend_ab = 0.0
            c = 1 if (v >= threshold and prev < threshold) else 0
            c_pk = c
        prev = v
    if in_hit:
        start[n_hits] = first
        stop[n_hits] = last
        peak[n_hits] = i_pk
        cnt[n_hits] = c
        cnt_pk[n_hits] = c_pk
        e_sq[n_hits] = sq
        e_abs[n_hits] = ab
        n_hits += 1
    return (
        start[:n_hits],
        stop[:n_hits],
        peak[:n_hits],
        cnt[:n_hits],
        cnt_pk[:n_hits],
        e_sq[:n_hits],
        e_abs[:n_hits],
    )


@njit(cache=True)
def band_power_pass(spec, bin_edges, nf):
    """``sum_k w_k |X_k|^2`` over the ``rfft`` bins ``bin_edges[b] <= k < bin_edges[b + 1]``.

    ``w_k = 2`` except at 0 Hz and at ``fs / 2`` (bin ``nf / 2``), where it is 1.
    """
    out = np.zeros(bin_edges.size - 1, dtype=np.float64)
    for b in range(out.size):
        acc = 0.0
        for k in range(bin_edges[b], bin_edges[b + 1]):
            re = float(spec[k].real)
            im = float(spec[k].imag)
            acc += (1.0 if (k == 0 or 2 * k == nf) else 2.0) * (re * re + im * im)
        out[b] = acc
    return out
