"""What an AE reader returns: the record and capture types, and the checks every reader
applies to them (readers import this, not :mod:`backend.ingest.ae_records`, which imports
the readers)."""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.ingest.errors import IngestError


@dataclass(frozen=True, eq=False)
class AERecord:
    """One AE record (a triggered capture of one channel, or one Vallen transient).

    Attributes
    ----------
    samples
        Samples at the sensor, V (float32 when the source has <= 24 bits, else float64).
    sample_rate_hz
        Sample rate, Hz.
    pretrigger
        Samples recorded before the trigger point (0 when unknown or none).
    channel
        Channel name as the file gives it (``"1"`` for Vallen channel 1, ``"Ch1"``, ...).
    index
        Position of the capture in the file (records of several channels of one capture share
        it).
    timestamp
        Absolute time of the first sample, timezone-aware UTC when the file says so, naive
        (instrument local time) when it gives no zone, ``None`` when unknown.
    time_s
        Time of the trigger from the start of the acquisition, s (Vallen), else ``None``.
    threshold_v
        Detection threshold the instrument used, V, else ``None``.
    """

    samples: NDArray[np.floating]
    sample_rate_hz: float
    pretrigger: int = 0
    channel: str = "1"
    index: int = 0
    timestamp: dt.datetime | None = None
    time_s: float | None = None
    threshold_v: float | None = None
    # The samples are, unchanged, the float32 little-endian values at this byte offset of
    # the file read (a float32 .npy): stored by reference to the file, not copied.
    source_byte_offset: int | None = None

    def __post_init__(self) -> None:
        if self.samples.ndim != 1 or self.samples.size == 0:
            raise ValueError(f"samples must be a non-empty 1-D array, got {self.samples.shape}")
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be finite and > 0, got {self.sample_rate_hz}")
        if not 0 <= self.pretrigger <= self.samples.size:
            raise ValueError(f"pretrigger {self.pretrigger} outside 0..{self.samples.size}")

    @property
    def duration_s(self) -> float:
        """Record length, s."""
        return self.samples.size / self.sample_rate_hz


@dataclass(frozen=True, eq=False)
class AECapture:
    """What one AE file holds.

    Attributes
    ----------
    kind
        The format (one of :data:`backend.ingest.ae_records.KINDS`).
    records
        The records in file order (empty for a Vallen ``.pridb``, which holds only hits).
    metadata
        The file's own header / properties, JSON-ready (str, int, float, bool, lists, dicts).
    instrument_hits
        The instrument's own hit table (Vallen ``.pridb``), one dict per hit in SI units:
        ``time_s, channel, amplitude_v, amplitude_db, duration_s, rise_time_s, energy_eu,
        signal_strength_vs, rms_v, counts, threshold_v, trai``; ``None`` when the file has none.
    """

    kind: str
    records: tuple[AERecord, ...]
    metadata: dict[str, Any] = field(default_factory=dict)
    instrument_hits: list[dict[str, Any]] | None = None


def finite_samples(samples: NDArray[Any], what: str) -> NDArray[np.floating]:
    """``samples`` as a 1-D float array, refusing NaN/inf (422 naming ``what``)."""
    a = np.asarray(samples)
    if a.dtype.kind not in "fiub":
        raise IngestError(f"{what}: samples are {a.dtype}, not numbers")
    if a.dtype.kind != "f":
        a = a.astype(np.float32 if a.dtype.itemsize <= 2 else np.float64)
    a = np.ascontiguousarray(a.reshape(-1))
    if a.size == 0:
        raise IngestError(f"{what}: no samples")
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise IngestError(f"{what}: sample {bad} is {a[bad]}, not a finite number")
    return a


def make_record(what: str, **kwargs: Any) -> AERecord:
    """An :class:`AERecord`, its validation errors as 422 naming ``what``."""
    try:
        return AERecord(**kwargs)
    except ValueError as e:
        raise IngestError(f"{what}: {e}") from e
