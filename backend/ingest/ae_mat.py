"""MATLAB v5 ``.mat`` files with a ``tpd`` struct (array): TiePie's MATLAB export layout.

Each struct element is one capture: ``Data`` (samples, V; a matrix holds one channel per
column), ``SampleFrequency`` (Hz), ``PreSampleCount`` and ``DateTime`` (MATLAB datenum, days
since year 0, local time of the instrument). The source thesis's analysis code reads the same
layout. SciPy's ``loadmat`` is not hardened against hostile files: run this reader in the
sandbox (:mod:`backend.ingest.ae_sandbox`).
"""

from __future__ import annotations

import datetime as dt
import math
import pathlib
from typing import Any

import numpy as np
import scipy.io

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError

#: Name of the struct variable; any other struct with a ``Data`` field is taken when absent.
STRUCT = "tpd"


def datenum_to_datetime(datenum: float) -> dt.datetime:
    """MATLAB datenum (days from 0000-01-00) to a naive :class:`datetime.datetime`."""
    if not math.isfinite(datenum) or not 367 <= datenum < 3_000_000:
        raise ValueError(f"DateTime {datenum} is not a datenum between year 1 and 8000")
    days = int(datenum)
    frac = datenum - days
    return dt.datetime.fromordinal(days - 366) + dt.timedelta(days=frac)


def read(
    path: pathlib.Path, *, kind: str = "mat", sample_rate_hz: float | None = None
) -> AECapture:
    """Read a ``tpd`` struct (array) from a MATLAB v5 file.

    Parameters
    ----------
    path
        The file.
    kind
        Always ``"mat"``.
    sample_rate_hz
        Upload metadata, Hz, used for elements without ``SampleFrequency``.

    Raises
    ------
    IngestError
        422 for a v7.3 (HDF5) file, a truncated or corrupt file, no ``tpd`` struct, or an
        element whose fields cannot be read (naming the element and field).
    """
    with open(path, "rb") as f:
        head = f.read(128)
    if head.startswith(b"MATLAB 7.3"):
        raise IngestError("MAT v7.3 (HDF5) files are not supported: save with -v7 in MATLAB")
    try:
        content = scipy.io.loadmat(path, simplify_cells=True)
    except (ValueError, TypeError, OSError, EOFError, IndexError, KeyError, AssertionError) as e:
        raise IngestError(f"truncated or corrupt MAT file: {type(e).__name__}: {e}"[:300]) from e
    name, elements = _find_struct(content)
    records: list[AERecord] = []
    for i, el in enumerate(elements):
        records.extend(_element_records(name, i, el, sample_rate_hz))
    meta: dict[str, Any] = {
        "variable": name,
        "elements": len(elements),
        "header": str(content.get("__header__", b""), "latin-1")[:116].strip(),
    }
    return AECapture(kind=kind, records=tuple(records), metadata=meta)


def _find_struct(content: dict[str, Any]) -> tuple[str, list[dict[str, Any]]]:
    candidates = [STRUCT] + [k for k in content if not k.startswith("__") and k != STRUCT]
    for name in candidates:
        value = content.get(name)
        if isinstance(value, dict) and "Data" in value:
            return name, [value]
        if isinstance(value, (list, np.ndarray)) and len(value) > 0:
            items = list(value.ravel()) if isinstance(value, np.ndarray) else list(value)
            if all(isinstance(v, dict) and "Data" in v for v in items):
                return name, items
    raise IngestError("the MAT file has no 'tpd' struct (nor any struct with a 'Data' field)")


def _scalar(el: dict[str, Any], key: str, what: str) -> float | None:
    if key not in el:
        return None
    v = np.asarray(el[key])
    if v.size != 1 or v.dtype.kind not in "fiub":
        raise IngestError(f"{what}: {key} must be one number, got {v.dtype} of shape {v.shape}")
    x = float(v.reshape(-1)[0])
    if not math.isfinite(x):
        raise IngestError(f"{what}: {key} is {x}")
    return x


def _element_records(
    name: str, i: int, el: dict[str, Any], sample_rate_hz: float | None
) -> list[AERecord]:
    what = f"{name}({i + 1})"
    fs = _scalar(el, "SampleFrequency", what)
    if fs is None:
        fs = sample_rate_hz
    if fs is None:
        raise IngestError(f"{what}: no SampleFrequency and the upload gave no sample rate")
    pre = _scalar(el, "PreSampleCount", what)
    datenum = _scalar(el, "DateTime", what)
    try:
        timestamp = datenum_to_datetime(datenum) if datenum is not None else None
    except ValueError as e:
        raise IngestError(f"{what}: {e}") from e
    data = np.asarray(el["Data"])
    if data.dtype.kind not in "fiu" or data.ndim > 2:
        raise IngestError(f"{what}: Data must be a numeric vector or matrix, got {data.dtype}")
    if data.ndim == 2 and 1 not in data.shape:
        columns = [data[:, k] for k in range(data.shape[1])]
    else:
        columns = [data.reshape(-1)]
    out = []
    for k, col in enumerate(columns):
        rec_what = f"{what} channel {k + 1}"
        out.append(
            make_record(
                rec_what,
                samples=finite_samples(col, rec_what),
                sample_rate_hz=fs,
                pretrigger=int(pre or 0),
                channel=f"Ch{k + 1}",
                index=i,
                timestamp=timestamp,
            )
        )
    return out
