"""AE results: a capture's metadata (``ae_capture``), every record's features
(``ae_features``, what ``GET /uploads/{id}/features`` serves) and the per-record views.

Statistics are of the band-passed record, in SI (units in :data:`sim_core.ae.UNITS`, also
sent as the payload's ``units``); a value that is not finite (the ASL of an all-zero record
is -inf) is ``null``, JSON has no inf/NaN.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, Field
from typing_extensions import TypedDict  # pydantic needs this one on Python < 3.12

# A statistic of a record: null where it is not finite (e.g. kurtosis of an all-zero record).
Stat = float | None


# Bands and hits are TypedDicts, not models: a capture holds tens of thousands of them, and
# a model instance each made validating a capture ~6x slower (2000 records with 23k hits:
# 3.0 s against 0.5 s, measured under load); pydantic validates and documents them the same.
class AEBand(TypedDict):
    """One 50 kHz band of the record's spectrum (thesis sec. 7.3.1.2)."""

    f_lo_hz: Annotated[float, Field(description="lower band edge, Hz")]
    f_hi_hz: Annotated[float, Field(description="upper band edge, Hz")]
    energy: Annotated[float, Field(description="energy in the band, V^2 s")]


class AEHit(TypedDict):
    """One hit (threshold crossings joined by the hit definition time), EN 1330-9 terms."""

    arrival_s: Annotated[float, Field(description="first crossing from the record start, s")]
    amplitude_v: Annotated[float, Field(description="peak |x|, V")]
    amplitude_db: Annotated[float, Field(description="peak amplitude, dB_AE (re 1 uV)")]
    rise_time_s: Annotated[float, Field(description="first crossing to peak, s")]
    duration_s: Annotated[float, Field(description="first to last crossing, s")]
    counts: Annotated[int, Field(description="threshold crossings, 1")]
    counts_to_peak: Annotated[int, Field(description="crossings up to and with the peak, 1")]
    energy: Annotated[float, Field(description="energy, V^2 s")]
    energy_eu: Annotated[float, Field(description="energy, eu (1e-14 V^2 s)")]
    signal_strength: Annotated[float, Field(description="signal strength, V s")]


class AERecordFeatures(BaseModel):
    """The features of one record, as :func:`backend.services.ae_record_features.
    feature_payload` makes them from :class:`sim_core.ae.AEFeatures`."""

    fs: float = Field(description="sample rate, Hz")
    n_samples: int
    band_hz: list[float | None] = Field(description="band-pass edges, Hz; null: no edge")
    offset: Stat = Field(description="mean of the raw record, V")
    rms: Stat = Field(description="V")
    energy: Stat = Field(description="V^2 s")
    energy_eu: Stat = Field(description="eu (1e-14 V^2 s)")
    max: Stat = Field(description="V")
    min: Stat = Field(description="V")
    p2p: Stat = Field(description="peak to peak, V")
    mean: Stat = Field(description="V")
    variance: Stat = Field(description="V^2")
    std: Stat = Field(description="V")
    skewness: Stat = Field(description="1")
    kurtosis: Stat = Field(description="excess kurtosis, 1")
    max_rate: Stat = Field(description="largest |dx/dt|, V/s")
    signal_strength: Stat = Field(description="V s")
    asl: Stat = Field(description="average signal level, dB_AE")
    window_s: Stat = Field(description="length of the RMS windows, s")
    threshold: Stat = Field(description="hit threshold used, V")
    envelope_step: int = Field(description="envelope kept every envelope_step samples")
    em_spike_windows: int | None = Field(description="1 ms windows with an EM spike")
    rms_windows: list[Stat] = Field(description="RMS of each window_s window, V")
    bands: list[AEBand]
    hits: list[AEHit]


class AERecord(AERecordFeatures):
    """One record of a capture with its features (a row of the ``ae_features`` payload)."""

    index: int = Field(description="record index in the upload, from 0")
    channel: str = Field(description="the instrument channel, as the file names it")
    time: str | None = Field(description="the record's own time stamp (ISO 8601), if any")
    time_s: float | None = Field(description="offset from the capture start, s")
    pretrigger: int = Field(description="samples before the trigger")


class AEFeaturesPayload(BaseModel):
    """Stored ``ae_features`` result and ``GET /uploads/{id}/features``."""

    units: dict[str, str] = Field(description="field name -> unit")
    records: list[AERecord]


class AECapturePayload(BaseModel):
    """Stored ``ae_capture`` result: the file's own header and its instrument hit table."""

    metadata: dict[str, Any] = Field(description="the file's header / properties, as JSON")
    instrument_hits: list[dict[str, Any]] | None = Field(
        description="the instrument's hit table (Vallen .pridb), SI; null: the file has none"
    )


class Series(BaseModel):
    """A min/max-reduced series: ``t`` (s) and ``v`` (unit of the signal)."""

    t: list[float]
    v: list[float]


class AEWaveformOut(BaseModel):
    """``GET /uploads/{id}/waveform``: raw, band-passed and envelope of one record (V),
    t in s from the trigger."""

    record: int
    fs_hz: float
    n: int = Field(description="samples of the record")
    band_hz: list[float | None]
    raw: Series
    filtered: Series
    envelope: Series


class AESpectrumOut(BaseModel):
    """``GET /uploads/{id}/spectrum``: amplitude spectrum (V) and 50 kHz band energies."""

    record: int
    fs_hz: float
    nf: int = Field(description="FFT length (largest power of two <= samples)")
    f_hz: list[float]
    amplitude: list[float] = Field(description="V")
    bands: list[AEBand]


class AEPositionOut(BaseModel):
    """``GET /uploads/{id}/ae-position``: a record's envelope against the nut position."""

    record: int
    direction: str | None
    feed_mm_min: float | None
    x0_m: float | None = Field(description="nut position at the trigger, m; null: travel")
    travel_m: list[float | None] | None = Field(description="the axis's travel, m")
    x_m: list[float] = Field(description="nut position, m")
    t: list[float] = Field(description="s from the record start")
    envelope: list[float] = Field(description="V")
