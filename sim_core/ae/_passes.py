"""The two compiled passes of :func:`~sim_core.ae.features.compute_features` (numba); private.

- :func:`spectrum_pass`: one pass over the record's ``rfft``: the band powers, then the
  spectrum times the filter gain (in place), which the one inverse FFT turns into the
  analytic signal (or the filtered record).
- :func:`analytic_pass` / :func:`record_pass`: one pass over the analytic signal (or the
  filtered record) in chunks that stay in the cache: the filtered samples and the
  envelope written out, the sums behind every record statistic and the windowed RMS, the
  extrema, the largest step, and the extrema of every 64-sample block, which the hit
  detection (:func:`sim_core.ae._kernels.hits_pass`) uses to skip quiet blocks unread.

Each loop is its own small function over a slice starting at 0: numba's wrap-around
handling of negative indices and mixed reductions in one loop both stopped LLVM from
vectorising (measured 3-7x slower). Maxima and minima are taken on the samples' bit patterns
as integers, ordered like the floats (``_key``): float max/min reductions did not vectorise
with this numba (scalar ``maxss``), integer ones do. ``tests/sim_core/test_ae_passes.py``
holds every output equal to the plain functions of :mod:`~sim_core.ae.statistics`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim_core.ae._kernels import _SCAN

# Reassociation lets the sums vectorise; NaN/inf semantics are kept (no "nnan"/"ninf"), so
# a NaN sample makes the sums NaN and the caller's finiteness check sees it.
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}
#: Samples per block whose extrema the hit detection reads (its scan blocks).
BLOCK = _SCAN
#: Samples per chunk. Chosen so a chunk's arrays (complex64 signal 16 KiB; filtered samples,
#: envelope, steps 8 KiB each) stay in the core's cache (32 KiB L1, 512 KiB L2 here): only
#: the first loop over a chunk reads main memory.
CHUNK = 2048


@njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _power_scale(spec, gain):
    """``sum |X_k|^2`` (float64) of ``spec``, then ``spec *= gain`` (real gain)."""
    acc = 0.0
    for k in range(spec.size):
        re = spec[k].real
        im = spec[k].imag
        acc += np.float64(re) * np.float64(re) + np.float64(im) * np.float64(im)
        g = gain[k]
        spec[k] = complex(re * g, im * g)
    return acc


@njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _scale(spec, gain):
    for k in range(spec.size):
        g = gain[k]
        spec[k] = complex(spec[k].real * g, spec[k].imag * g)


@njit(cache=True, nogil=True, fastmath=_FASTMATH)
def spectrum_pass(spec, gain, bin_edges, nf):
    """Band powers of ``spec``, then ``spec *= gain``, in one pass.

    Parameters
    ----------
    spec : 1-D complex array
        ``rfft`` of ``nf`` samples (V); overwritten with ``gain * spec``.
    gain : 1-D float array
        Real gain per bin (same length).
    bin_edges : 1-D int array
        Bins ``bin_edges[b] <= k < bin_edges[b + 1]`` make band ``b``, as in
        :func:`sim_core.ae._kernels.band_power_pass`; empty for no bands.
    nf : int
        Transform length (its ``nf / 2`` bin has no mirror image).

    Returns
    -------
    ndarray
        ``sum_k w_k |X_k|^2`` per band, ``w_k = 2`` except 1 at 0 Hz and ``fs / 2``
        (:func:`~sim_core.ae._kernels.band_power_pass`, same order of operations).
    """
    n_bands = max(bin_edges.size - 1, 0)
    out = np.zeros(n_bands, dtype=np.float64)
    # 0 Hz and fs / 2 have no mirror image: weight 1, not 2 (read before the scaling)
    for b in range(n_bands):
        for k in (0, nf // 2 if nf % 2 == 0 else -1):
            if bin_edges[b] <= k < bin_edges[b + 1]:
                re = np.float64(spec[k].real)
                im = np.float64(spec[k].imag)
                out[b] -= re * re + im * im
    if n_bands == 0:
        _scale(spec, gain)
        return out
    first = bin_edges[0]
    last = bin_edges[n_bands]
    _scale(spec[:first], gain[:first])
    for b in range(n_bands):
        lo = bin_edges[b]
        hi = bin_edges[b + 1]
        out[b] += 2.0 * _power_scale(spec[lo:hi], gain[lo:hi])
    _scale(spec[last:], gain[last:])
    return out


@njit(cache=True, nogil=True, fastmath=True)
def _split(z, y, env):
    """``y = Re z``, ``env = |z|`` (the envelope)."""
    for i in range(y.size):
        re = z[i].real
        im = z[i].imag
        y[i] = re
        env[i] = np.sqrt(re * re + im * im)


@njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _sums(y):
    """``(sum y, sum y^2, sum |y|, sum y^3, sum y^4)`` in float64."""
    s1 = s2 = ab = s3 = s4 = 0.0
    for i in range(y.size):
        v = np.float64(y[i])
        v2 = v * v
        s1 += v
        s2 += v2
        ab += abs(v)
        s3 += v2 * v
        s4 += v2 * v2
    return s1, s2, ab, s3, s4


@njit(cache=True, nogil=True, fastmath=True)
def _steps(cur, prev, out):
    """``out = |cur - prev|``."""
    for i in range(cur.size):
        out[i] = abs(cur[i] - prev[i])


@njit(cache=True, nogil=True)
def _key(bits, shift, mask):
    """Integer with the order of the float whose bit pattern is ``bits`` (not NaN); an
    involution: ``_key(_key(b)) == b``. Negative floats count down from the sign bit, so
    flipping their other bits turns them into negative integers in the right order."""
    return bits ^ ((bits >> shift) & mask)


@njit(cache=True, nogil=True)
def _max_bits(bits, start):
    """Largest of ``start`` and the integers ``bits`` (non-negative floats' bit patterns)."""
    top = start
    for i in range(bits.size):
        b = bits[i]
        top = b if b > top else top
    return top


@njit(cache=True, nogil=True)
def _block_extrema(bits, top, bottom, shift, mask):
    """Per ``BLOCK`` samples (bit patterns ``bits``): ``top``/``bottom`` = the bit patterns
    of their largest / smallest sample (the last block may be short)."""
    for b in range(top.size):
        seg = bits[b * BLOCK : min((b + 1) * BLOCK, bits.size)]
        hi = lo = _key(seg[0], shift, mask)
        for i in range(seg.size):
            k = _key(seg[i], shift, mask)
            hi = k if k > hi else hi
            lo = k if k < lo else lo
        top[b] = _key(hi, shift, mask)
        bottom[b] = _key(lo, shift, mask)


@njit(cache=True, nogil=True)
def _chunks(z, y, env, w, ints, shift, mask):
    """The pass of :func:`analytic_pass` (``z.size`` 0: over ``y`` as it is)."""
    n = y.size
    n_blocks = -(-n // BLOCK)
    y_bits = y.view(ints)
    top = np.empty(n_blocks, dtype=y.dtype)
    bottom = np.empty(n_blocks, dtype=y.dtype)
    top_bits = top.view(ints)
    bottom_bits = bottom.view(ints)
    steps = np.empty(CHUNK, dtype=y.dtype)
    steps_bits = steps.view(ints)
    win_sq = np.zeros(-(-n // w), dtype=np.float64)
    s1 = s2 = ab = s3 = s4 = 0.0
    step_bits = y_bits[0] & 0  # 0 of the integer type: the bits of +0.0
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        if z.size:
            _split(z[lo:hi], y[lo:hi], env[lo:hi])
        at = lo
        while at < hi:  # split at the RMS window boundaries
            k = at // w
            end = min(hi, (k + 1) * w)
            a1, a2, a3, a4, a5 = _sums(y[at:end])
            s1 += a1
            s2 += a2
            ab += a3
            s3 += a4
            s4 += a5
            win_sq[k] += a2
            at = end
        first = max(lo, 1)
        m = hi - first
        _steps(y[first:hi], y[first - 1 : hi - 1], steps[:m])
        step_bits = _max_bits(steps_bits[:m], step_bits)
        b0 = lo // BLOCK
        b1 = -(-hi // BLOCK)
        _block_extrema(y_bits[lo:hi], top_bits[b0:b1], bottom_bits[b0:b1], shift, mask)
    steps_bits[0] = step_bits
    y_max = top[0]
    y_min = bottom[0]
    for b in range(n_blocks):
        y_max = max(y_max, top[b])
        y_min = min(y_min, bottom[b])
    return (
        s1,
        s2,
        ab,
        s3,
        s4,
        _window_rms(win_sq, n, w),
        np.float64(y_max),
        np.float64(y_min),
        np.float64(steps[0]),
        top,
        bottom,
        env,
    )


@njit(cache=True, nogil=True)
def _window_rms(win_sq, n, w):
    """RMS per window from its sum of squares; the last, shorter window is kept when it
    holds at least half a window (or is the only one), as in ``statistics.rms_windowed``."""
    n_full = n // w
    rest = n - n_full * w
    keep_rest = rest > 0 and (rest >= (w + 1) // 2 or n_full == 0)
    out = np.empty(n_full + (1 if keep_rest else 0), dtype=np.float64)
    for k in range(n_full):
        out[k] = np.sqrt(win_sq[k] / w)
    if keep_rest:
        out[n_full] = np.sqrt(win_sq[n_full] / rest)
    return out


# the integer type of the samples' bit patterns, its sign-bit shift and the mask of the
# other bits (for _key); one entry per float size, so numba is never handed a type object
# from Python (typing one took ~50 us per call)
@njit(cache=True, nogil=True)
def _chunks32(z, y, env, w):
    return _chunks(z, y, env, w, np.int32, np.int32(31), np.int32(0x7FFFFFFF))


@njit(cache=True, nogil=True)
def _chunks64(z, y, env, w):
    return _chunks(z, y, env, w, np.int64, np.int64(63), np.int64(0x7FFFFFFFFFFFFFFF))


_ENTRY = {4: _chunks32, 8: _chunks64}


def analytic_pass(z, y, w):
    """One pass over the analytic signal ``z`` (V) of a record: everything its samples give.

    Parameters
    ----------
    z : 1-D complex array
        Analytic signal ``y + j H{y}``, V (complex64 or complex128); an empty array means
        ``y`` already holds the record and there is no envelope (:func:`record_pass`).
    y : 1-D float array, C-contiguous
        Receives ``Re z`` (the filtered record), V; same length as ``z`` when ``z`` is given.
    w : int
        Samples per RMS window.

    Returns
    -------
    tuple
        ``(s1, s2, sum_abs, s3, s4, rms_windows, y_max, y_min, max_step, block_max,
        block_min, env)``: ``s_k = sum y^k`` and ``sum_abs = sum |y|`` (float64), the RMS in
        each window of ``w`` samples (V; the rule of
        :func:`~sim_core.ae.statistics.rms_windowed`), the largest and smallest sample and
        ``max |y_(i+1) - y_i|`` (V), the largest and smallest sample of every ``BLOCK``
        samples (V), and the envelope ``|z|`` (V; empty without ``z``).
    """
    n = y.size
    if n < 1 or (z.size and z.size != n) or not y.flags.c_contiguous:
        raise ValueError(f"z ({z.size}) and y ({n}) must be equal, non-empty, contiguous")
    env = np.empty(n if z.size else 0, dtype=y.dtype)
    return _ENTRY[y.dtype.itemsize](z, y, env, w)


def record_pass(y, w):
    """:func:`analytic_pass` over a filtered record ``y`` (V) without an envelope."""
    return analytic_pass(np.zeros(0, dtype=np.result_type(y.dtype, np.complex64)), y, w)
