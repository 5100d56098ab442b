"""Record statistics of an AE signal: one small pure function per feature.

Every function takes the samples ``x`` in volts (1-D) and, where time enters, the sample
rate ``fs`` in Hz, like :mod:`scipy.signal`. Definitions follow the source thesis
(sec. 7.1.3, eq. 7-1 ... 7-5) and, for hit terms, EN 1330-9.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Reference voltage of the dB_AE scale (EN 1330-9): 1 uV at the sensor.
V_REF_DB_AE = 1e-6
#: Vallen energy unit: 1 eu = 1e-14 V^2 s (vallenae.features.energy).
EU_V2S = 1e-14


def _as_1d(x: ArrayLike) -> NDArray[np.floating]:
    a = np.asarray(x)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"x must be a non-empty 1-D array, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float64)
    return a


def remove_mean(x: ArrayLike) -> NDArray[np.floating]:
    """Subtract the record mean (the thesis removes it before every feature, sec. 7.1).

    Parameters
    ----------
    x
        Samples, V.

    Returns
    -------
    ndarray
        ``x - mean(x)``, V, same dtype as ``x`` (float64 for integer input).
    """
    a = _as_1d(x)
    return a - a.mean(dtype=np.float64).astype(a.dtype)


def mean(x: ArrayLike) -> float:
    """Arithmetic mean ``mu = (1/N) sum x_i`` (eq. 7-2), V."""
    return float(np.mean(_as_1d(x), dtype=np.float64))


def variance(x: ArrayLike) -> float:
    """Population variance ``(1/N) sum (x_i - mu)^2`` (eq. 7-3), V^2."""
    return float(np.var(_as_1d(x), dtype=np.float64))


def std(x: ArrayLike) -> float:
    """Population standard deviation, square root of eq. 7-3 (eq. 7-4), V."""
    return float(np.std(_as_1d(x), dtype=np.float64))


def skewness(x: ArrayLike) -> float:
    """Skewness ``(1/N) sum ((x_i - mu)/sigma)^3`` (biased, as ``scipy.stats.skew``), 1.

    Returns 0 for a constant record (no spread, no asymmetry).
    """
    a = _as_1d(x).astype(np.float64)
    d = a - a.mean()
    m2 = np.mean(d * d)
    if m2 == 0.0:
        return 0.0
    return float(np.mean(d**3) / m2**1.5)


def excess_kurtosis(x: ArrayLike) -> float:
    """Excess kurtosis ``(1/N) sum ((x_i - mu)/sigma)^4 - 3`` (eq. 7-5), 1.

    0 for Gaussian noise; the thesis's MATLAB ``kurtosis`` reports this value + 3.
    Electromagnetic spikes show as very large values (sec. 6.4.1.5). Returns 0 for a
    constant record.
    """
    a = _as_1d(x).astype(np.float64)
    d = a - a.mean()
    d2 = d * d
    m2 = np.mean(d2)
    if m2 == 0.0:
        return 0.0
    return float(np.mean(d2 * d2) / (m2 * m2) - 3.0)


def rms(x: ArrayLike) -> float:
    """Root mean square ``sqrt((1/N) sum x_i^2)`` over the whole record (eq. 7-1), V."""
    a = _as_1d(x)
    return float(np.sqrt(np.mean(np.square(a, dtype=np.float64))))


def rms_windowed(x: ArrayLike, *, fs: float, window_s: float = 10e-3) -> NDArray[np.float64]:
    """RMS in consecutive, non-overlapping windows of ``window_s`` (eq. 7-1 with dT), V.

    The thesis found ``dT = 10 ms`` a reasonable resolution (sec. 7.1.3.2). The last,
    shorter window is kept when it holds at least half a window of samples.

    Parameters
    ----------
    x
        Samples, V.
    fs
        Sample rate, Hz.
    window_s
        Integration time dT, s.

    Returns
    -------
    ndarray
        One RMS per window, V; window ``k`` starts at ``k * round(window_s * fs) / fs``.
    """
    a = _as_1d(x)
    w = window_samples(fs, window_s)
    n_full, rest = divmod(a.size, w)
    sq = np.square(a, dtype=np.float64)
    out = np.sqrt(sq[: n_full * w].reshape(n_full, w).mean(axis=1))
    if rest >= (w + 1) // 2 or n_full == 0:
        out = np.append(out, np.sqrt(sq[n_full * w :].mean()))
    return out


def window_samples(fs: float, window_s: float) -> int:
    """Number of samples in a window of ``window_s`` seconds at ``fs`` Hz (at least 1)."""
    if fs <= 0 or window_s <= 0:
        raise ValueError(f"fs and window_s must be > 0, got fs={fs}, window_s={window_s}")
    return max(1, round(window_s * fs))


def energy(x: ArrayLike, *, fs: float) -> float:
    """Energy, the integral of the squared signal ``E = sum x_i^2 / fs`` (EN 1330-9), V^2 s.

    The same sum as ``vallenae.features.energy``, which reports it in eu (see
    :func:`energy_eu`).
    """
    a = _as_1d(x)
    return float(np.dot(a.astype(np.float64), a.astype(np.float64)) / fs)


def energy_eu(x: ArrayLike, *, fs: float) -> float:
    """Energy in Vallen energy units: ``E / 1e-14 V^2 s`` (vallenae), eu; ``fs`` in Hz."""
    return energy(x, fs=fs) / EU_V2S


def signal_strength(x: ArrayLike, *, fs: float) -> float:
    """Signal strength, the integral of the rectified signal ``sum |x_i| / fs``, V s.

    vallenae reports the same integral in nVs (1e-9 V s).
    """
    a = _as_1d(x)
    return float(np.sum(np.abs(a), dtype=np.float64) / fs)


def peak_max(x: ArrayLike) -> float:
    """Largest sample value, V (sec. 7.1.3.1)."""
    return float(np.max(_as_1d(x)))


def peak_min(x: ArrayLike) -> float:
    """Smallest sample value, V (sec. 7.1.3.1)."""
    return float(np.min(_as_1d(x)))


def peak_to_peak(x: ArrayLike) -> float:
    """Difference between the largest and smallest sample, ``max - min``, V."""
    a = _as_1d(x)
    return float(np.max(a)) - float(np.min(a))


def max_rate_of_change(x: ArrayLike, *, fs: float) -> float:
    """Largest absolute first difference ``max |x_(i+1) - x_i| * fs``, V/s.

    0 for a record of one sample.
    """
    a = _as_1d(x).astype(np.float64)
    if a.size < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(a))) * fs)


def amplitude_db(amplitude_v: float | ArrayLike) -> NDArray[np.float64] | float:
    """Amplitude in dB_AE: ``20 log10(A / 1 uV)`` (EN 1330-9; vallenae.amplitude_to_db).

    Parameters
    ----------
    amplitude_v
        Peak amplitude at the sensor, V (> 0).
    """
    a = np.asarray(amplitude_v, dtype=np.float64)
    with np.errstate(divide="ignore"):
        out = 20.0 * np.log10(np.abs(a) / V_REF_DB_AE)
    return float(out) if out.ndim == 0 else out


def asl(x: ArrayLike) -> float:
    """Average signal level: mean rectified amplitude in dB_AE, ``20 log10(mean|x| / 1 uV)``.

    Table 7-1 of the thesis: "mean during sampling time"; a measure of continuous emission.
    -inf for an all-zero record.
    """
    a = _as_1d(x)
    return float(amplitude_db(float(np.mean(np.abs(a), dtype=np.float64))))


def snr(x: ArrayLike, noise: ArrayLike) -> float:
    """Signal-to-noise ratio ``V_s / V_n`` as a ratio of RMS values (eq. 6-8), 1.

    Parameters
    ----------
    x
        Signal record, V.
    noise
        Noise record taken with the machine at rest (before the run, sec. 6.4), V.
        Both should be filtered to the same band.

    Returns
    -------
    float
        ``rms(x) / rms(noise)``; ``20 log10`` of it is the SNR in dB.
    """
    v_n = rms(noise)
    if v_n == 0.0:
        raise ValueError("noise record has zero RMS: SNR undefined")
    return rms(x) / v_n


def em_spike_windows(
    x: ArrayLike, *, fs: float, window_s: float = 1e-3, kurtosis_limit: float = 20.0
) -> NDArray[np.bool_]:
    """Flag windows holding an electromagnetic spike: a short burst with extreme kurtosis.

    Electromagnetic pick-up looks like short spikes lasting less than a millisecond; kurtosis
    recognises them (sec. 6.4.1.5). Each non-overlapping window of ``window_s`` is flagged when
    its excess kurtosis exceeds ``kurtosis_limit``. AE from rolling contact stays well below:
    the thesis reports kurtosis (non-excess) 3 ... 16 over whole records (Table 7-3); a single
    spike of height ``h`` sigma in a window of ``n`` samples gives about ``h^4 / n``.

    Parameters
    ----------
    x
        Samples, V (mean removed or band-passed).
    fs
        Sample rate, Hz.
    window_s
        Window length, s (1 ms: the longest spike the thesis describes).
    kurtosis_limit
        Excess-kurtosis limit, 1.

    Returns
    -------
    ndarray of bool
        One flag per full window; window ``k`` covers samples ``[k w, (k + 1) w)``.
    """
    a = _as_1d(x).astype(np.float64)
    w = window_samples(fs, window_s)
    n_win = a.size // w
    if n_win == 0 or w < 4:
        return np.zeros(n_win, dtype=bool)
    blocks = a[: n_win * w].reshape(n_win, w)
    d = blocks - blocks.mean(axis=1, keepdims=True)
    d2 = d * d
    m2 = d2.mean(axis=1)
    m4 = (d2 * d2).mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(m2 > 0, m4 / (m2 * m2) - 3.0, 0.0)
    return k > kurtosis_limit
