"""Zero-phase Butterworth conditioning of AE records (sec. 7.3.1.1 of the thesis).

Defaults follow the thesis: high-pass at 50 kHz (6th-order Butterworth), low-pass at 500 kHz.
Filters are designed as second-order sections (``sos``) and applied forward and backward
(``scipy.signal.sosfiltfilt``), or, for speed, as the same zero-phase gain ``|H(f)|^2``
applied to the FFT of the record (``method="fft"``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

import numpy as np
import scipy.fft
import scipy.signal
from numpy.typing import ArrayLike, NDArray

#: Default pass band, Hz (thesis sec. 7.3.1.1 and SPEC section 4).
BAND_HZ = (50e3, 500e3)
#: Default Butterworth order (per edge; a band-pass has ``2 * order`` poles).
ORDER = 6
#: Upper band edges are clamped to this fraction of the Nyquist frequency. Chosen because a
#: bilinear-transform Butterworth edge close to ``fs / 2`` is squeezed by the frequency warping
#: and its sections become badly conditioned; at 0.9 the edge stays within 1 % of the asked
#: analogue shape. A 1 MHz TiePie record therefore gets 50-450 kHz.
NYQUIST_FRACTION = 0.9

Method = Literal["sosfiltfilt", "fft"]


def effective_band(
    fs: float, low_hz: float | None = BAND_HZ[0], high_hz: float | None = BAND_HZ[1]
) -> tuple[float | None, float | None]:
    """The band edges actually used at sample rate ``fs``.

    ``high_hz`` above ``NYQUIST_FRACTION * fs / 2`` is clamped to it; ``None`` means no edge.

    Raises
    ------
    ValueError
        If ``fs <= 0``, an edge is not positive, or ``low_hz`` is not below the clamped upper
        edge (nothing would pass).
    """
    if not fs > 0:
        raise ValueError(f"fs must be > 0 Hz, got {fs}")
    top = NYQUIST_FRACTION * fs / 2
    if high_hz is not None:
        if high_hz <= 0:
            raise ValueError(f"high_hz must be > 0, got {high_hz}")
        high_hz = min(float(high_hz), top)
    if low_hz is not None:
        if low_hz <= 0:
            raise ValueError(f"low_hz must be > 0, got {low_hz}")
        limit = high_hz if high_hz is not None else top
        if low_hz >= limit:
            raise ValueError(
                f"low_hz={low_hz} Hz is not below the upper edge {limit} Hz at fs={fs} Hz"
            )
        low_hz = float(low_hz)
    return low_hz, high_hz


@lru_cache(maxsize=64)
def butter_sos(
    fs: float,
    low_hz: float | None = BAND_HZ[0],
    high_hz: float | None = BAND_HZ[1],
    order: int = ORDER,
) -> NDArray[np.float64]:
    """Butterworth band-pass (or high-/low-pass when one edge is ``None``) as ``sos``.

    Parameters
    ----------
    fs
        Sample rate, Hz.
    low_hz, high_hz
        Band edges (-3 dB of the single pass), Hz; see :func:`effective_band` for clamping.
    order
        Butterworth order per edge.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Read-only second-order sections for ``scipy.signal.sosfilt``.
    """
    lo, hi = effective_band(fs, low_hz, high_hz)
    if lo is not None and hi is not None:
        sos = scipy.signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    elif lo is not None:
        sos = scipy.signal.butter(order, lo, btype="highpass", fs=fs, output="sos")
    elif hi is not None:
        sos = scipy.signal.butter(order, hi, btype="lowpass", fs=fs, output="sos")
    else:
        raise ValueError("at least one band edge is needed")
    sos.setflags(write=False)
    return sos


@lru_cache(maxsize=64)
def zero_phase_gain(
    n_fft: int,
    fs: float,
    low_hz: float | None = BAND_HZ[0],
    high_hz: float | None = BAND_HZ[1],
    order: int = ORDER,
) -> NDArray[np.float64]:
    """``|H(f)|^2`` of :func:`butter_sos` on the ``rfft`` bins of length ``n_fft``, 1.

    This is the gain of the forward-backward filter, without its phase (zero). It is the
    Butterworth magnitude in closed form: the bilinear transform maps the analogue response
    exactly, at the pre-warped frequency ``W = 2 fs tan(pi f / fs)``, so with ``W_1``, ``W_2``
    the pre-warped edges and ``N = order``:

    - band-pass: ``1 / (1 + ((W^2 - W_1 W_2) / (W (W_2 - W_1)))^(2N))``;
    - high-pass: ``1 / (1 + (W_1 / W)^(2N))``; low-pass: ``1 / (1 + (W / W_2)^(2N))``.

    (``sosfreqz`` of the sections gives the same to 1e-12 and took ~1 s for 6 million
    bins; ``tests/sim_core/test_ae_filters.py`` holds them equal.)
    """
    lo, hi = effective_band(fs, low_hz, high_hz)
    if lo is None and hi is None:
        raise ValueError("at least one band edge is needed")
    f = scipy.fft.rfftfreq(n_fft, d=1.0 / fs)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = 2 * fs * np.tan(np.pi * f / fs)
        w1 = None if lo is None else 2 * fs * np.tan(np.pi * lo / fs)
        w2 = None if hi is None else 2 * fs * np.tan(np.pi * hi / fs)
        if w1 is not None and w2 is not None:
            ratio = (w * w - w1 * w2) / (w * (w2 - w1))
        elif w1 is not None:
            ratio = w1 / w
        else:
            ratio = w / w2
        gain = 1.0 / (1.0 + np.abs(ratio) ** (2 * order))
    gain = np.nan_to_num(gain, nan=0.0)  # 0 Hz of a band-/high-pass: the ratio is -inf
    gain.setflags(write=False)
    return gain


def bandpass(
    x: ArrayLike,
    *,
    fs: float,
    low_hz: float | None = BAND_HZ[0],
    high_hz: float | None = BAND_HZ[1],
    order: int = ORDER,
    method: Method = "sosfiltfilt",
) -> NDArray[np.floating]:
    """Zero-phase Butterworth band-pass of a record, V.

    Parameters
    ----------
    x
        Samples, V.
    fs
        Sample rate, Hz.
    low_hz, high_hz
        Band edges, Hz (``None`` drops an edge); the upper edge is clamped to
        ``NYQUIST_FRACTION * fs / 2``.
    order
        Butterworth order per edge.
    method
        ``"sosfiltfilt"``: forward-backward ``sos`` filtering with odd padding (the
        reference). ``"fft"``: multiply the spectrum by ``|H(f)|^2``; the same gain and zero
        phase, but circular (zero-padded to a fast length) at the record ends, so the two
        agree away from the first and last few impulse-response lengths.

    Returns
    -------
    ndarray
        Filtered samples, V, same length and float dtype as ``x``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(4096) / 1e6
    >>> y = bandpass(np.sin(2 * np.pi * 150e3 * t) + 1.0, fs=1e6)
    >>> bool(abs(y[1000:3000].mean()) < 1e-3)
    True
    """
    a = np.asarray(x)
    if not np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float64)
    if method == "sosfiltfilt":
        # sosfilt wants a writable sos; the cached one is read-only
        sos = butter_sos(fs, low_hz, high_hz, order).copy()
        y = scipy.signal.sosfiltfilt(sos, a)
        return y.astype(a.dtype, copy=False)
    if method == "fft":
        n_fft = scipy.fft.next_fast_len(a.size, real=True)
        spec = scipy.fft.rfft(a, n=n_fft)
        spec *= zero_phase_gain(n_fft, fs, low_hz, high_hz, order)
        return scipy.fft.irfft(spec, n=n_fft)[: a.size].astype(a.dtype, copy=False)
    raise ValueError(f"method must be 'sosfiltfilt' or 'fft', got {method!r}")


def highpass(
    x: ArrayLike, *, fs: float, cutoff_hz: float = BAND_HZ[0], order: int = ORDER
) -> NDArray[np.floating]:
    """Zero-phase Butterworth high-pass (``sosfiltfilt``) of ``x`` (V), V.

    ``fs`` is the sample rate (Hz), ``cutoff_hz`` the -3 dB edge of one pass (50 kHz, thesis
    sec. 7.3.1.1), ``order`` the Butterworth order (6).
    """
    return bandpass(x, fs=fs, low_hz=cutoff_hz, high_hz=None, order=order)
