"""TiePie Multi Channel CSV export, read tolerantly.

The vendor documents a free-form header of ``key;value`` lines, then one column per source,
optionally a time and/or sample-number column; the separator may be ``;``, tab or ``,`` and the
decimal separator may be a comma. The exact header lines of real exports are not public, so:

- the data block runs to the end of the file and starts at the first of three lines that
  split into the data's number of numeric fields; the line just before it titles the
  columns when it has as many fields and none of them is a number;
- the separator is the one that splits the first data rows into the same number (> 1) of
  fields (``;``, then tab, then ``,``), else the file has one column; the decimal comma is
  used when the separator is not ``,`` and numbers are written ``1,5``;
- the sample rate comes from the time column, else a header line such as ``Sample
  frequency;1 MHz``, else the upload's metadata, in that order;
- a time column in s, ms, us or ns (from its title) is scaled to s; channel titles with
  ``(V)``, ``(mV)``, ``(uV)`` are scaled to volts, others are taken as volts (metadata
  ``units`` says so);
- every other header line is kept as metadata; disagreements that do not stop the read
  (header rate vs time column, header record length vs rows) go to ``warnings``.
"""

from __future__ import annotations

import datetime as dt
import io
import pathlib
import re
from collections import Counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError

_SEPARATORS = (";", "\t", ",")
# numbers, optionally quoted; the decimal separator may be a comma
_NUMBER = re.compile(r'^\s*"?[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?"?\s*$')
_DEC_COMMA = re.compile(r'^\s*"?[+-]?\d*,\d+([eE][+-]?\d+)?"?\s*$')
_RATE_KEY = re.compile(r"sampl\w*\s*(freq|rate)|samplerate|sampling", re.I)
_PRE_KEY = re.compile(r"pre[\s_-]*(samples?|trigger)", re.I)
_DATE_KEY = re.compile(r"^(date|time|date\s*time|datetime|start|trigger time)$", re.I)
_RATE_VALUE = re.compile(
    r"([+-]?\d+(?:[.,]\d+)?(?:[eE][+-]?\d+)?)\s*([kKMG]?)(?:Hz|S/s|Sa/s)?", re.I
)
_UNIT = re.compile(r"[\(\[]\s*(\w+)\s*[\)\]]")
_SCALE = {"v": 1.0, "mv": 1e-3, "uv": 1e-6, "µv": 1e-6, "kv": 1e3}
_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


def read(
    path: pathlib.Path, *, kind: str = "tiepie_csv", sample_rate_hz: float | None = None
) -> AECapture:
    """Read a TiePie Multi Channel CSV file (see the module docstring for the rules).

    Parameters
    ----------
    path
        The file.
    kind
        Always ``"tiepie_csv"`` (the dispatcher's format name).
    sample_rate_hz
        Sample rate from the upload's metadata, Hz, used only when the file has none.

    Raises
    ------
    IngestError
        422 naming the line and column that cannot be read, or the missing sample rate.
    """
    raw = path.read_bytes()
    if not raw.strip():
        raise IngestError("the CSV file is empty")
    if b"\x00" in raw:
        raise IngestError("not a text file: NUL bytes in the CSV", 415)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252", errors="replace")
    lines = text.splitlines()
    start, sep, decimal_comma = _find_data(lines)
    if sep is not None and all(
        line.rstrip().endswith(sep) for line in lines[start:] if line.strip()
    ):  # a separator closing every row (and the title line) opens no column
        first = start - 1 if start > 0 else start
        lines = lines[:first] + [line.rstrip().removesuffix(sep) for line in lines[first:]]
    title_line = lines[start - 1] if start > 0 and lines[start - 1].strip() else None
    n_cols = len(_split(lines[start], sep))
    titles = _titles(title_line, sep, n_cols) if title_line is not None else None
    header_end = start - (1 if titles is not None else 0)
    header = _header(lines[:header_end])
    data = _parse_table(lines, start, sep, decimal_comma, n_cols, titles)
    names = titles or [f"col{k + 1}" for k in range(n_cols)]

    time_col = _time_column(names, data)
    index_col = _index_column(names, data, exclude=time_col)
    channels = [k for k in range(n_cols) if k not in (time_col, index_col)]
    if not channels:
        raise IngestError("the CSV has no channel column besides time / sample number")

    if time_col is not None:
        data[:, time_col] *= _TIME_SCALE.get(_unit(names[time_col]).lower(), 1.0)
    warnings: list[str] = []
    fs, fs_source = _sample_rate(data, time_col, header, sample_rate_hz, warnings)
    pretrigger = _pretrigger(data, time_col, header)
    timestamp = _timestamp(header)
    length = next((v for k, v in header.items() if re.search(r"record\s*length", k, re.I)), None)
    if length is not None and length.strip().isdigit() and int(length) != data.shape[0]:
        warnings.append(f"header record length {length} but {data.shape[0]} data rows")
    records: list[AERecord] = []
    for k in channels:
        unit = _unit(names[k])
        scale = _SCALE.get(unit.lower(), 1.0) if unit else 1.0
        samples = finite_samples(data[:, k] * scale, f"column {names[k]!r}")
        records.append(
            make_record(
                f"column {names[k]!r}",
                samples=samples,
                sample_rate_hz=fs,
                pretrigger=pretrigger,
                channel=_channel_name(names[k]),
                index=0,
                timestamp=timestamp,
            )
        )
    meta: dict[str, Any] = {
        "header": header,
        "columns": names,
        "separator": sep,
        "decimal_comma": decimal_comma,
        "sample_rate_source": fs_source,
        "time_column": names[time_col] if time_col is not None else None,
        "sample_number_column": names[index_col] if index_col is not None else None,
        "units": {names[k]: _unit(names[k]) or "V (assumed)" for k in channels},
        "warnings": warnings,
    }
    return AECapture(kind=kind, records=tuple(records), metadata=meta)


def _split(line: str, sep: str | None) -> list[str]:
    return [line] if sep is None else line.split(sep)


def _is_number(s: str) -> bool:
    return bool(_NUMBER.match(s))


def _fields_are_numbers(line: str, sep: str | None) -> bool:
    return all(_is_number(f) for f in _split(line, sep) if f.strip())


def _guess_format(lines: list[str]) -> tuple[str | None, bool]:
    """Separator and decimal comma from lines believed to be data (80 % must agree)."""
    need = max(1, int(0.8 * len(lines)))
    for sep in _SEPARATORS:
        counts = Counter(line.count(sep) for line in lines)
        c, hits = counts.most_common(1)[0]
        good = [x for x in lines if x.count(sep) == c and _fields_are_numbers(x, sep)]
        if c > 0 and hits >= need and len(good) >= need:
            comma = sep != "," and any(_DEC_COMMA.match(f) for x in good for f in x.split(sep))
            return sep, comma
    good = [x for x in lines if _is_number(x)]
    if len(good) >= need:
        return None, any(_DEC_COMMA.match(x) for x in good)
    raise IngestError("cannot find the column separator of the data rows")


def _find_data(lines: list[str]) -> tuple[int, str | None, bool]:
    """First line of the data block, separator and decimal comma.

    The data block ends the file; it starts at the first line that, with the next two
    non-empty lines, splits into the data's number of numeric fields. Bad rows after that
    are errors (see :func:`_parse_table`), not header.
    """
    body = [i for i, line in enumerate(lines) if line.strip()]
    if not body:
        raise IngestError("the CSV file is empty")
    tail = [lines[i] for i in body[-20:]]
    if sum(_is_number_row(x) for x in tail) < max(1, len(tail) // 2):
        raise IngestError("no table of numbers found at the end of the CSV file")
    sep, comma = _guess_format(tail)
    n_cols = Counter(len(_split(x, sep)) for x in tail).most_common(1)[0][0]

    def data_row(i: int) -> bool:
        return len(_split(lines[i], sep)) == n_cols and _fields_are_numbers(lines[i], sep)

    for pos, i in enumerate(body):
        if all(data_row(j) for j in body[pos : pos + 3]):
            start = i
            break
    else:
        raise IngestError("no table of numbers found in the CSV file")
    if sep == "," and start > 0 and lines[start - 1].strip() and "," not in lines[start - 1]:
        # "0,001" under a title without commas: one column written with a decimal comma
        sep, comma = None, True
    return start, sep, comma


def _is_number_row(line: str) -> bool:
    return all(_is_number(f) for f in re.split(r"[;\t,]", line) if f.strip())


def _titles(line: str, sep: str | None, n_cols: int) -> list[str] | None:
    fields = [f.strip().strip('"') for f in _split(line, sep)]
    # titles are names: a line with a number in it is a "key;value" header line
    if len(fields) != n_cols or any(_is_number(f) for f in fields if f):
        return None
    return [f or f"col{k + 1}" for k, f in enumerate(fields)]


def _header(lines: list[str]) -> dict[str, str]:
    """``key;value`` (or tab, ``=``, ``:``, ``,``) lines; a line without value keeps ``""``."""
    header: dict[str, str] = {}
    for line in lines:
        s = line.strip()
        if not s:
            continue
        for sep in (";", "\t", "=", ":", ","):
            if sep in s:
                key, value = s.split(sep, 1)
                header[key.strip().strip('"')] = value.strip().rstrip(";").strip().strip('"')
                break
        else:
            header[s] = ""
    return header


def _parse_table(
    lines: list[str],
    start: int,
    sep: str | None,
    decimal_comma: bool,
    n_cols: int,
    titles: list[str] | None,
) -> NDArray[np.float64]:
    rows = [line for line in lines[start:] if line.strip()]
    block = "\n".join(rows).replace('"', "")
    if decimal_comma:
        block = block.replace(",", ".")
    try:
        data = np.loadtxt(io.StringIO(block), delimiter=sep, ndmin=2, dtype=np.float64)
    except ValueError:
        data = None
    if data is None or data.shape[1] != n_cols:
        _raise_bad_row(lines, start, sep, decimal_comma, n_cols, titles)
    assert data is not None
    return data


def _raise_bad_row(
    lines: list[str],
    start: int,
    sep: str | None,
    decimal_comma: bool,
    n_cols: int,
    titles: list[str] | None,
) -> None:
    sep_name = {";": "';'", "\t": "tab", ",": "','", None: "nothing"}[sep]
    for i in range(start, len(lines)):
        line = lines[i]
        if not line.strip():
            continue
        fields = _split(line, sep)
        if len(fields) != n_cols:
            raise IngestError(
                f"line {i + 1}: expected {n_cols} fields separated by {sep_name}, "
                f"found {len(fields)}: {line[:80]!r}"
            )
        for k, f in enumerate(fields):
            v = f.replace(",", ".") if decimal_comma else f
            try:
                float(v)
            except ValueError:
                col = titles[k] if titles else f"{k + 1}"
                raise IngestError(
                    f"line {i + 1}, column {col!r}: {f.strip()[:40]!r} is not a number"
                ) from None
    raise IngestError("the data rows of the CSV cannot be read")


def _time_column(names: list[str], data: NDArray[np.float64]) -> int | None:
    for k, name in enumerate(names):
        low = name.lower()
        if re.match(r"^\s*(time|tijd|zeit|t)\b", low) and data.shape[0] >= 2:
            return k
    return None


def _index_column(names: list[str], data: NDArray[np.float64], exclude: int | None) -> int | None:
    for k, name in enumerate(names):
        if k == exclude:
            continue
        if re.match(r"^\s*(sample|index|nr|no\b|#|n\b)", name.lower()):
            return k
    return None


def _sample_rate(
    data: NDArray[np.float64],
    time_col: int | None,
    header: dict[str, str],
    upload_hz: float | None,
    warnings: list[str],
) -> tuple[float, str]:
    if time_col is not None:
        t = data[:, time_col]
        span = t[-1] - t[0]
        if not span > 0:
            raise IngestError("the time column does not increase")
        dt_mean = span / (t.size - 1)
        steps = np.diff(t)
        if np.any(np.abs(steps - dt_mean) > 0.5 * dt_mean):
            bad = int(np.flatnonzero(np.abs(steps - dt_mean) > 0.5 * dt_mean)[0])
            raise IngestError(
                f"the time column is not evenly spaced: step {bad + 1} is {steps[bad]} s, "
                f"the mean step {dt_mean} s"
            )
        fs_time = 1.0 / dt_mean
        fs_header = _header_rate(header)
        # a printed time column is rounded: a header rate within 0.1 % is the exact one
        if fs_header is not None and abs(fs_header[0] - fs_time) <= 1e-3 * fs_time:
            return fs_header[0], "time column (agrees with the header)"
        if fs_header is not None:
            warnings.append(f"header sample rate {fs_header[0]:g} Hz, time column {fs_time:g} Hz")
        return float(fs_time), "time column"
    found = _header_rate(header)
    if found is not None:
        return found
    if upload_hz is not None:
        return float(upload_hz), "upload metadata"
    raise IngestError(
        "no sample rate: the CSV has no time column and no 'Sample frequency' header line, "
        "and the upload gave none"
    )


def _header_rate(header: dict[str, str]) -> tuple[float, str] | None:
    for key, value in header.items():
        if _RATE_KEY.search(key):
            m = _RATE_VALUE.search(value)
            if not m:
                raise IngestError(f"header {key!r}: cannot read a sample rate from {value!r}")
            fs = (
                float(m.group(1).replace(",", "."))
                * {"": 1, "k": 1e3, "m": 1e6, "g": 1e9}[m.group(2).lower()]
            )
            if not fs > 0:
                raise IngestError(f"header {key!r}: sample rate {value!r} is not > 0")
            return fs, f"header {key!r}"
    return None


def _pretrigger(data: NDArray[np.float64], time_col: int | None, header: dict[str, str]) -> int:
    if time_col is not None and data[0, time_col] < 0:
        return int(np.count_nonzero(data[:, time_col] < 0))
    for key, value in header.items():
        if _PRE_KEY.search(key):
            m = re.match(r"\s*(\d+)", value)
            if m:
                return min(int(m.group(1)), data.shape[0])
    return 0


def _timestamp(header: dict[str, str]) -> dt.datetime | None:
    """The header's date (and a separate time line), naive: the instrument's local time."""
    low = {k.strip().lower(): v.strip() for k, v in header.items()}
    if "date" in low and "time" in low and ":" not in low["date"]:
        header = {"date": f"{low['date']} {low['time']}"}
    for key, value in header.items():
        if _DATE_KEY.match(key.strip()):
            v = value.strip()
            for fmt in (
                "%Y-%m-%d %H:%M:%S",
                "%Y-%m-%dT%H:%M:%S",
                "%d-%m-%Y %H:%M:%S",
                "%d.%m.%Y %H:%M:%S",
                "%m/%d/%Y %H:%M:%S",
                "%Y-%m-%d %H:%M:%S.%f",
            ):
                try:
                    return dt.datetime.strptime(v, fmt)
                except ValueError:
                    pass
            try:
                return dt.datetime.fromisoformat(v)
            except ValueError:
                return None
    return None


def _unit(name: str) -> str:
    m = _UNIT.search(name)
    return m.group(1) if m else ""


def _channel_name(name: str) -> str:
    return _UNIT.sub("", name).strip() or name


def read_settings(path: pathlib.Path) -> dict[str, str]:
    """The key/value lines of TiePie's optional settings / instrument-info file.

    Its exact layout is not public; every ``key;value`` (or tab, ``=``, ``:``) line is kept.
    Pass :func:`settings_sample_rate` of the result as ``sample_rate_hz`` to
    :func:`~backend.ingest.ae_records.read_ae` for a CSV that has no rate of its own.

    Raises
    ------
    IngestError
        415 for a binary file, 422 for an empty one.
    """
    raw = path.read_bytes()
    if b"\x00" in raw:
        raise IngestError("the settings file is not text", 415)
    text = raw.decode("utf-8-sig", errors="replace")
    settings = _header(text.splitlines())
    if not settings:
        raise IngestError("the settings file is empty")
    return settings


def settings_sample_rate(settings: dict[str, str]) -> float | None:
    """The sample rate a settings file names (``Sample frequency;1 MHz`` ...), Hz, or None."""
    found = _header_rate(settings)
    return None if found is None else found[0]
