"""Spectrum and band energies of an AE record (thesis sec. 7.1.1.1, SPEC section 4)."""

from __future__ import annotations

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

from sim_core.ae._kernels import band_power_pass

#: Width of the energy bands, Hz (SPEC section 4).
BAND_WIDTH_HZ = 50e3


def fft_length(n: int) -> int:
    """``nf``, the largest power of two not above the record length ``n`` (n >= 1)."""
    if n < 1:
        raise ValueError(f"record length must be >= 1, got {n}")
    return 1 << (int(n).bit_length() - 1)


def amplitude_spectrum(
    x: ArrayLike, *, fs: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided amplitude spectrum of the first ``nf`` samples (no window), V.

    ``nf = fft_length(len(x))``; the resolution is ``fs / nf``. A sine of amplitude ``A``
    on a bin shows as ``A``.

    Returns
    -------
    freqs : ndarray
        Bin frequencies ``k fs / nf``, Hz.
    amplitude : ndarray
        ``|X_k| * w_k / nf`` with ``w_k = 2`` except at 0 Hz and ``fs / 2``, V.
    """
    a = np.asarray(x)
    nf = fft_length(a.size)
    spec = np.abs(scipy.fft.rfft(a[:nf]))
    return scipy.fft.rfftfreq(nf, d=1.0 / fs), spec * _one_sided_weight(nf) / nf


def _one_sided_weight(nf: int) -> NDArray[np.float64]:
    w = np.full(nf // 2 + 1, 2.0)
    w[0] = 1.0
    if nf % 2 == 0:
        w[-1] = 1.0
    return w


def band_edges(fs: float, width_hz: float = BAND_WIDTH_HZ) -> NDArray[np.float64]:
    """Band edges ``0, width_hz, 2 width_hz, ...`` up to ``fs / 2``, Hz.

    ``fs`` is the sample rate, Hz; the last band may be narrower than ``width_hz``.
    """
    nyq = fs / 2
    edges = np.arange(0.0, nyq, width_hz)
    return np.append(edges, nyq)


def band_energies_from_rfft(
    spec: NDArray[np.complexfloating],
    *,
    fs: float,
    nf: int,
    width_hz: float = BAND_WIDTH_HZ,
    remove_mean: bool = False,
) -> NDArray[np.float64]:
    """Band energies from a precomputed ``rfft`` (see :func:`band_energies`), V^2 s.

    Parameters
    ----------
    spec
        ``scipy.fft.rfft`` of ``nf`` samples, V.
    fs
        Sample rate, Hz.
    nf
        Number of samples transformed.
    width_hz
        Band width, Hz.
    remove_mean
        Leave out the 0 Hz bin: the energies of the mean-removed samples.
    """
    bin_edges = band_bins(fs, nf, spec.size, width_hz, remove_mean=remove_mean)
    return band_power_pass(spec, bin_edges, nf) / (nf * fs)


def band_bins(
    fs: float, nf: int, n_bins: int, width_hz: float = BAND_WIDTH_HZ, *, remove_mean: bool = False
) -> NDArray[np.int64]:
    """First ``rfft`` bin of each band of :func:`band_edges`, then ``n_bins`` (the end).

    ``fs`` is the sample rate (Hz), ``nf`` the transform length, ``n_bins`` its number of
    bins, ``width_hz`` the band width (Hz); ``remove_mean`` starts the first band at bin 1.
    Bin ``k`` (``f_k = k fs / nf``) belongs to band ``floor(f_k / width_hz)``; ``fs / 2``
    closes the last band.
    """
    edges = band_edges(fs, width_hz)
    bin_edges = np.ceil(edges * (nf / fs) - 1e-9).astype(np.int64)
    bin_edges[-1] = n_bins
    if remove_mean:
        bin_edges[0] = 1
    return bin_edges


def band_energies(
    x: ArrayLike, *, fs: float, width_hz: float = BAND_WIDTH_HZ
) -> NDArray[np.float64]:
    """Energy of the first ``nf`` samples in frequency bands of ``width_hz``, V^2 s.

    By Parseval, ``sum_k w_k |X_k|^2 / (nf fs) = sum_i x_i^2 / fs``: the bands
    ``[0, 50k), [50k, 100k), ... [., fs/2]`` sum to :func:`~sim_core.ae.statistics.energy` of
    ``x[:nf]``. Band ``b`` holds the bins with ``b width <= f_k < (b + 1) width``.

    Returns
    -------
    ndarray
        One energy per band of :func:`band_edges`, V^2 s.
    """
    a = np.asarray(x)
    nf = fft_length(a.size)
    return band_energies_from_rfft(scipy.fft.rfft(a[:nf]), fs=fs, nf=nf, width_hz=width_hz)
