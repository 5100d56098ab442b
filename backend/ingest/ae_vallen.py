"""Vallen AMSY files (vallenae): ``.tradb`` transients and the ``.pridb`` hit table.

A ``.tradb`` alone is a complete capture: one record per transient (TRAI, listed in
``metadata["trai"]`` in record order), samples in V
(stored as int16 or FLAC and scaled by vallenae), with the hit's channel, threshold,
pre-trigger and time since the acquisition start. A ``.pridb`` holds what the instrument
computed itself (hits, parametric and status data, markers); it is read as a capture without
records whose ``instrument_hits`` can be shown beside our own features (matched by TRAI).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import pathlib
import secrets
import sqlite3
from collections.abc import Iterator
from typing import Any

import numpy as np
import vallenae as vae

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError


def _uri(path: pathlib.Path) -> str:
    return f"{path.resolve().as_uri()}?mode=ro"


@contextlib.contextmanager
def _with_suffix(path: pathlib.Path, suffix: str) -> Iterator[str]:
    """``path`` under a name ending in ``suffix`` (vallenae insists; stored uploads may not).

    A symlink in a fresh directory: no file data is written (the sandbox forbids that, and
    :mod:`tempfile` would test the directory by writing one).
    """
    if path.suffix.lower() == suffix:
        yield str(path)
        return
    folder = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"axiswatch-{secrets.token_hex(8)}")
    os.mkdir(folder, 0o700)
    link = os.path.join(folder, "capture" + suffix)
    try:
        os.symlink(path.resolve(), link)
        yield link
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(link)
        os.rmdir(folder)


def _check_tables(path: pathlib.Path, needed: set[str]) -> None:
    try:
        with sqlite3.connect(_uri(path), uri=True) as con:
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
    except sqlite3.DatabaseError as e:
        raise IngestError(f"corrupt SQLite database: {e}") from e
    missing = needed - tables
    if missing:
        raise IngestError(f"not a Vallen database: tables {sorted(missing)} missing", 415)


def read(
    path: pathlib.Path, *, kind: str = "vallen_tradb", sample_rate_hz: float | None = None
) -> AECapture:
    """Read a Vallen ``.tradb`` (``kind="vallen_tradb"``) or ``.pridb`` (``"vallen_pridb"``).

    ``sample_rate_hz`` is ignored: every transient stores its own.

    Raises
    ------
    IngestError
        415 when Vallen's tables are missing, 422 for corrupt content.
    """
    if kind == "vallen_pridb":
        return _read_pridb(path)
    _check_tables(path, {"tr_data", "tr_params", "tr_globalinfo"})
    records: list[AERecord] = []
    trais: list[int] = []
    with _with_suffix(path, ".tradb") as name, vae.io.TraDatabase(name) as tra:
        info = {k: _plain(v) for k, v in tra.globalinfo().items()}
        for i, rec in enumerate(tra.iread()):
            what = f"transient TRAI {rec.trai}"
            trais.append(int(rec.trai))
            records.append(
                make_record(
                    what,
                    samples=finite_samples(rec.data, what),
                    sample_rate_hz=float(rec.samplerate),
                    pretrigger=int(rec.pretrigger),
                    channel=str(rec.channel),
                    index=i,
                    time_s=float(rec.time),
                    threshold_v=float(rec.threshold),
                )
            )
    meta = {"globalinfo": info, "trai": trais}
    return AECapture(kind="vallen_tradb", records=tuple(records), metadata=meta)


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v if isinstance(v, (str, int, float, bool)) or v is None else str(v)


def _read_pridb(path: pathlib.Path) -> AECapture:
    _check_tables(path, {"ae_data", "ae_params", "ae_globalinfo"})
    hits: list[dict[str, Any]] = []
    markers: list[dict[str, Any]] = []
    with _with_suffix(path, ".pridb") as name, vae.io.PriDatabase(name) as pri:
        info = {k: _plain(v) for k, v in pri.globalinfo().items()}
        for h in pri.iread_hits():
            hits.append(
                {
                    "time_s": float(h.time),
                    "channel": str(h.channel),
                    "trai": int(h.trai) if h.trai is not None else None,
                    "amplitude_v": float(h.amplitude),
                    "amplitude_db": float(vae.features.amplitude_to_db(h.amplitude)),
                    "duration_s": float(h.duration),
                    "rise_time_s": float(h.rise_time) if h.rise_time is not None else None,
                    "energy_eu": float(h.energy),
                    "signal_strength_vs": float(h.signal_strength) * 1e-9
                    if h.signal_strength is not None
                    else None,
                    "rms_v": float(h.rms),
                    "counts": int(h.counts) if h.counts is not None else None,
                    "threshold_v": float(h.threshold) if h.threshold is not None else None,
                }
            )
        for m in pri.iread_markers():
            markers.append({"time_s": float(m.time), "type": int(m.set_type), "data": m.data})
    start = next((m["data"] for m in markers if m["type"] == 5 and m["data"]), None)
    meta = {"globalinfo": info, "markers": markers, "start": start}
    return AECapture(kind="vallen_pridb", records=(), metadata=meta, instrument_hits=hits)


def acquisition_start(capture: AECapture) -> dt.datetime | None:
    """The acquisition start written in a ``.pridb``'s date marker (local time, naive)."""
    start = capture.metadata.get("start")
    if not start:
        return None
    try:
        return dt.datetime.fromisoformat(str(start))
    except ValueError:
        return None


def match_instrument_hits(tradb: AECapture, pridb: AECapture) -> list[dict[str, Any] | None]:
    """The ``.pridb`` hit row of each ``.tradb`` record (by TRAI), ``None`` where there is none.

    Both captures may come in separate uploads; the TRAI ties a transient to its hit.
    """
    by_trai = {h["trai"]: h for h in pridb.instrument_hits or [] if h.get("trai") is not None}
    return [by_trai.get(trai) for trai in tradb.metadata.get("trai", [])]
