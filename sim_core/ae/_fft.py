"""Reusable FFT plans for the AE feature pipeline: FFTW when installed, else ``scipy.fft``.

FFTW (through pyFFTW, the optional ``fftw`` extra) computes a 131072-point float32 real FFT
in 0.20 ms on one core here against 0.62 ms for ``scipy.fft`` (pocketfft): the transforms
are most of :func:`~sim_core.ae.features.compute_features`, so the backend sets its speed.
FFTW is GPL-licensed; AxisWatch (MIT) only uses it when it is installed, and gives the same
numbers without it (to float32 rounding).

A :class:`RealFFT` owns one buffer that holds either the samples or their spectrum and
transforms it in place; it is reused, so what it returns is only valid until it runs
again. Plans are per thread (one plan's buffer cannot serve two threads at once). Inverse
transforms are unnormalised (multiply by ``1 / n`` yourself, e.g. into a filter gain).

FFTW's best plans come from measuring (``FFTW_MEASURE``: ~3 s for a 131072-point pair);
:func:`measure` does that once for given lengths and keeps the result ("wisdom") in a file
that later processes load, and lengths without wisdom get a quick ``FFTW_ESTIMATE`` plan.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import scipy.fft
from numpy.typing import DTypeLike, NDArray

try:  # the optional "fftw" extra
    import pyfftw
except ImportError:  # pragma: no cover - exercised where pyFFTW is not installed
    pyfftw = None

_P = TypeVar("_P")
#: ``AXISWATCH_FFT=scipy`` forces the scipy backend (for comparisons and tests).
BACKEND = "fftw" if pyfftw is not None and os.environ.get("AXISWATCH_FFT") != "scipy" else "scipy"

#: Plans kept per thread; larger transforms get a plan per call (their arrays are large).
_CACHE_PLANS = 12
_CACHE_MAX_N = 1 << 21
_FLAGS = ("FFTW_MEASURE", "FFTW_DESTROY_INPUT")

_local = threading.local()
# the planning rigor of measure() (set under _wisdom_lock); wisdom of a higher rigor also
# serves a plan asked for with a lower one
_rigor = {"flag": "FFTW_MEASURE"}
_wisdom_lock = threading.Lock()


def wisdom_path() -> Path:
    """Where measured FFTW plans are kept (``AXISWATCH_FFTW_WISDOM`` overrides)."""
    env = os.environ.get("AXISWATCH_FFTW_WISDOM")
    if env:
        return Path(env)
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    version = getattr(pyfftw, "__version__", "none")
    return cache / "axiswatch" / f"fftw-wisdom-{version}.bin"


def _empty(n: int, dtype: DTypeLike) -> NDArray[Any]:
    return pyfftw.empty_aligned(n, dtype=dtype) if BACKEND == "fftw" else np.zeros(n, dtype)


def _fftw(
    a: NDArray[Any], b: NDArray[Any], direction: str, *, measure: bool = False, keep: bool = False
) -> Any:
    """An FFTW plan from ``a`` to ``b``; ``keep``: it must not overwrite ``a``; ``measure``:
    plan now, with the rigor of :func:`measure` (else from wisdom, or a quick estimate)."""
    base = _FLAGS[:1] if keep else _FLAGS
    if measure:
        flags = (_rigor["flag"], *base[1:])
        return pyfftw.FFTW(a, b, direction=direction, flags=flags, threads=1)
    try:
        flags = (*base, "FFTW_WISDOM_ONLY")
        return pyfftw.FFTW(a, b, direction=direction, flags=flags, threads=1)
    except RuntimeError:  # nothing measured for this length: a quick plan instead
        quick = ("FFTW_ESTIMATE",) if keep else ("FFTW_ESTIMATE", "FFTW_DESTROY_INPUT")
        return pyfftw.FFTW(a, b, direction=direction, flags=quick, threads=1)


class RealFFT:
    """In-place real FFT of length ``n``: ``samples`` and ``spectrum`` share one buffer.

    Write ``samples`` and call :meth:`forward` for their ``rfft`` in ``spectrum``; write
    ``spectrum`` and call :meth:`backward` for the unnormalised inverse in ``samples``.
    One buffer instead of two keeps the feature pipeline's working set in cache.
    """

    def __init__(self, n: int, dtype: DTypeLike, *, measure: bool = False) -> None:
        real = np.dtype(dtype)
        buf = _empty(2 * (n // 2 + 1), real)
        self.n = n
        self.samples = buf[:n]
        self.spectrum = buf.view(np.result_type(real, np.complex64))
        self._plans: tuple[Any, Any] | None = None
        if BACKEND == "fftw":
            self._plans = (
                _fftw(self.samples, self.spectrum, "FFTW_FORWARD", measure=measure),
                _fftw(self.spectrum, self.samples, "FFTW_BACKWARD", measure=measure),
            )

    def forward(self) -> NDArray[Any]:
        """``spectrum = rfft(samples)`` (``samples`` is overwritten)."""
        if self._plans is not None:
            self._plans[0].execute()
        else:
            self.spectrum[:] = scipy.fft.rfft(self.samples)
        return self.spectrum

    def backward(self) -> NDArray[Any]:
        """``samples = n irfft(spectrum)``, unscaled (``spectrum`` is overwritten)."""
        if self._plans is not None:
            self._plans[1].execute()
        else:  # norm="forward": the inverse is left unscaled
            self.samples[:] = scipy.fft.irfft(self.spectrum, n=self.n, norm="forward")
        return self.samples


class AnalyticFFT:
    """Real FFT of ``n`` samples and the inverse that gives their analytic signal in one go.

    Write ``samples`` and call :meth:`forward`: ``spectrum`` (``n // 2 + 1`` bins) holds their
    ``rfft``. Scale it in place into the one-sided spectrum ``Z`` of an analytic signal
    (``Z_k = 2 H_k X_k`` for ``0 < k < n / 2``; the 0 Hz and, for even ``n``, the ``n / 2`` bin
    set to 0), then :meth:`analytic` returns ``n ifft(Z)``, unnormalised: its real part is
    the filtered record, its imaginary part that record's Hilbert transform. ``spectrum`` is
    the first half of the inverse's input, whose other half stays zero (the forward transform
    writes only its bins, and the inverse preserves its input), so one forward and one
    complex inverse transform give both.
    """

    def __init__(self, n: int, dtype: DTypeLike, *, measure: bool = False) -> None:
        real = np.dtype(dtype)
        cplx = np.result_type(real, np.complex64)
        self.n = n
        self.samples = _empty(n, real)
        self._one_sided = _empty(n, cplx)
        self._one_sided[:] = 0.0
        self.spectrum = self._one_sided[: n // 2 + 1]
        self._out = _empty(n, cplx)
        self._plans: tuple[Any, Any] | None = None
        if BACKEND == "fftw":
            # out of place without FFTW_DESTROY_INPUT: FFTW keeps the zero half intact
            self._plans = (
                _fftw(self.samples, self.spectrum, "FFTW_FORWARD", measure=measure),
                _fftw(self._one_sided, self._out, "FFTW_BACKWARD", measure=measure, keep=True),
            )

    def forward(self) -> NDArray[Any]:
        """``spectrum = rfft(samples)`` (``samples`` may be overwritten)."""
        if self._plans is not None:
            self._plans[0].execute()
        else:
            self.spectrum[:] = scipy.fft.rfft(self.samples)
        return self.spectrum

    def analytic(self) -> NDArray[Any]:
        """``n ifft(Z)`` of the one-sided spectrum ``Z`` in ``spectrum``, valid until the
        next call (``spectrum`` is kept)."""
        if self._plans is not None:
            self._plans[1].execute()
            return self._out
        return scipy.fft.ifft(self._one_sided, norm="forward")


class ComplexIFFT:
    """Unnormalised inverse complex FFT of length ``n``: write ``input``, call :meth:`run`."""

    def __init__(self, n: int, dtype: DTypeLike) -> None:
        cplx = np.result_type(np.dtype(dtype), np.complex64)
        self.input = _empty(n, cplx)
        self._out = _empty(n, cplx)
        self._plan = _fftw(self.input, self._out, "FFTW_BACKWARD") if BACKEND == "fftw" else None

    def run(self) -> NDArray[Any]:
        """The transform of ``input``, valid until the next run (``input`` is overwritten)."""
        if self._plan is not None:
            self._plan.execute()
            return self._out
        return scipy.fft.ifft(self.input, norm="forward")


def real_fft(n: int, dtype: DTypeLike, slot: int = 0) -> RealFFT:
    """This thread's :class:`RealFFT` of length ``n``; ``slot`` tells apart two in use at once."""
    return _cached(("real", n, np.dtype(dtype).str, slot), lambda: RealFFT(n, dtype))


def analytic_fft(n: int, dtype: DTypeLike) -> AnalyticFFT:
    """This thread's :class:`AnalyticFFT` of length ``n``."""
    return _cached(("analytic", n, np.dtype(dtype).str, 0), lambda: AnalyticFFT(n, dtype))


def scratch(n: int, dtype: DTypeLike) -> NDArray[Any]:
    """This thread's work array of ``n`` values (reused: valid until the next call)."""
    return _cached(("scratch", n, np.dtype(dtype).str, 0), lambda: np.empty(n, dtype))


def complex_ifft(n: int, dtype: DTypeLike) -> ComplexIFFT:
    """This thread's :class:`ComplexIFFT` of length ``n``."""
    return _cached(("complex", n, np.dtype(dtype).str, 0), lambda: ComplexIFFT(n, dtype))


@contextmanager
def use_backend(name: str) -> Iterator[None]:
    """Run the block on backend ``"fftw"`` or ``"scipy"`` (process-wide: tests, benchmarks)."""
    global BACKEND
    if name not in ("fftw", "scipy") or (name == "fftw" and pyfftw is None):
        raise ValueError(f"FFT backend {name!r} is not available")
    before, BACKEND = BACKEND, name
    try:
        yield
    finally:
        BACKEND = before


def _cached(what: tuple[str, int, str, int], make: Callable[[], _P]) -> _P:
    key = (*what, BACKEND)
    cache: OrderedDict[tuple[Any, ...], Any] | None = getattr(_local, "plans", None)
    if cache is None:
        cache = _local.plans = OrderedDict()
    found = cache.get(key)
    if found is not None:
        cache.move_to_end(key)
        return found
    made = make()
    if what[1] <= _CACHE_MAX_N:
        cache[key] = made
        while len(cache) > _CACHE_PLANS:
            cache.popitem(last=False)
    return made


def load_wisdom(path: Path | None = None) -> bool:
    """Load measured plans saved by :func:`measure` (``False`` if none, or not FFTW)."""
    if BACKEND != "fftw":
        return False
    path = path or wisdom_path()
    try:
        wisdom = _unpack(path.read_bytes())
        with _wisdom_lock:
            pyfftw.import_wisdom(wisdom)
    except (OSError, ValueError, TypeError):
        return False
    return True


def _pack(parts: tuple[bytes, ...]) -> bytes:
    """FFTW's wisdom (one text per precision) as length-prefixed bytes (no pickle)."""
    return b"".join(len(p).to_bytes(8, "little") + p for p in parts)


def _unpack(data: bytes) -> tuple[bytes, ...]:
    parts, at = [], 0
    while at < len(data):
        size = int.from_bytes(data[at : at + 8], "little")
        if at + 8 + size > len(data):
            raise ValueError("truncated FFTW wisdom file")
        parts.append(data[at + 8 : at + 8 + size])
        at += 8 + size
    return tuple(parts)


def measure(
    lengths: Iterable[int],
    dtypes: Iterable[DTypeLike] = (np.float32,),
    path: Path | None = None,
    *,
    patient: bool = False,
) -> float:
    """Measure FFTW plans for the real transforms of ``lengths`` and save them to ``path``.

    Returns the seconds spent (~0 where wisdom existed). Later plans for these
    lengths, in this or any process that :func:`load_wisdom` s the file, get measured plans.
    Drops this thread's cached plans (they may be estimated ones). ``patient`` plans with
    ``FFTW_PATIENT``: minutes instead of seconds, once per machine, for transforms ~10-25 %
    faster here (the 131072-point complex inverse 0.39 ms instead of 0.53 ms, measured
    under load); ordinary measuring then finds those plans in the wisdom and keeps them.
    """
    if BACKEND != "fftw":
        return 0.0
    t0 = time.perf_counter()
    with _wisdom_lock:
        _rigor["flag"] = "FFTW_PATIENT" if patient else "FFTW_MEASURE"
        try:
            for n in lengths:
                for dtype in dtypes:
                    RealFFT(n, dtype, measure=True)
                    AnalyticFFT(n, dtype, measure=True)
        finally:
            _rigor["flag"] = "FFTW_MEASURE"
        wisdom = pyfftw.export_wisdom()
    path = path or wisdom_path()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_bytes(_pack(wisdom))
        tmp.replace(path)
    except OSError:
        pass  # a read-only home: the plans still serve this process
    _local.plans = OrderedDict()
    return time.perf_counter() - t0


load_wisdom()
