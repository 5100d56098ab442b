"""The ``ae_features`` job and the AE spectrum of stored records (the waveform view:
ae_waveform); one record's features: :mod:`backend.services.ae_record_features`."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session, defer

from backend.jobs.runner import JobContext
from backend.models import AERecordRow, Job, Upload
from backend.payloads.ae import AEBand, AEFeaturesPayload, AESpectrumOut
from backend.services import ae_store
from backend.services.ae_features_child import compute_in_child
from backend.services.ae_record_features import (
    RecordSpec,
    instrument_band,
    record_features,
)
from backend.services.downsample import minmax
from backend.storage import results
from backend.storage.results import ResultKind
from sim_core import ae

ENVELOPE_POINTS = 4000  # per record kept for the trend and position views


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
        computed = compute_in_child(specs, progress)
    else:
        computed = []
        for k, (row, spec) in enumerate(zip(rows, specs, strict=True)):
            with ctx.db.read() as session:
                full = session.get_one(AERecordRow, row.id)
            computed.append(record_features(ae_store.samples(full, np.float32), spec))
            progress(k + 1)
    records: list[dict[str, Any]] = []
    envelopes: dict[str, np.ndarray] = {}
    for k, (row, (fields, t_env, v_env)) in enumerate(zip(rows, computed, strict=True)):
        records.append({**_row_fields(row), **fields})
        if t_env is not None and v_env is not None:
            envelopes[f"{k}.t"] = t_env
            envelopes[f"{k}.v"] = v_env
    # validated once for the whole capture (pydantic-core), stored as the model dumps it
    payload = AEFeaturesPayload.model_validate({"units": _units(), "records": records})
    buf = io.BytesIO()
    np.savez_compressed(buf, **envelopes)  # type: ignore[arg-type]
    stored = payload.model_dump(mode="json")
    results.store(ctx.db, ctx.upload_id, ResultKind.AE_FEATURES, stored, buf.getvalue())


def _row_fields(row: AERecordRow) -> dict[str, Any]:
    """Where a record sits in its capture: the :class:`AERecord` fields from its row."""
    return {
        "index": row.index,
        "channel": row.channel,
        "time": row.timestamp.isoformat() if row.timestamp else None,
        "time_s": row.time_s,
        "pretrigger": row.pretrigger,
    }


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
    """Amplitude spectrum (nf = largest power of two <= N) and 50 kHz band energies: an
    :class:`~backend.payloads.ae.AESpectrumOut` as JSON-ready values (kept in a cache)."""
    x = ae_store.samples(row)
    fs = row.sample_rate_hz
    f_hz, amp = ae.amplitude_spectrum(x - x.mean(), fs=fs)
    f_d, a_d = minmax(f_hz, amp, max_points)
    edges = ae.band_edges(fs).tolist()
    energies = ae.band_energies(x - x.mean(), fs=fs).tolist()
    out = AESpectrumOut.model_construct(
        record=row.index,
        fs_hz=fs,
        nf=ae.fft_length(x.size),
        f_hz=f_d.tolist(),
        amplitude=a_d.tolist(),
        bands=[
            AEBand(f_lo_hz=lo, f_hi_hz=hi, energy=e)
            for lo, hi, e in zip(edges[:-1], edges[1:], energies, strict=True)
        ],
    )
    return out.model_dump()


def features_payload(session: Session, upload_id: int) -> AEFeaturesPayload | None:
    """The upload's stored AE features, or None while there are none."""
    result = results.get(session, upload_id, ResultKind.AE_FEATURES)
    return None if result is None else AEFeaturesPayload.model_validate(result.payload)
