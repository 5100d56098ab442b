"""NI TDMS files (npTDMS): one record per numeric channel, scaled, timed by ``wf_increment``.

npTDMS applies the channel's own scaling (``NI_Scale[...]`` linear, polynomial, DAQmx raw
scalers) when reading; the sample rate is ``1 / wf_increment``, the start ``wf_start_time`` (+
``wf_start_offset``), which LabVIEW writes as 1904-01-01 for relative time (kept as unknown).
"""

from __future__ import annotations

import datetime as dt
import pathlib
import struct
from typing import Any

import numpy as np
from nptdms import TdmsFile

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError

_LABVIEW_EPOCH = np.datetime64("1904-01-01T00:00:00")
_SCALE = {"v": 1.0, "volts": 1.0, "volt": 1.0, "mv": 1e-3, "uv": 1e-6, "µv": 1e-6}


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.datetime64):
        return str(v)
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return str(v)


def read(
    path: pathlib.Path, *, kind: str = "tdms", sample_rate_hz: float | None = None
) -> AECapture:
    """Read every numeric channel of a TDMS file as one record.

    Parameters
    ----------
    path
        The ``.tdms`` file (a ``.tdms_index`` beside it is not needed).
    kind
        Always ``"tdms"``.
    sample_rate_hz
        Upload metadata, Hz, for channels without ``wf_increment``.

    Raises
    ------
    IngestError
        422 for a corrupt segment (npTDMS's error named), a channel without a sample rate,
        or no numeric channel.
    """
    try:
        tdms = TdmsFile.read(path)
    except (ValueError, KeyError, EOFError, OSError, IndexError, TypeError, struct.error) as e:
        raise IngestError(f"corrupt TDMS file: {type(e).__name__}: {e}"[:300]) from e
    records: list[AERecord] = []
    channels_meta: list[dict[str, Any]] = []
    for group in tdms.groups():
        for channel in group.channels():
            what = f"channel {group.name}/{channel.name}"
            props = {k: _jsonable(v) for k, v in channel.properties.items()}
            channels_meta.append({"group": group.name, "channel": channel.name, **props})
            try:
                data = channel[:]
            except (ValueError, KeyError, EOFError, IndexError, TypeError, struct.error) as e:
                raise IngestError(f"{what}: cannot read its data: {e}"[:300]) from e
            if data.dtype.kind not in "fiu" or data.size == 0:
                continue  # timestamps, strings, empty channels: not AE samples
            inc = channel.properties.get("wf_increment")
            if inc is not None and float(inc) > 0:
                fs = 1.0 / float(inc)
            elif sample_rate_hz is not None:
                fs = sample_rate_hz
            else:
                raise IngestError(f"{what}: no wf_increment and the upload gave no sample rate")
            unit = str(channel.properties.get("unit_string", "")).strip().lower()
            scale = _SCALE.get(unit, 1.0)
            records.append(
                make_record(
                    what,
                    samples=finite_samples(data * scale if scale != 1.0 else data, what),
                    sample_rate_hz=fs,
                    pretrigger=0,
                    channel=f"{group.name}/{channel.name}",
                    index=len(records),
                    timestamp=_start(channel.properties),
                )
            )
    if not records:
        raise IngestError("the TDMS file has no numeric channel")
    meta = {
        "properties": {k: _jsonable(v) for k, v in tdms.properties.items()},
        "channels": channels_meta,
    }
    return AECapture(kind=kind, records=tuple(records), metadata=meta)


def _start(props: dict[str, Any]) -> dt.datetime | None:
    t0 = props.get("wf_start_time")
    if not isinstance(t0, np.datetime64) or t0 == _LABVIEW_EPOCH:
        return None
    offset = float(props.get("wf_start_offset", 0.0) or 0.0)
    us = int((t0 - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "us"))
    # npTDMS gives UTC (TDMS stores UTC timestamps)
    return dt.datetime(1970, 1, 1, tzinfo=dt.UTC) + dt.timedelta(microseconds=us, seconds=offset)
