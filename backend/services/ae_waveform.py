"""The AE waveform and spectrum views of a stored record, computed once per record.

Band-passing and enveloping a 10-million-sample record takes seconds; a zoom re-fetch only
needs a slice of it. :class:`FilteredCache` keeps the raw, filtered and envelope samples
of recently viewed records (float32, 12 bytes per sample) under a byte budget, least
recently used first out, and computes a missing record once even when several requests
ask for it at the same time. The spectrum view's answer (a few thousand points, but two
long FFTs to make) is kept too, for the last :data:`SPECTRA` records viewed.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.models import AERecordRow, Upload
from backend.services import ae_store
from backend.services.ae_features import spectrum
from backend.services.ae_record_features import instrument_band
from backend.services.downsample import minmax
from sim_core import ae

# Chosen because the largest accepted record (50 MB of float32, 12.5 M samples) needs
# 150 MB here and must fit, and two 10 M-sample records (120 MB each) should too.
MAX_BYTES = 256 * 2**20
SPECTRA = 32  # spectrum answers kept; ~100 KB of JSON-ready lists each at 4000 points

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class Filtered:
    """One record as the waveform view shows it: samples in V, float32.

    ``raw`` as recorded; ``filtered`` band-passed over the whole record (zero phase, so a
    zoomed window has no edge effects), or only mean-removed when ``band_hz`` is
    ``(None, None)`` (Vallen transients, filtered by the instrument); ``envelope`` its
    analytic-signal magnitude. Sample ``k`` lies at ``(k - pretrigger) / fs`` s from the
    trigger.
    """

    fs: float
    pretrigger: int
    band_hz: tuple[float | None, float | None]
    raw: F32
    filtered: F32
    envelope: F32

    @property
    def nbytes(self) -> int:
        return self.raw.nbytes + self.filtered.nbytes + self.envelope.nbytes


def filtered_record(
    raw: NDArray[np.floating],
    *,
    fs: float,
    pretrigger: int,
    band_hz: tuple[float | None, float | None],
) -> Filtered:
    """Band-pass (``ae.bandpass``, sosfiltfilt) and envelope (``ae.envelope``) of ``raw``."""
    x = np.asarray(raw, dtype=np.float64)
    low, high = band_hz
    if low is None and high is None:
        filtered = x - x.mean()
    else:
        filtered = ae.bandpass(x, fs=fs, low_hz=low, high_hz=high)
    env = ae.envelope(filtered)
    return Filtered(
        fs=fs,
        pretrigger=pretrigger,
        band_hz=band_hz,
        raw=np.asarray(raw, dtype=np.float32),
        filtered=filtered.astype(np.float32),
        envelope=env.astype(np.float32),
    )


class FilteredCache:
    """A thread-safe LRU of :class:`Filtered` records bounded by ``max_bytes`` in total.

    A record larger than the whole budget is computed and returned but not kept.
    Computations run one at a time: each holds several float64 copies of its record, and
    two at once would double that peak.
    """

    def __init__(self, max_bytes: int = MAX_BYTES) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = max_bytes
        self._items: OrderedDict[Hashable, Filtered] = OrderedDict()
        self._lock = threading.Lock()
        self._compute_lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    @property
    def nbytes(self) -> int:
        with self._lock:
            return sum(v.nbytes for v in self._items.values())

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)

    def _lookup(self, key: Hashable) -> Filtered | None:
        with self._lock:
            value = self._items.get(key)
            if value is not None:
                self._items.move_to_end(key)
            return value

    def get(self, key: Hashable, compute: Callable[[], Filtered]) -> Filtered:
        """The cached record for ``key``, else ``compute()`` once and keep it."""
        value = self._lookup(key)
        if value is not None:
            self.hits += 1
            return value
        with self._compute_lock:
            value = self._lookup(key)  # computed by the request we waited for
            if value is not None:
                self.hits += 1
                return value
            self.misses += 1
            value = compute()
        if value.nbytes <= self.max_bytes:
            with self._lock:
                self._items[key] = value
                total = sum(v.nbytes for v in self._items.values())
                while total > self.max_bytes:
                    _, old = self._items.popitem(last=False)
                    total -= old.nbytes
        return value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


CACHE = FilteredCache()


def index_window(
    n: int, fs: float, pretrigger: int, t_min: float | None, t_max: float | None
) -> slice:
    """Sample indices with ``t_min <= t <= t_max`` plus one beyond each edge, for the grid
    ``t_k = (k - pretrigger) / fs`` (the same slice as ``downsample.window`` on that grid)."""
    lo = 0 if t_min is None else int(np.ceil(t_min * fs + pretrigger - 1e-9))
    hi = n if t_max is None else int(np.floor(t_max * fs + pretrigger + 1e-9)) + 1
    lo, hi = min(max(lo, 0), n), min(max(hi, 0), n)
    return slice(max(lo - 1, 0), min(hi + 1, n))


def waveform_payload(
    rec: Filtered,
    *,
    record: int,
    max_points: int,
    t_min: float | None = None,
    t_max: float | None = None,
) -> dict[str, Any]:
    """Raw, filtered and envelope within ``[t_min, t_max]`` (s from the trigger), each
    min/max-reduced to ``max_points``: the JSON of ``GET /uploads/{id}/waveform``."""
    n = rec.raw.size
    part = index_window(n, rec.fs, rec.pretrigger, t_min, t_max)
    t = (np.arange(part.start, part.stop, dtype=np.float64) - rec.pretrigger) / rec.fs
    low, high = rec.band_hz
    out: dict[str, Any] = {
        "record": record,
        "fs_hz": rec.fs,
        "n": int(n),
        "band_hz": list(ae.effective_band(rec.fs, low, high)),
    }
    for name, y in (("raw", rec.raw), ("filtered", rec.filtered), ("envelope", rec.envelope)):
        t_d, y_d = minmax(t, y[part], max_points)
        out[name] = {"t": t_d.tolist(), "v": y_d.tolist()}
    return out


def cached_record(upload: Upload, row: AERecordRow, cache: FilteredCache = CACHE) -> Filtered:
    """``row`` filtered for the waveform view, from ``cache`` when it was viewed lately.

    Keyed by the upload's content hash and the record row (a re-parsed upload gets new
    rows) and the band; the samples (``row.samples``) are read only on a miss.
    """
    band = instrument_band(upload.kind)
    key = (upload.sha256, row.id, row.index, row.n, row.sample_rate_hz, row.pretrigger, band)
    return cache.get(
        key,
        lambda: filtered_record(
            ae_store.samples(row), fs=row.sample_rate_hz, pretrigger=row.pretrigger, band_hz=band
        ),
    )


_spectra: OrderedDict[Hashable, dict[str, Any]] = OrderedDict()
_spectra_lock = threading.Lock()


def cached_spectrum(upload: Upload, row: AERecordRow, max_points: int) -> dict[str, Any]:
    """``ae_features.spectrum(row, max_points)``, kept for the last :data:`SPECTRA` asked."""
    key = (upload.sha256, row.id, row.index, row.n, row.sample_rate_hz, max_points)
    with _spectra_lock:
        if key in _spectra:
            _spectra.move_to_end(key)
            return _spectra[key]
    value = spectrum(row, max_points)
    with _spectra_lock:
        _spectra[key] = value
        while len(_spectra) > SPECTRA:
            _spectra.popitem(last=False)
    return value
