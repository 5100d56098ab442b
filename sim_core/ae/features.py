"""All features of one AE record in one call, fast (FFT-domain zero-phase filter + numba).

:func:`compute_features` gives the same values as composing the small functions of
:mod:`~sim_core.ae.statistics`, :mod:`~sim_core.ae.spectrum`, :mod:`~sim_core.ae.hits`
and :mod:`~sim_core.ae.envelope` on ``bandpass(x, method="fft")``; the tests hold them equal.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, DTypeLike, NDArray

from sim_core.ae import _fft, _kernels
from sim_core.ae.filters import BAND_HZ, ORDER, effective_band, zero_phase_gain
from sim_core.ae.hits import HDT_S, HLT_S, Hits, empty_hits
from sim_core.ae.spectrum import BAND_WIDTH_HZ, band_edges, band_energies_from_rfft, fft_length
from sim_core.ae.statistics import EU_V2S, amplitude_db, em_spike_windows, window_samples

#: Units of the scalar and array fields of :class:`AEFeatures` (for API responses).
UNITS = {
    "fs": "Hz",
    "band_hz": "Hz",
    "offset": "V",
    "rms": "V",
    "energy": "V^2 s",
    "energy_eu": "eu (1e-14 V^2 s)",
    "max": "V",
    "min": "V",
    "p2p": "V",
    "mean": "V",
    "variance": "V^2",
    "std": "V",
    "skewness": "1",
    "kurtosis": "1 (excess)",
    "max_rate": "V/s",
    "signal_strength": "V s",
    "asl": "dB_AE",
    "window_s": "s",
    "rms_windows": "V",
    "band_edges_hz": "Hz",
    "band_energies": "V^2 s",
    "threshold": "V",
    "envelope": "V",
    "envelope_step": "samples",
    "em_spike_windows": "1 ms windows",
}


class AEFeatures(NamedTuple):
    """Features of one record; statistics are of the band-passed record.

    ``envelope[m]`` is the envelope at sample ``m * envelope_step``.
    """

    fs: float
    n_samples: int
    band_hz: tuple[float | None, float | None]
    offset: float
    rms: float
    energy: float
    energy_eu: float
    max: float
    min: float
    p2p: float
    mean: float
    variance: float
    std: float
    skewness: float
    kurtosis: float
    max_rate: float
    signal_strength: float
    asl: float
    window_s: float
    rms_windows: NDArray[np.float64]
    band_edges_hz: NDArray[np.float64]
    band_energies: NDArray[np.float64]
    threshold: float | None
    hits: Hits
    envelope: NDArray[np.floating] | None
    envelope_step: int
    em_spike_windows: int | None
    filtered: NDArray[np.floating] | None

    def scalars(self) -> dict[str, Any]:
        """The scalar features as a plain dict (JSON-ready; arrays and hits left out)."""
        skip = {"rms_windows", "band_edges_hz", "band_energies", "hits", "envelope", "filtered"}
        return {k: v for k, v in self._asdict().items() if k not in skip}

    def to_dict(self, *, arrays: bool = False) -> dict[str, Any]:
        """JSON-ready dict: the scalars, ``bands`` and ``hits``; ``arrays`` adds the series.

        ``bands`` is a list of ``{"low_hz", "high_hz", "energy"}`` (V^2 s), ``hits`` the
        rows of :meth:`Hits.as_rows`; with ``arrays=True`` also ``rms_windows`` (V) and
        ``envelope`` (V, every ``envelope_step``-th sample) as lists.
        """
        # JSON has no inf/NaN: ASL of an all-zero record is -inf, it becomes None
        out = {
            k: None if isinstance(v, float) and not np.isfinite(v) else v
            for k, v in self.scalars().items()
        }
        out["band_hz"] = list(self.band_hz)
        edges = self.band_edges_hz.tolist()
        out["bands"] = [
            {"low_hz": lo, "high_hz": hi, "energy": float(e)}
            for lo, hi, e in zip(edges[:-1], edges[1:], self.band_energies, strict=True)
        ]
        out["hits"] = self.hits.as_rows()
        if arrays:
            out["rms_windows"] = self.rms_windows.tolist()
            out["envelope"] = None if self.envelope is None else self.envelope.tolist()
        return out


@lru_cache(maxsize=64)
def _gain(
    n_fft: int, fs: float, lo: float | None, hi: float | None, order: int, dtype: str
) -> NDArray[np.floating]:
    if lo is None and hi is None:  # no filter asked for
        g = np.ones(n_fft // 2 + 1, dtype=dtype)
    else:
        g = zero_phase_gain(n_fft, fs, lo, hi, order).astype(dtype)
    # H{y} needs the gain without its DC and Nyquist bins (their sign is undefined)
    g[0] = 0.0
    if n_fft % 2 == 0:
        g[-1] = 0.0
    g /= n_fft  # the inverse FFTs of _fft are unnormalised
    g.setflags(write=False)
    return g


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
    the band-passed record from multiplying it by the zero-phase gain ``|H(f)|^2`` and
    transforming back, the envelope from the analytic signal of the same spectrum; numba
    passes then sum the statistics and find the hits.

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
        LSB; every sum is accumulated in float64. ``np.float64`` halves the speed.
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
    if n == nf and n % step == 0:
        n_fft = n
    else:  # zero-padded to a fast length that the envelope step divides
        n_fft = step * scipy.fft.next_fast_len(-(-n // step), real=step == 1)
    # one buffer holds the record, then its spectrum, then the band-passed record
    fft = _fft.real_fft(n_fft, dtype)
    fft.samples[:n] = a  # converted to the work precision on the way in
    fft.samples[n:] = 0.0
    spec = fft.forward()  # this thread's buffer: valid until the next use of this plan
    offset = float(spec[0].real) / n  # the 0 Hz bin is the sum (zero padding adds nothing)
    spec_nf = spec if n_fft == nf else scipy.fft.rfft(a[:nf].astype(dtype, copy=False))
    bands = band_energies_from_rfft(spec_nf, fs=fs, nf=nf, width_hz=band_width_hz, remove_mean=True)

    # the inverse transforms are unnormalised: the gain carries their 1 / n_fft
    gain = _gain(n_fft, float(fs), lo, hi, order, dtype.str)
    env: NDArray[np.floating] | None = None
    hil = None
    if keep_envelope and step == 1:
        # -j sgn(f) Y(f) on f >= 0 is the spectrum of the Hilbert transform of y
        hil = _fft.real_fft(n_fft, dtype, slot=1)
        _kernels.gain_pass(spec, gain, spec, hil.spectrum)
    else:
        _kernels.gain_pass(spec, gain, spec, spec[:0])
        if keep_envelope:
            env = _envelope_folded(spec, n_fft, step)[: -(-n // step)]
    y = fft.backward()[:n]
    yh = y[:0] if hil is None else hil.backward()[:n]
    # the gain removes the 0 Hz bin: y sums to 0 over the transform length, so its mean is 0
    # (to rounding) unless zero padding cut part of it off
    mu = 0.0 if n_fft == n else float(np.mean(y, dtype=np.float64))

    w = window_samples(fs, window_s)
    sum_sq, sum_abs, m2, m3, m4, y_max, y_min, max_step, rms_win, env_full = _kernels.moments_pass(
        y, yh, mu, w
    )
    if not np.isfinite(sum_sq + sum_abs):
        raise ValueError("x holds NaN or inf samples")
    if keep_envelope and step == 1:
        env = env_full
    hits = empty_hits()
    if threshold is None and threshold_from_noise is not None:
        floor = float(np.min(rms_win)) if rms_win.size else float(np.sqrt(sum_sq / n))
        threshold = threshold_from_noise * floor if floor > 0 else None
    if threshold is not None:
        if not threshold > 0:
            raise ValueError(f"threshold must be > 0 V, got {threshold}")
        hits = _hits(y, fs, threshold, hdt_s, hlt_s)
    spikes = None
    if spike_kurtosis_limit is not None:
        spikes = int(
            np.count_nonzero(em_spike_windows(y, fs=fs, kurtosis_limit=spike_kurtosis_limit))
        )
    e = sum_sq / fs
    return AEFeatures(
        fs=float(fs),
        n_samples=n,
        band_hz=(lo, hi),
        offset=offset,
        rms=float(np.sqrt(sum_sq / n)),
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
        asl=float(amplitude_db(sum_abs / n)),
        window_s=w / fs,
        rms_windows=rms_win,
        band_edges_hz=band_edges(fs, band_width_hz),
        band_energies=bands,
        threshold=threshold,
        hits=hits,
        envelope=env,
        envelope_step=step,
        em_spike_windows=spikes,
        filtered=y.copy() if keep_filtered else None,  # y is a plan buffer
    )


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


def _hits(y: NDArray[np.floating], fs: float, threshold: float, hdt_s: float, hlt_s: float) -> Hits:
    hdt = window_samples(fs, hdt_s)
    hlt = round(hlt_s * fs)
    start, stop, peak, cnt, cnt_pk, sq, ab = _kernels.hits_pass(y, float(threshold), hdt, hlt)
    return Hits(
        start=start,
        stop=stop,
        peak=peak,
        arrival_s=start / fs,
        amplitude_v=np.abs(y[peak]).astype(np.float64),
        rise_time_s=(peak - start) / fs,
        duration_s=(stop - start) / fs,
        counts=cnt,
        counts_to_peak=cnt_pk,
        energy=sq / fs,
        signal_strength=ab / fs,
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
        compute_features(rng.standard_normal(4096).astype(dtype), 1e6, threshold=1.0)


def iter_features(
    records: Sequence[ArrayLike],
    fs: float,
    *,
    progress: Callable[[int, int], None] | None = None,
    **kwargs: Any,
) -> Iterator[AEFeatures]:
    """:func:`compute_features` of each record of a batch in turn, reporting progress.

    A generator: a long batch need not hold every envelope at once (1,000 full-rate
    envelopes of 131072 float32 samples are 0.5 GB).

    Parameters
    ----------
    records
        Records, V, all at sample rate ``fs`` (Hz).
    progress
        Called as ``progress(done, total)`` after each record (a progress bar, a job row).
    **kwargs
        Passed to :func:`compute_features`.
    """
    total = len(records)
    for i, x in enumerate(records):
        yield compute_features(x, fs, **kwargs)
        if progress is not None:
            progress(i + 1, total)


def compute_features_many(
    records: Sequence[ArrayLike],
    fs: float,
    *,
    progress: Callable[[int, int], None] | None = None,
    **kwargs: Any,
) -> list[AEFeatures]:
    """The list of :func:`iter_features` (``records``, ``fs`` in Hz, ``progress``, ``kwargs``)."""
    return list(iter_features(records, fs, progress=progress, **kwargs))
