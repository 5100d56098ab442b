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
def _window_sums(y, mu):
    """``(sum y^2, sum |y|, sum d^2, sum d^3, sum d^4)`` with ``d = y - mu``, in float64.

    A function of its own: written inside the window loop of :func:`moments_pass`, the
    same loop did not vectorise (3x slower).
    """
    sq = ab = s2 = s3 = s4 = 0.0
    for i in range(y.size):
        v = np.float64(y[i])
        sq += v * v
        ab += abs(v)
        d = v - mu
        d2 = d * d
        s2 += d2
        s3 += d2 * d
        s4 += d2 * d2
    return sq, ab, s2, s3, s4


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
        win_sq, a1, a2, a3, a4 = _window_sums(y[lo:hi], mu)
        sum_sq += win_sq
        sum_abs += a1
        s2 += a2
        s3 += a3
        s4 += a4
        if k < rms_win.size:
            rms_win[k] = np.sqrt(win_sq / (hi - lo))
    y_max, y_min, max_step = extrema_pass(y)
    env = np.empty(n if yh.size == n else 0, dtype=y.dtype)
    for i in range(env.size):
        env[i] = np.sqrt(y[i] * y[i] + yh[i] * yh[i])
    return (
        sum_sq,
        sum_abs,
        s2 / n,
        s3 / n,
        s4 / n,
        y_max,
        y_min,
        max_step,
        rms_win,
        env,
    )


#: Independent maxima kept side by side so the extrema loop vectorises (16 float32 lanes).
_LANES = 16
#: Samples per block when scanning for the next threshold crossing (one max per block).
_SCAN = 64


# "nnan"/"ninf" as well: max/min need them to vectorise; callers check the record is finite
@njit(cache=True, fastmath=True)
def extrema_pass(y):
    """``(max y, min y, max |y_(i+1) - y_i|)`` of a finite record (V), in lane-blocked loops."""
    n = y.size
    top = np.full(_LANES, y[0])
    bottom = np.full(_LANES, y[0])
    jump = np.zeros(_LANES, dtype=y.dtype)
    blocks = (n - 1) // _LANES
    for b in range(blocks):
        base = 1 + b * _LANES
        for j in range(_LANES):
            v = y[base + j]
            top[j] = max(top[j], v)
            bottom[j] = min(bottom[j], v)
            jump[j] = max(jump[j], abs(v - y[base + j - 1]))
    y_max = top.max()
    y_min = bottom.min()
    max_step = jump.max()
    for i in range(1 + blocks * _LANES, n):
        v = y[i]
        y_max = max(y_max, v)
        y_min = min(y_min, v)
        max_step = max(max_step, abs(v - y[i - 1]))
    return float(y_max), float(y_min), float(max_step)


@njit(cache=True, fastmath=True)
def quiet_until(y, j, threshold):
    """The first block start ``>= j`` (blocks of ``_SCAN`` samples) that may hold a sample
    with ``|y| >= threshold``; the rest after the last whole block is left to the caller."""
    n = y.size
    # compare in the samples' precision, with the threshold rounded down: never skip a crossing
    t = y.dtype.type(threshold)
    if t > threshold:
        t = np.nextafter(t, y.dtype.type(-np.inf))
    while j + _SCAN <= n:
        crosses = False
        for k in range(_SCAN):
            crosses = crosses | (abs(y[j + k]) >= t)  # an OR reduction vectorises; max did not
        if crosses:
            return j
        j += _SCAN
    return j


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
    i = 0
    while i < n:
        if not in_hit:
            # a quiet stretch: jump over the lockout, then over blocks with no crossing
            j = quiet_until(y, max(i, locked_until + 1), threshold)
            if j >= n:
                break
            if j > i:
                i = j
                prev = float(y[i - 1])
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
        i += 1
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


@njit(cache=True, fastmath=_FASTMATH)
def _power_sum(spec):
    """``sum |X_k|^2`` in float64 (its own function so the loop vectorises, see above)."""
    acc = 0.0
    for k in range(spec.size):
        re = np.float64(spec[k].real)
        im = np.float64(spec[k].imag)
        acc += re * re + im * im
    return acc


@njit(cache=True, fastmath=_FASTMATH)
def band_power_pass(spec, bin_edges, nf):
    """``sum_k w_k |X_k|^2`` over the ``rfft`` bins ``bin_edges[b] <= k < bin_edges[b + 1]``.

    ``w_k = 2`` except at 0 Hz and at ``fs / 2`` (bin ``nf / 2``), where it is 1.
    """
    out = np.zeros(bin_edges.size - 1, dtype=np.float64)
    for b in range(out.size):
        out[b] = 2.0 * _power_sum(spec[bin_edges[b] : bin_edges[b + 1]])
    # 0 Hz and fs / 2 have no mirror image: weight 1, not 2
    for b in range(out.size):
        for k in (0, nf // 2 if nf % 2 == 0 else -1):
            if bin_edges[b] <= k < bin_edges[b + 1]:
                re = np.float64(spec[k].real)
                im = np.float64(spec[k].imag)
                out[b] -= re * re + im * im
    return out


@njit(cache=True, fastmath=_FASTMATH)
def gain_pass(spec, gain, out, out_hilbert):
    """``out = gain spec`` and (if ``out_hilbert.size``) ``out_hilbert = -j gain spec``.

    With ``spec`` the ``rfft`` of a record, ``-j`` on the non-negative frequencies turns
    the filtered spectrum into that of its Hilbert transform; one pass writes both.
    """
    with_hilbert = out_hilbert.size == out.size
    for k in range(spec.size):
        re = spec[k].real * gain[k]
        im = spec[k].imag * gain[k]
        out[k] = complex(re, im)
        if with_hilbert:
            out_hilbert[k] = complex(im, -re)
