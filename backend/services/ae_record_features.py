"""One AE record's features as stored: what the ``ae_features`` job computes per record,
here or in a child process (:mod:`backend.services.ae_features_child`).

Hit threshold, in order: the form field ``threshold_v`` of the upload (kept in the
job's args), the record's own (Vallen acquisition threshold), else
:data:`AUTO_THRESHOLD_FACTOR` x the RMS of the quietest 10 ms window of the band-passed
record — chosen because that window is the best estimate of the noise floor inside one
record (the ASL idea), and 5x keeps Gaussian noise crossings rare (P(|x| > 5 sigma) ~ 6e-7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from backend.models import AERecordRow
from backend.payloads.ae import AERecordFeatures
from backend.services import ae_store
from backend.services.downsample import minmax_indices
from sim_core import ae

AUTO_THRESHOLD_FACTOR = 5.0


def instrument_band(kind: str) -> tuple[float | None, float | None]:
    """The band-pass to apply: none for Vallen transients (the AMSY front end filtered them
    already), else the thesis's 50-500 kHz (sec. 7.3.1.1)."""
    return (None, None) if kind.startswith("vallen") else ae.BAND_HZ


def envelope_step(fs: float, band: tuple[float | None, float | None]) -> int:
    """Envelope samples every ``step`` samples: the envelope of the band-passed record is
    band-limited to the pass band's width, so sampling it at 2.5x the upper edge loses no
    peak worth drawing (its values there are exact), and a 10 MHz record's envelope costs
    an eighth of the memory; 1 for a 1 MHz record or when there is no upper edge."""
    high = ae.effective_band(fs, *band)[1] if band != (None, None) else None
    return 1 if high is None else max(1, int(fs // (2.5 * high)))


@dataclass(frozen=True)
class RecordSpec:
    """What computing one record's features needs besides its samples (picklable)."""

    fs: float
    band: tuple[float | None, float | None]
    threshold_v: float | None  # None: AUTO_THRESHOLD_FACTOR x the noise floor
    envelope_points: int
    offset: int = 0  # first float32 value in the samples file
    n: int = 0
    path: str = ""  # the samples file ("": the samples are a BLOB of the row)

    @classmethod
    def of(
        cls,
        row: AERecordRow,
        given: float | None,
        band: tuple[float | None, float | None],
        keep: int,
    ) -> RecordSpec:
        own = row.threshold_v if row.threshold_v is not None and row.threshold_v > 0 else None
        return cls(
            row.sample_rate_hz,
            band,
            given if given is not None else own,
            keep,
            int(row.samples_offset or 0),
            row.n,
            ae_store.samples_path(row) if ae_store.has_samples_file(row) else "",
        )


# A record's feature_fields and its reduced envelope (t s, v V): picklable, small
Reduced = tuple[dict[str, Any], np.ndarray | None, np.ndarray | None]


def compute_options(spec: RecordSpec) -> dict[str, Any]:
    """The keyword arguments of :func:`sim_core.ae.compute_features` for a record of ``spec``
    (records with equal options can be computed as one batch)."""
    # the auto threshold comes from the same band-passed record as the hits (one pass)
    return {
        "band_hz": spec.band,
        "threshold": spec.threshold_v,
        "threshold_from_noise": None if spec.threshold_v is not None else AUTO_THRESHOLD_FACTOR,
        "envelope_step": envelope_step(spec.fs, spec.band),
    }


def record_features(x: np.ndarray, spec: RecordSpec) -> Reduced:
    """One record's :func:`feature_fields` and its min/max-reduced envelope ``(t s, v V)``."""
    return reduced(ae.compute_features(x, spec.fs, **compute_options(spec)), spec)


def reduced(f: ae.AEFeatures, spec: RecordSpec) -> Reduced:
    """A record's computed features as stored: the fields and the reduced envelope."""
    if f.envelope is None:
        return feature_fields(f), None, None
    at = minmax_indices(f.envelope, spec.envelope_points)  # no time array of the record
    t_env = (at * (f.envelope_step / spec.fs)).astype(np.float32)
    return feature_fields(f), t_env, f.envelope[at].astype(np.float32)


def feature_payload(f: ae.AEFeatures) -> AERecordFeatures:
    """The one serialiser of a record's features: :class:`sim_core.ae.AEFeatures` as the
    stored and served :class:`~backend.payloads.ae.AERecordFeatures` (validated)."""
    return AERecordFeatures.model_validate(feature_fields(f))


def feature_fields(f: ae.AEFeatures) -> dict[str, Any]:
    """The fields of :func:`feature_payload`'s model as plain JSON values (SI, non-finite
    as ``None``), before validation: what a child process sends back per record (a dict
    pickles ~4x faster than the model) and the ``ae_features`` job validates once into
    :class:`~backend.payloads.ae.AEFeaturesPayload`. Columns are converted with
    ``tolist`` once, not element by element (2.5x faster for a capture's hits)."""
    scalars = {k: num(v) for k, v in f.scalars().items()}
    scalars["band_hz"] = [num(b) for b in f.band_hz]
    edges = f.band_edges_hz.tolist()
    h = f.hits
    columns = {
        "arrival_s": h.arrival_s,
        "amplitude_v": h.amplitude_v,
        "amplitude_db": h.amplitude_db,
        "rise_time_s": h.rise_time_s,
        "duration_s": h.duration_s,
        "counts": h.counts,
        "counts_to_peak": h.counts_to_peak,
        "energy": h.energy,
        "energy_eu": h.energy / ae.EU_V2S,
        "signal_strength": h.signal_strength,
    }
    names = tuple(columns)
    rows = zip(*(c.tolist() for c in columns.values()), strict=True)
    return {
        **scalars,
        "rms_windows": [num(v) for v in f.rms_windows.tolist()],
        "bands": [
            {"f_lo_hz": lo, "f_hi_hz": hi, "energy": e}
            for lo, hi, e in zip(edges[:-1], edges[1:], f.band_energies.tolist(), strict=True)
        ],
        "hits": [dict(zip(names, row, strict=True)) for row in rows],
    }


def num(v: Any) -> Any:
    """A JSON number: numpy scalars as Python's, NaN and inf as ``None``."""
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v
