"""All features of one AE record in one call, at the speed of its two FFTs.

:func:`compute_features` gives the same values as composing the small functions of
:mod:`~sim_core.ae.statistics`, :mod:`~sim_core.ae.spectrum`, :mod:`~sim_core.ae.hits`
and :mod:`~sim_core.ae.envelope` on ``bandpass(x, method="fft")``; the tests hold them equal.

The work, per record: one real FFT; one pass over its spectrum (band energies, and the
spectrum times the filter gain into the one-sided spectrum of the analytic signal); one
inverse complex FFT, whose real part is the band-passed record and imaginary part its
Hilbert transform, so ``|.|`` is the envelope; one pass over that (every statistic, the
windowed RMS, the envelope, block extrema); the hit detection, which reads only the blocks
that hold a threshold crossing (:mod:`~sim_core.ae._passes`, :mod:`~sim_core.ae._kernels`).

The filter is the zero-phase Butterworth band-pass of :mod:`~sim_core.ae.filters`: the
spectrum is multiplied by its exact gain ``|H(f)|^2`` (``zero_phase_gain``), which is what
``sosfiltfilt`` applies, with zero phase, as it does. What is equal to ``sosfiltfilt``: the
gain and the phase at every frequency, so the filtered record away from its ends (to 1e-6
of its standard deviation, ``tests/sim_core/test_ae_filters.py``). What is not: the first
and last few impulse-response lengths (~400 us for the 50 kHz edge): ``sosfiltfilt`` pads
the record by odd reflection, the FFT filter is circular (the record is zero-padded to a
fast length when it is not one), so the two ends influence each other there. Statistics
over the whole record differ by that much: on the 131 ms records of
``benchmarks/ae_speed.py``, which prints the differences, RMS by < 4e-5, kurtosis by
< 1.3e-4 (relative), the filtered record 1 ms from its ends by < 5e-6 of its standard
deviation, the envelope there by < 2.1e-3 of it (the Hilbert transform's 1/t kernel carries
the ends' difference inwards), and the hits are the same.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, DTypeLike, NDArray

from sim_core.ae import _fft, _kernels, _passes
from sim_core.ae.filters import BAND_HZ, ORDER, effective_band, zero_phase_gain
from sim_core.ae.hits import HDT_S, HLT_S, Hits, empty_hits
from sim_core.ae.results import AEFeatures
from sim_core.ae.spectrum import (
    BAND_WIDTH_HZ,
    band_bins,
    band_edges,
    band_energies_from_rfft,
    fft_length,
)
from sim_core.ae.statistics import EU_V2S, V_REF_DB_AE, em_spike_windows, window_samples


class _Setup(NamedTuple):
    """What depends only on the record's length and the options: computed once, cached."""

    n_fft: int
    gain: NDArray[np.floating]
    bins: NDArray[np.int64]
    band_edges_hz: NDArray[np.float64]


_NO_BINS = np.zeros(0, dtype=np.int64)


@lru_cache(maxsize=64)
def _setup(
    n: int,
    fs: float,
    lo: float | None,
    hi: float | None,
    order: int,
    width_hz: float,
    dtype: str,
    step: int,
    analytic: bool,
) -> _Setup:
    nf = fft_length(n)
    if n == nf and n % step == 0:
        n_fft = n
    else:  # zero-padded to a fast length that the envelope step divides
        n_fft = step * scipy.fft.next_fast_len(-(-n // step), real=step == 1)
    if lo is None and hi is None:  # no filter asked for
        g = np.ones(n_fft // 2 + 1, dtype=dtype)
    else:
        g = zero_phase_gain(n_fft, fs, lo, hi, order).astype(dtype)
    # H{y} needs the gain without its DC and Nyquist bins (their sign is undefined)
    g[0] = 0.0
    if n_fft % 2 == 0:
        g[-1] = 0.0
    # the inverse FFTs of _fft are unnormalised; the analytic signal's spectrum is 2 Y(f)
    g *= (2.0 if analytic else 1.0) / n_fft
    bins = band_bins(fs, nf, nf // 2 + 1, width_hz, remove_mean=True) if n_fft == nf else _NO_BINS
    for a in (g, bins):
        a.setflags(write=False)
    return _Setup(n_fft, g, bins, band_edges(fs, width_hz))


def compute_features(
    x: ArrayLike,
    fs: float,
    *,
    band_hz: tuple[float | None, float | None] = BAND_HZ,
    order: int = ORDER,
    threshold: float | None = None,
    hdt_s: float = HDT_S,
    hlt_s: float = HLT_S,
    window_s: float = 10e-3,
    band_width_hz: float = BAND_WIDTH_HZ,
    keep_envelope: bool = True,
    envelope_step: int = 1,
    keep_filtered: bool = False,
    work_dtype: DTypeLike = np.float32,
    spike_kurtosis_limit: float | None = None,
    threshold_from_noise: float | None = None,
) -> AEFeatures:
    """Band-pass, envelope, statistics, windowed RMS, band energies and hits of a record.

    The record is transformed once (``rfft``); the band energies come from that spectrum,
    the band-passed record and its envelope from one inverse FFT of the spectrum times the
    zero-phase gain ``|H(f)|^2``, one-sided (the analytic signal); numba passes then sum the
    statistics and find the hits (see the module docstring).

    Parameters
    ----------
    x
        Samples, V.
    fs
        Sample rate, Hz.
    band_hz
        Zero-phase Butterworth pass band ``(low, high)``, Hz (an edge may be ``None``); the
        upper edge is clamped below Nyquist (:func:`~sim_core.ae.filters.effective_band`);
        ``(None, None)`` leaves the record unfiltered (already conditioned by an instrument).
    order
        Butterworth order per edge.
    threshold
        Hit threshold, V; ``None`` finds no hits (unless ``threshold_from_noise``).
    hdt_s, hlt_s
        Hit-definition and hit-lockout time, s.
    window_s
        RMS window, s (10 ms, thesis sec. 7.1.3.2).
    band_width_hz
        Width of the energy bands, Hz; the bands are of the raw record, mean removed.
    keep_envelope
        Compute and return the envelope (else ``None``, and one inverse FFT less).
    envelope_step
        Envelope at every ``envelope_step``-th sample (its values there are exact: the
        spectrum is folded to ``n / step`` bins before the inverse FFT, which samples the
        analytic signal without aliasing); 1 is full rate, 8 costs a quarter as much.
    keep_filtered
        Return the band-passed record (else ``None``).
    work_dtype
        Precision of the FFTs and of the returned arrays. float32 by default: AE digitisers
        have 12-16 bits, and float32 rounding (2^-24 relative) lies 48 dB below a 16-bit
        LSB; every sum is accumulated in float64. ``np.float64`` costs ~1.5x the time.
    threshold_from_noise
        With ``threshold=None``: the threshold is this factor times the record's noise
        floor, the RMS of its quietest ``window_s`` window after the band-pass (the whole
        record's RMS if it is shorter than a window); reported in ``threshold``.
    spike_kurtosis_limit
        When given, count the 1 ms windows of the band-passed record whose excess kurtosis
        exceeds it (:func:`~sim_core.ae.statistics.em_spike_windows`; 20 is a start) into
        ``em_spike_windows``, so records with electromagnetic spikes can be excluded.

    Returns
    -------
    AEFeatures
        Named values in SI units (see :data:`UNITS`).
    """
    a = np.asarray(x)
    if a.ndim != 1 or a.size < 2:
        raise ValueError(f"x must be a 1-D record of >= 2 samples, got shape {a.shape}")
    if envelope_step < 1:
        raise ValueError(f"envelope_step must be >= 1, got {envelope_step}")
    dtype = np.dtype(work_dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"work_dtype must be float32 or float64, got {dtype}")
    n = a.size
    lo, hi = effective_band(fs, *band_hz)
    nf = fft_length(n)
    step = envelope_step if keep_envelope else 1
    analytic = keep_envelope and step == 1
    setup = _setup(n, float(fs), lo, hi, order, float(band_width_hz), dtype.str, step, analytic)
    n_fft = setup.n_fft
    # the plan's buffers hold the record, then its spectrum (valid until the plan's next use)
    fft = _fft.analytic_fft(n_fft, dtype) if analytic else _fft.real_fft(n_fft, dtype)
    fft.samples[:n] = a  # converted to the work precision on the way in
    fft.samples[n:] = 0.0
    spec = fft.forward()
    offset = float(spec[0].real) / n  # the 0 Hz bin is the sum (zero padding adds nothing)
    power = _passes.spectrum_pass(spec, setup.gain, setup.bins, nf)  # now spec *= gain
    if n_fft == nf:
        bands = power / (nf * fs)
    else:
        spec_nf = scipy.fft.rfft(a[:nf].astype(dtype, copy=False))
        bands = band_energies_from_rfft(
            spec_nf, fs=fs, nf=nf, width_hz=band_width_hz, remove_mean=True
        )

    w = window_samples(fs, window_s)
    env: NDArray[np.floating] | None = None
    if isinstance(fft, _fft.AnalyticFFT):
        y = _fft.scratch(n, dtype)  # Re z, contiguous for the hit detection
        passed = _passes.analytic_pass(fft.analytic()[:n], y, w)
        env = passed[-1]
    else:
        if keep_envelope:
            env = _envelope_folded(spec, n_fft, step)[: -(-n // step)]
        y = fft.backward()[:n]
        passed = _passes.record_pass(y, w)
    s1, s2, sum_abs, s3, s4, rms_win, y_max, y_min, max_step, top, bottom, _ = passed
    if not np.isfinite(s2 + sum_abs):
        raise ValueError("x holds NaN or inf samples")
    # the gain removes the 0 Hz bin: y sums to 0 over the transform length, so its mean is 0
    # (to rounding) unless zero padding cut part of it off
    mu = 0.0 if n_fft == n else s1 / n
    m2, m3, m4 = _central_moments(s2 / n, s3 / n, s4 / n, mu)
    if threshold is None and threshold_from_noise is not None:
        floor = float(np.min(rms_win)) if rms_win.size else float(np.sqrt(s2 / n))
        threshold = threshold_from_noise * floor if floor > 0 else None
    if threshold is not None:
        if not threshold > 0:
            raise ValueError(f"threshold must be > 0 V, got {threshold}")
        hits = _hits(y, fs, threshold, hdt_s, hlt_s, top, bottom)
    else:
        hits = empty_hits()
    spikes = None
    if spike_kurtosis_limit is not None:
        spikes = int(
            np.count_nonzero(em_spike_windows(y, fs=fs, kurtosis_limit=spike_kurtosis_limit))
        )
    e = s2 / fs
    return AEFeatures(
        fs=float(fs),
        n_samples=n,
        band_hz=(lo, hi),
        offset=offset,
        rms=float(np.sqrt(s2 / n)),
        energy=e,
        energy_eu=e / EU_V2S,
        max=y_max,
        min=y_min,
        p2p=y_max - y_min,
        mean=mu,
        variance=m2,
        std=float(np.sqrt(m2)),
        skewness=m3 / m2**1.5 if m2 > 0 else 0.0,
        kurtosis=m4 / (m2 * m2) - 3.0 if m2 > 0 else 0.0,
        max_rate=max_step * fs,
        signal_strength=sum_abs / fs,
        asl=20.0 * math.log10(sum_abs / n / V_REF_DB_AE) if sum_abs > 0 else -math.inf,
        window_s=w / fs,
        rms_windows=rms_win,
        band_edges_hz=setup.band_edges_hz.copy(),
        band_energies=bands,
        threshold=threshold,
        hits=hits,
        envelope=env,
        envelope_step=step,
        em_spike_windows=spikes,
        filtered=y.copy() if keep_filtered else None,  # y is a reused buffer
    )


def _central_moments(r2: float, r3: float, r4: float, mu: float) -> tuple[float, float, float]:
    """Central moments ``m_k = (1/N) sum (y - mu)^k`` from the raw ones ``r_k = (1/N) sum y^k``.

    Exact algebra; in floating point it loses ``(mu / sigma)^2`` of relative precision,
    nothing here: ``mu`` is 0, or, for a zero-padded record, the few-ULP remainder of the
    filter's cut-off 0 Hz bin.
    """
    if mu == 0.0:
        return r2, r3, r4
    mu2 = mu * mu
    m2 = r2 - mu2
    m3 = r3 - 3.0 * mu * r2 + 2.0 * mu2 * mu
    m4 = r4 - 4.0 * mu * r3 + 6.0 * mu2 * r2 - 3.0 * mu2 * mu2
    return m2, m3, m4


def _envelope_folded(
    spec: NDArray[np.complexfloating], n_fft: int, step: int
) -> NDArray[np.floating]:
    """``|z[step m]|`` of the analytic signal ``z`` whose one-sided spectrum is ``2 N spec``.

    ``z[step m] = (1/N) sum_k Z_k e^(j 2 pi k m / M)`` with ``M = N / step`` only sees ``Z``
    folded modulo ``M``: an inverse FFT of ``M`` points gives those samples exactly.
    """
    m = n_fft // step
    half = n_fft // 2  # Z_k = 2 Y_k for 0 < k < N/2; Y_0 and Y_(N/2) are 0 after the gain
    inv = _fft.complex_ifft(m, spec.real.dtype)
    folded = inv.input
    folded[:] = 0.0
    blocks = spec[:half]
    for r in range(0, half, m):
        folded[: min(m, half - r)] += blocks[r : r + m]
    return np.abs(inv.run()) * 2.0  # spec already carries the 1 / N


def _hits(
    y: NDArray[np.floating],
    fs: float,
    threshold: float,
    hdt_s: float,
    hlt_s: float,
    top: NDArray[np.floating],
    bottom: NDArray[np.floating],
) -> Hits:
    hdt = window_samples(fs, hdt_s)
    hlt = round(hlt_s * fs)
    ints, floats = _kernels.hit_table(y, float(threshold), hdt, hlt, top, bottom, float(fs))
    start, stop, peak, cnt, cnt_pk = ints
    arrival, amplitude, rise, duration, energy, strength = floats
    return Hits(
        start=start,
        stop=stop,
        peak=peak,
        arrival_s=arrival,
        amplitude_v=amplitude,
        rise_time_s=rise,
        duration_s=duration,
        counts=cnt,
        counts_to_peak=cnt_pk,
        energy=energy,
        signal_strength=strength,
    )


#: Record lengths whose FFTW plans :func:`warm_up` measures (a 131072-sample capture is the
#: common AE record: 131 ms at 1 MHz); other lengths get quick estimated plans.
MEASURED_LENGTHS = (1 << 17,)


def warm_up() -> None:
    """Compile the numba kernels (``cache=True`` keeps them on disk) and measure the FFT plans
    of :data:`MEASURED_LENGTHS` (once per machine: ~5 s, then read from the wisdom file);
    call at start-up."""
    _fft.measure(MEASURED_LENGTHS)
    rng = np.random.default_rng(0)
    for dtype in (np.float32, np.float64):
        x = rng.standard_normal(4096).astype(dtype)
        compute_features(x, 1e6, threshold=1.0)  # the analytic signal
        compute_features(x, 1e6, threshold=1.0, envelope_step=2)  # a real inverse, folded
        compute_features(x, 1e6, band_hz=(None, None), keep_envelope=False)
