"""The result of :func:`~sim_core.ae.compute_features`: one record's features, named, in SI."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from sim_core.ae.hits import Hits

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
