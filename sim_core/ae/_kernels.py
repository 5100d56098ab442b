"""Compiled hit detection and band powers of an AE record (numba); private.

Each kernel computes in one loop what the plain functions of :mod:`sim_core.ae.hits` and
:mod:`sim_core.ae.spectrum` define; ``tests/sim_core/test_ae_kernels.py`` holds them equal.
The passes over the whole record and its spectrum are in :mod:`sim_core.ae._passes`.
``NUMBA_DISABLE_JIT=1`` runs the same code as Python; ``kernel.py_func`` is the Python body.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Reassociation lets the sums vectorise; NaN/inf semantics are kept (no "nnan"/"ninf").
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


#: Samples per block when scanning for the next threshold crossing (one test per block);
#: the block extrema of :func:`sim_core.ae._passes.analytic_pass` are of the same blocks.
_SCAN = 64


@njit(cache=True, nogil=True)
def _rounded_down(y, threshold):
    """``threshold`` in the samples' precision, rounded down: a compare never skips a crossing."""
    t = y.dtype.type(threshold)
    if t > threshold:
        t = np.nextafter(t, y.dtype.type(-np.inf))
    return t


@njit(cache=True, fastmath=True, nogil=True)
def quiet_until(y, j, threshold):
    """The first block start ``>= j`` (blocks of ``_SCAN`` samples) that may hold a sample
    with ``|y| >= threshold``; the rest after the last whole block is left to the caller."""
    n = y.size
    t = _rounded_down(y, threshold)
    while j + _SCAN <= n:
        crosses = False
        for k in range(_SCAN):
            crosses = crosses | (abs(y[j + k]) >= t)  # an OR reduction vectorises; max did not
        if crosses:
            return j
        j += _SCAN
    return j


@njit(cache=True, nogil=True)
def _quiet_block(top, bottom, b, t):
    """Block ``b`` holds no sample with ``|y| >= t`` (``t`` in the samples' precision)."""
    return top[b] < t and bottom[b] > -t


@njit(cache=True, nogil=True)
def quiet_blocks_until(top, bottom, j, threshold, n):
    """:func:`quiet_until` from the block extrema ``top``/``bottom`` of the ``_SCAN``-sample
    blocks of a record of ``n`` samples, without reading the samples: ``j`` if its block may
    hold a crossing, else the start of the next block that may (``n`` if none does)."""
    t = _rounded_down(top, threshold)
    b = j // _SCAN
    while b < top.size and _quiet_block(top, bottom, b, t):
        b += 1
        j = b * _SCAN
    return min(j, n)


@njit(cache=True, fastmath={"reassoc", "contract", "nsz", "arcp"}, nogil=True)
def _block_sums(y):
    """``(sum y^2, sum |y|)`` in float64."""
    sq = ab = 0.0
    for i in range(y.size):
        v = np.float64(y[i])
        sq += v * v
        ab += abs(v)
    return sq, ab


@njit(cache=True, nogil=True)
def hits_pass(y, threshold, hdt, hlt, top=None, bottom=None):
    """Hits by threshold with hit-definition ``hdt`` and lockout ``hlt`` (both in samples).

    The same rules as :func:`sim_core.ae.hits.detect_hits` (see that module's docstring).
    With ``top``/``bottom``, the largest and smallest sample of every ``_SCAN``-sample
    block (:func:`sim_core.ae._passes.analytic_pass`), blocks without a crossing are passed
    over as a whole, outside a hit and inside one; the result is the same.

    Returns
    -------
    tuple of arrays
        ``(start, stop, peak, counts, counts_to_peak, sum_sq, sum_abs)`` per hit; indices into
        ``y``, counts, ``sum y^2`` (V^2) and ``sum |y|`` (V) from first to last crossing.
    """
    n = y.size
    t_blk = _rounded_down(y, threshold)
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
            j = max(i, locked_until + 1)
            if top is None:  # numba compiles only the branch that the arguments take
                j = quiet_until(y, j, threshold)
            else:
                j = quiet_blocks_until(top, bottom, j, threshold, n)
            if j >= n:
                break
            if j > i:
                i = j
                prev = np.float64(y[i - 1])
        # nested, not one condition: numba drops an "if top is not None" branch it need not type
        elif i % _SCAN == 0 and i - last <= hdt:  # noqa: SIM102
            if top is not None:  # noqa: SIM102
                if _quiet_block(top, bottom, i // _SCAN, t_blk):
                    # a block without a crossing inside a hit: the hit ends in it (the first
                    # sample past the hit-definition time), or it adds to the pending sums
                    end = min(i + _SCAN, n)
                    if last + hdt + 1 < end:
                        i = last + hdt + 1
                    else:
                        sq_blk, ab_blk = _block_sums(y[i:end])
                        pend_sq += sq_blk
                        pend_ab += ab_blk
                        i = end
                    prev = np.float64(y[i - 1])
                    continue
        v = np.float64(y[i])  # float() would keep float32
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


@njit(cache=True, nogil=True)
def hit_table(y, threshold, hdt, hlt, top, bottom, fs):
    """:func:`hits_pass` with block extrema, as the columns of :class:`~sim_core.ae.Hits`.

    Returns
    -------
    ints : ndarray, shape (5, n_hits)
        ``start, stop, peak, counts, counts_to_peak``.
    floats : ndarray, shape (6, n_hits)
        ``arrival_s, amplitude_v, rise_time_s, duration_s, energy, signal_strength`` (s, V,
        s, s, V^2 s, V s). Two arrays instead of eleven: each array numba hands back to
        Python costs ~2 us.
    """
    start, stop, peak, cnt, cnt_pk, sq, ab = hits_pass(y, threshold, hdt, hlt, top, bottom)
    k = start.size
    ints = np.empty((5, k), dtype=np.int64)
    floats = np.empty((6, k), dtype=np.float64)
    for h in range(k):
        ints[0, h] = start[h]
        ints[1, h] = stop[h]
        ints[2, h] = peak[h]
        ints[3, h] = cnt[h]
        ints[4, h] = cnt_pk[h]
        floats[0, h] = start[h] / fs
        floats[1, h] = abs(np.float64(y[peak[h]]))
        floats[2, h] = (peak[h] - start[h]) / fs
        floats[3, h] = (stop[h] - start[h]) / fs
        floats[4, h] = sq[h] / fs
        floats[5, h] = ab[h] / fs
    return ints, floats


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
