"""The ``ae_features`` job and the AE spectrum of stored records (the waveform view: ae_waveform).

Hit threshold, in order: the form field ``threshold_v`` of the upload (kept in the
job's args), the record's own (Vallen acquisition threshold), else
:data:`AUTO_THRESHOLD_FACTOR` x the RMS of the quietest 10 ms window of the band-passed
record — chosen because that window is the best estimate of the noise floor inside one
record (the ASL idea), and 5x keeps Gaussian noise crossings rare (P(|x| > 5 sigma) ~ 6e-7).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session, defer

from backend.jobs.runner import JobContext
from backend.models import AERecordRow, Job, Upload
from backend.services import ae_store
from backend.services.comparison import get_result, store_result
from backend.services.downsample import minmax, minmax_indices
from sim_core import ae

FEATURES = "ae_features"
AUTO_THRESHOLD_FACTOR = 5.0
ENVELOPE_POINTS = 4000  # per record kept for the trend and position views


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


def envelope_points(n_records: int) -> int:
    """Envelope samples kept per record: 4000, fewer for big captures so that one capture's
    stored envelopes stay under ~500 000 points (4 MB as float32 t and v): the blob is
    written in one piece, and its copies must not weigh on the server."""
    return max(256, min(4000, 500_000 // max(n_records, 1)))


def run_features_job(ctx: JobContext) -> None:
    """Job handler ``ae_features``: every record's features, hits and reduced envelope.

    Records are loaded one at a time (a capture of thousands of records never sits in
    memory whole); the stored envelopes are float32 and bounded by :func:`envelope_points`.
    Records in a samples file (beside SQLite) are computed in a child process
    (:mod:`backend.services.ae_features_child`): a 12.5 M-sample record needs ~200 MB
    while it is processed, and the server's memory should not keep that high-water mark.
    """
    with ctx.db.read() as session:
        upload = session.get_one(Upload, ctx.upload_id)
        job = session.get_one(Job, ctx.job_id)
        given = job.args.get("threshold_v") if job.args else None
        band = instrument_band(upload.kind)
        rows = session.scalars(
            select(AERecordRow)
            .options(defer(AERecordRow.samples))
            .where(AERecordRow.upload_id == ctx.upload_id)
            .order_by(AERecordRow.index)
        ).all()
    keep = envelope_points(len(rows))
    specs = [RecordSpec.of(row, given, band, keep) for row in rows]

    def progress(done: int) -> None:
        ctx.progress(done / len(rows), f"record {done} of {len(rows)}")

    if rows and all(ae_store.has_samples_file(row) for row in rows):
        from backend.services.ae_features_child import compute_in_child

        results = compute_in_child(specs, progress)
    else:
        results = []
        for k, (row, spec) in enumerate(zip(rows, specs, strict=True)):
            with ctx.db.read() as session:
                full = session.get_one(AERecordRow, row.id)
            results.append(record_features(ae_store.samples(full, np.float32), spec))
            progress(k + 1)
    records: list[dict[str, Any]] = []
    envelopes: dict[str, np.ndarray] = {}
    for k, (row, (features, t_env, v_env)) in enumerate(zip(rows, results, strict=True)):
        records.append({**_row_payload(row), **features})
        if t_env is not None and v_env is not None:
            envelopes[f"{k}.t"] = t_env
            envelopes[f"{k}.v"] = v_env
    payload = {"units": _units(), "records": records}
    buf = io.BytesIO()
    np.savez_compressed(buf, **envelopes)  # type: ignore[arg-type]
    store_result(ctx.db, ctx.upload_id, FEATURES, payload, buf.getvalue())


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


Reduced = tuple[dict[str, Any], np.ndarray | None, np.ndarray | None]


def record_features(x: np.ndarray, spec: RecordSpec) -> Reduced:
    """One record's feature payload and its min/max-reduced envelope ``(t s, v V)``."""
    # the auto threshold comes from the same band-passed record as the hits (one pass)
    f = ae.compute_features(
        x,
        spec.fs,
        band_hz=spec.band,
        threshold=spec.threshold_v,
        threshold_from_noise=None if spec.threshold_v is not None else AUTO_THRESHOLD_FACTOR,
        envelope_step=envelope_step(spec.fs, spec.band),
    )
    if f.envelope is None:
        return _feature_payload(f), None, None
    at = minmax_indices(f.envelope, spec.envelope_points)  # no time array of the record
    t_env = (at * (f.envelope_step / spec.fs)).astype(np.float32)
    return _feature_payload(f), t_env, f.envelope[at].astype(np.float32)


def _row_payload(row: AERecordRow) -> dict[str, Any]:
    return {
        "index": row.index,
        "channel": row.channel,
        "time": row.timestamp.isoformat() if row.timestamp else None,
        "time_s": row.time_s,
        "pretrigger": row.pretrigger,
    }


def _feature_payload(f: ae.AEFeatures) -> dict[str, Any]:
    scalars = {k: _num(v) for k, v in f.scalars().items() if k != "band_hz"}
    edges = f.band_edges_hz
    hits = f.hits
    return {
        **scalars,
        "band_hz": [_num(b) for b in f.band_hz],
        "rms_windows": [_num(v) for v in f.rms_windows],
        "bands": [
            {"f_lo_hz": float(lo), "f_hi_hz": float(hi), "energy": float(e)}
            for lo, hi, e in zip(edges[:-1], edges[1:], f.band_energies, strict=True)
        ],
        "hits": [
            {
                "arrival_s": float(hits.arrival_s[i]),
                "amplitude_v": float(hits.amplitude_v[i]),
                "amplitude_db": float(hits.amplitude_db[i]),
                "rise_time_s": float(hits.rise_time_s[i]),
                "duration_s": float(hits.duration_s[i]),
                "counts": int(hits.counts[i]),
                "counts_to_peak": int(hits.counts_to_peak[i]),
                "energy": float(hits.energy[i]),
                "energy_eu": float(hits.energy[i] / ae.EU_V2S),
                "signal_strength": float(hits.signal_strength[i]),
            }
            for i in range(hits.start.size)
        ],
    }


def _num(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _units() -> dict[str, str]:
    return {
        **ae.UNITS,
        "arrival_s": "s",
        "amplitude_v": "V",
        "amplitude_db": "dB_AE",
        "rise_time_s": "s",
        "duration_s": "s",
        "counts": "1",
        "time_s": "s",
    }


def get_record(session: Session, upload_id: int, index: int) -> AERecordRow:
    """One record of an upload (only its samples are loaded)."""
    row = session.scalar(
        select(AERecordRow).where(AERecordRow.upload_id == upload_id, AERecordRow.index == index)
    )
    if row is not None:
        return row
    n = session.scalar(select(func.count()).where(AERecordRow.upload_id == upload_id)) or 0
    if n == 0:
        raise LookupError(f"upload {upload_id} holds no AE records")
    raise LookupError(f"record {index} out of range: upload {upload_id} has records 0..{n - 1}")


def spectrum(row: AERecordRow, max_points: int) -> dict[str, Any]:
    """Amplitude spectrum (nf = largest power of two <= N) and 50 kHz band energies."""
    x = ae_store.samples(row)
    fs = row.sample_rate_hz
    f_hz, amp = ae.amplitude_spectrum(x - x.mean(), fs=fs)
    f_d, a_d = minmax(f_hz, amp, max_points)
    edges = ae.band_edges(fs)
    energies = ae.band_energies(x - x.mean(), fs=fs)
    return {
        "record": row.index,
        "fs_hz": fs,
        "nf": ae.fft_length(x.size),
        "f_hz": f_d.tolist(),
        "amplitude": a_d.tolist(),
        "bands": [
            {"f_lo_hz": float(lo), "f_hi_hz": float(hi), "energy": float(e)}
            for lo, hi, e in zip(edges[:-1], edges[1:], energies, strict=True)
        ],
    }


def features_payload(session: Session, upload_id: int) -> dict[str, Any] | None:
    result = get_result(session, upload_id, FEATURES)
    return None if result is None else result.payload
