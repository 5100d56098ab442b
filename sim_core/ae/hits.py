"""Hits by threshold, with hit-definition and hit-lockout times (EN 1330-9).

Terms (EN 1330-9, as used by vallenae and the thesis's Table 7-1):

- *threshold crossing*: a sample with ``|x| >= threshold``.
- *hit*: starts at a threshold crossing while the channel is armed and ends at the last
  crossing that is followed by none for the hit-definition time ``HDT`` (Vallen: "duration
  discrimination time", DDT). The channel is then locked for the hit-lockout time ``HLT``
  (Vallen: rearm time) counted from the moment the end is known (last crossing + HDT);
  crossings during the lockout belong to no hit.
- *arrival*: time of the first crossing; *amplitude*: largest ``|x|`` in the hit;
  *rise time*: first crossing to peak; *duration*: first to last crossing;
  *counts*: positive-going crossings of ``+threshold`` (``x[k-1] < thr <= x[k]``) between
  the first and last crossing; *counts to peak*: those up to the peak;
  *energy*: ``sum x^2 / fs`` from first to last crossing; *signal strength*:
  ``sum |x| / fs`` over the same samples.

This module is the plain (numpy) definition; :mod:`sim_core.ae._kernels` computes the same in
one compiled pass and is tested against it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.ae.statistics import EU_V2S, amplitude_db, window_samples

#: Default hit-definition time, s. Chosen because: the DDT of the Vallen sample acquisition
#: in tests/data (250 us), which separates its hits exactly as the instrument did.
HDT_S = 250e-6
#: Default hit-lockout time, s. Chosen equal to HDT so the ringing tail of a burst does not
#: open a second hit.
HLT_S = 250e-6


class Hits(NamedTuple):
    """Hits of one record, one array element per hit (columns, SI units)."""

    start: NDArray[np.int64]
    """Index of the first threshold crossing."""
    stop: NDArray[np.int64]
    """Index of the last threshold crossing (inclusive)."""
    peak: NDArray[np.int64]
    """Index of the peak ``|x|``."""
    arrival_s: NDArray[np.float64]
    """Arrival time from the record start, s."""
    amplitude_v: NDArray[np.float64]
    """Peak amplitude, V."""
    rise_time_s: NDArray[np.float64]
    """Rise time, s."""
    duration_s: NDArray[np.float64]
    """Duration, s."""
    counts: NDArray[np.int64]
    """Counts, 1."""
    counts_to_peak: NDArray[np.int64]
    """Counts up to and including the peak sample, 1."""
    energy: NDArray[np.float64]
    """Energy, V^2 s."""
    signal_strength: NDArray[np.float64]
    """Signal strength, V s."""

    @property
    def amplitude_db(self) -> NDArray[np.float64]:
        """Peak amplitude in dB_AE (re 1 uV)."""
        return np.asarray(amplitude_db(self.amplitude_v), dtype=np.float64).reshape(-1)

    @property
    def energy_eu(self) -> NDArray[np.float64]:
        """Energy in Vallen eu (1e-14 V^2 s)."""
        return self.energy / EU_V2S

    def as_rows(self) -> list[dict[str, Any]]:
        """One plain dict per hit (JSON-ready, SI units plus ``amplitude_db``, ``energy_eu``)."""
        cols = self._asdict() | {"amplitude_db": self.amplitude_db, "energy_eu": self.energy_eu}
        return [{k: v[i].item() for k, v in cols.items()} for i in range(self.start.size)]


def empty_hits() -> Hits:
    """A :class:`Hits` with no hit."""
    i = np.zeros(0, dtype=np.int64)
    f = np.zeros(0, dtype=np.float64)
    return Hits(i, i, i, f, f, f, f, i, i, f, f)


def hit_bounds(
    x: ArrayLike, *, fs: float, threshold: float, hdt_s: float = HDT_S, hlt_s: float = HLT_S
) -> list[tuple[int, int]]:
    """First and last crossing index of every hit (see the module docstring for the rules).

    Parameters
    ----------
    x
        Samples, V (band-passed).
    fs
        Sample rate, Hz.
    threshold
        Detection threshold, V (> 0).
    hdt_s, hlt_s
        Hit-definition and hit-lockout time, s.
    """
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0 V, got {threshold}")
    a = np.asarray(x)
    hdt = window_samples(fs, hdt_s)
    hlt = round(hlt_s * fs)
    idx = np.flatnonzero(np.abs(a) >= threshold)
    bounds: list[tuple[int, int]] = []
    pos = 0
    while pos < idx.size:
        first = int(idx[pos])
        gaps = np.flatnonzero(np.diff(idx[pos:]) > hdt)
        end = pos + (int(gaps[0]) if gaps.size else idx.size - 1 - pos)
        last = int(idx[end])
        bounds.append((first, last))
        pos = int(np.searchsorted(idx, last + hdt + hlt, side="right"))
    return bounds


def counts(x: ArrayLike, *, threshold: float, start: int = 0, stop: int | None = None) -> int:
    """Positive-going crossings ``x[k-1] < thr <= x[k]`` for ``start <= k <= stop``, 1.

    ``x[start]`` counts when it is at or above the threshold and ``x[start - 1]`` is below (or
    ``start`` is 0). ``vallenae.features.counts(x[start - 1 : stop + 1], thr)`` is the same.
    """
    a = np.asarray(x)
    stop = a.size - 1 if stop is None else stop
    above = a[max(start - 1, 0) : stop + 1] >= threshold
    n = int(np.count_nonzero(~above[:-1] & above[1:]))
    if start == 0 and above.size and above[0]:
        n += 1
    return n


def detect_hits(
    x: ArrayLike, *, fs: float, threshold: float, hdt_s: float = HDT_S, hlt_s: float = HLT_S
) -> Hits:
    """Hits of a record and their features (EN 1330-9; definitions in the module docstring).

    Parameters
    ----------
    x
        Samples, V (band-passed, mean removed).
    fs
        Sample rate, Hz.
    threshold
        Detection threshold, V; ``amplitude_db`` of it is the threshold in dB_AE.
    hdt_s, hlt_s
        Hit-definition and hit-lockout times, s.

    Returns
    -------
    Hits
        Columns of hit features in SI units.
    """
    a = np.asarray(x, dtype=np.float64)
    bounds = hit_bounds(a, fs=fs, threshold=threshold, hdt_s=hdt_s, hlt_s=hlt_s)
    if not bounds:
        return empty_hits()
    rows = []
    for first, last in bounds:
        seg = a[first : last + 1]
        peak = first + int(np.argmax(np.abs(seg)))
        rows.append(
            (
                first,
                last,
                peak,
                first / fs,
                float(abs(a[peak])),
                (peak - first) / fs,
                (last - first) / fs,
                counts(a, threshold=threshold, start=first, stop=last),
                counts(a, threshold=threshold, start=first, stop=peak),
                float(np.dot(seg, seg)) / fs,
                float(np.sum(np.abs(seg))) / fs,
            )
        )
    cols = list(zip(*rows, strict=True))

    def i64(k: int) -> NDArray[np.int64]:
        return np.asarray(cols[k], dtype=np.int64)

    def f64(k: int) -> NDArray[np.float64]:
        return np.asarray(cols[k], dtype=np.float64)

    return Hits(
        i64(0), i64(1), i64(2), f64(3), f64(4), f64(5), f64(6), i64(7), i64(8), f64(9), f64(10)
    )
