"""Generic CSV trace import, for controllers other than SINUMERIK.

A CSV trace is a time column plus named signal columns. The caller gives a unit for
each column with the upload (``{"time": "ms", "x": "mm", "iq": "A"}``); units may also
come from the header (``x [mm]``, ``x (mm)``, or a units row under the names), and
columns named by a SINUMERIK NC variable (as Operate's own CSV export writes them,
``/Nck/!SD/nckServoDataActCurr32 [u1; 2]``) get kind and unit from the variable table.

Tolerated: a UTF-8 BOM or Latin-1 text, ``,`` ``;`` tab or ``|`` as delimiter, decimal
comma, free-form ``key;value`` lines above the header, empty cells (the last value
holds: value-on-change exports), blank lines, an empty trailing column. Everything else
raises :class:`IngestError` naming line, column and value.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Mapping, Sequence
from typing import BinaryIO

import numpy as np

from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import VARIABLES, base_variable, split_name, variable_info
from backend.ingest.trace import SignalKind, Trace, TraceSignal

FORMAT = "csv"

_DEG = math.pi / 180.0
UNITS: dict[str, tuple[str, float]] = {
    # time
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "µs": ("s", 1e-6),
    "min": ("s", 60.0),
    # length
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "um": ("m", 1e-6),
    "µm": ("m", 1e-6),
    "nm": ("m", 1e-9),
    "in": ("m", 0.0254),
    # angle
    "rad": ("rad", 1.0),
    "deg": ("rad", _DEG),
    "°": ("rad", _DEG),
    "rev": ("rad", 2.0 * math.pi),
    # velocity, linear
    "m/s": ("m/s", 1.0),
    "mm/s": ("m/s", 1e-3),
    "m/min": ("m/s", 1.0 / 60.0),
    "mm/min": ("m/s", 1e-3 / 60.0),
    # speed, angular
    "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", _DEG),
    "deg/min": ("rad/s", _DEG / 60.0),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "1/min": ("rad/s", 2.0 * math.pi / 60.0),
    "rev/min": ("rad/s", 2.0 * math.pi / 60.0),
    # acceleration
    "m/s^2": ("m/s^2", 1.0),
    "m/s2": ("m/s^2", 1.0),
    "mm/s^2": ("m/s^2", 1e-3),
    "mm/s2": ("m/s^2", 1e-3),
    # electrical
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "W": ("W", 1.0),
    "kW": ("W", 1e3),
    # force and torque
    "N": ("N", 1.0),
    "kN": ("N", 1e3),
    "Nm": ("N*m", 1.0),
    "N*m": ("N*m", 1.0),
    "N·m": ("N*m", 1.0),
    "N.m": ("N*m", 1.0),
    # other
    "%": ("%", 1.0),
    "": ("", 1.0),
    "-": ("", 1.0),
    "1": ("", 1.0),
}
"""Unit string (case-sensitive: ``mm`` vs ``Mm`` matter) -> (SI unit, SI per unit)."""

HEADER_LINES = 1000
"""The header (and any metadata above it) must start within this many non-blank lines."""

TIME_NAMES = ("time", "t", "zeit", "timestamp", "time_s", "sec", "seconds", "relative time")
"""Header names (case-insensitive, unit stripped) taken as the time column by default."""

_DELIMITERS = ("\t", ";", "|", ",")  # priority order: a comma may be a decimal comma
_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\[\]()]*)[\])]\s*$")
_COMMA_NUMBER = re.compile(r"^[+-]?\d+,\d+(?:[eE][+-]?\d+)?$")
_DOT_NUMBER = re.compile(r"^[+-]?\d*\.\d+(?:[eE][+-]?\d+)?$")
_MISSING = frozenset({"", "nan", "NaN", "NAN", "null", "NULL", "NA", "n/a"})


def parse_csv_trace(
    source: str | os.PathLike[str] | bytes | BinaryIO,
    *,
    units: Mapping[str, str] | None = None,
    time_column: str | None = None,
    kinds: Mapping[str, SignalKind | str] | None = None,
    delimiter: str | None = None,
    decimal: str | None = None,
    axis: int | None = None,
    axis_name: str | None = None,
) -> Trace:
    """Read a generic CSV trace into SI signals sharing the file's time column.

    Parameters
    ----------
    source
        Path, the file as bytes, or a binary file object (CSV is read whole).
    units
        Column name -> unit (a key of :data:`UNITS`, e.g. ``"mm"``, ``"rpm"``, ``"ms"``).
        Overrides units found in the header. Columns with no unit anywhere are kept
        dimensionless (``unit == ""``) unless named by a known NC variable.
    time_column
        Name of the time column; default: the first column named like :data:`TIME_NAMES`.
        Its unit (default s) converts it to s; it must increase strictly.
    kinds
        Column name -> :class:`SignalKind` (or its value string); default from the NC
        variable name where there is one, else ``unknown``.
    delimiter, decimal
        Force the field delimiter / decimal separator instead of detecting them.
    axis, axis_name
        Axis the columns belong to (NC-variable columns carry their own axis number).

    Returns
    -------
    Trace
        ``format="csv"``; one :class:`TraceSignal` per signal column, ``id`` and ``name``
        the column header, ``interval`` the median time step. Leading empty cells of a
        column are dropped, later ones take the last value above them.

    Raises
    ------
    IngestError
        415 for binary (non-text) content, 422 for text that is not a usable trace.
    """
    raw = _read(source)
    text = _decode(raw)
    lines = text.splitlines()
    numbered = [(i + 1, line) for i, line in enumerate(lines) if line.strip()]
    if not numbered:
        raise IngestError("CSV file holds only blank lines", 422)
    if decimal is not None and decimal not in (".", ","):
        raise IngestError(f"decimal separator must be '.' or ',', got {decimal!r}", 422)
    delim = delimiter or _detect_delimiter([line for _, line in numbered[-50:]])
    # Header, units and metadata sit in the first lines; only those are split here.
    rows = [(no, _split(row, delim)) for no, row in numbered[:HEADER_LINES]]
    header_at, data_at = _find_data(rows)
    width = len(rows[data_at][1])
    if header_at is not None:
        width = max(width, len(rows[header_at][1]))
    names, header_units, names_at = _header(rows, header_at, width)
    metadata = _metadata(rows[: names_at if names_at is not None else data_at])
    dec = decimal or _detect_decimal(rows[data_at:], delim)
    data = numbered[data_at:]
    columns = _fast_columns(data, delim, dec, width)
    if columns is None:
        columns = _columns([(no, _split(line, delim)) for no, line in data], names, dec)
    return _build(
        names, header_units, columns, [no for no, _ in data], units or {}, time_column,
        kinds or {}, axis, axis_name, metadata | {"delimiter": delim, "decimal": dec},
    )  # fmt: skip


def _read(source: str | os.PathLike[str] | bytes | BinaryIO) -> bytes:
    if isinstance(source, bytes | bytearray | memoryview):
        raw = bytes(source)
    elif isinstance(source, str | os.PathLike):
        with open(source, "rb") as f:
            raw = f.read()
    else:
        raw = source.read()
        if not isinstance(raw, bytes):
            raise TypeError("source must be opened in binary mode")
    if not raw:
        raise IngestError("empty file (0 bytes): no CSV trace", 422)
    if b"\x00" in raw:
        raise IngestError("binary content (NUL bytes): not a CSV text file", 415)
    return raw


def _decode(raw: bytes) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _split(line: str, delim: str) -> list[str]:
    if '"' not in line:  # the common case, ~5x faster than the csv module
        return [f.strip() for f in line.split(delim)]
    try:
        return [f.strip() for f in next(csv.reader([line], delimiter=delim))]
    except csv.Error as exc:  # NUL bytes, over-long quoted fields
        raise IngestError(f"unreadable CSV line {line[:40]!r}: {exc}", 422) from None


def _detect_delimiter(sample: Sequence[str]) -> str:
    """The delimiter giving the same field count (> 1) on the last lines of the file."""
    for cand in _DELIMITERS:
        counts = {len(_split(line, cand)) for line in sample}
        if len(counts) == 1 and counts.pop() > 1:
            return cand
    best = max(_DELIMITERS, key=lambda c: min(line.count(c) for line in sample))
    if min(line.count(best) for line in sample) == 0:
        raise IngestError(
            "no column delimiter found (tried tab, ';', '|', ','): not a CSV trace", 422
        )
    return best


def _is_number(text: str) -> bool:
    if text in _MISSING:
        return True
    try:
        float(text.replace(",", ".", 1) if "," in text and "." not in text else text)
    except ValueError:
        return False
    return True


def _is_data_row(fields: list[str]) -> bool:
    return (
        len(fields) > 1
        and any(x not in _MISSING for x in fields)
        and all(_is_number(x) for x in fields)
    )


def _find_data(rows: list[tuple[int, list[str]]]) -> tuple[int | None, int]:
    """Index of the header row (or None) and of the first data row.

    The data start at the first all-numeric row of two or more fields; the header is the
    row above it, and rows above that are ``key;value`` metadata.
    """
    for i in range(len(rows)):
        if _is_data_row(rows[i][1]):
            header = i - 1 if i > 0 and len(rows[i - 1][1]) >= 2 else None
            return header, i
    raise IngestError(
        f"no numeric data rows found in the first {len(rows)} lines: not a CSV trace", 422
    )


def _metadata(rows: list[tuple[int, list[str]]]) -> dict[str, str]:
    meta: dict[str, str] = {}
    for _, fields in rows:
        if fields and fields[0]:
            meta[fields[0].rstrip(":")] = " ".join(f for f in fields[1:] if f)
    return meta


def _header(
    rows: list[tuple[int, list[str]]], header_at: int | None, width: int
) -> tuple[list[str], dict[str, str], int | None]:
    """Column names, the units the header itself gives, and the index of the names row."""
    if header_at is None:
        return [f"col{i + 1}" for i in range(width)], {}, None
    fields = rows[header_at][1]
    units_row: list[str] | None = None
    # A units row under the names ("s;mm;A" or "[s];[mm];[A]")?
    if header_at > 0 and all(_strip_brackets(f) in UNITS for f in fields):
        above = rows[header_at - 1][1]
        if len(above) == len(fields):
            units_row, fields = fields, above
            header_at -= 1
    names: list[str] = []
    units: dict[str, str] = {}
    for i in range(width):
        raw = fields[i] if i < len(fields) else ""
        name = raw or f"col{i + 1}"
        m = _HEADER_UNIT.match(raw)
        if m and m.group("unit").strip() in UNITS and not _looks_nc(raw):
            name = m.group("name") or name
            units[name] = m.group("unit").strip()
        if units_row is not None and i < len(units_row) and _strip_brackets(units_row[i]):
            units[name] = _strip_brackets(units_row[i])
        names.append(name)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise IngestError(
            f"line {rows[header_at][0]}: duplicate column name(s) {', '.join(map(repr, dup))}", 422
        )
    return names, units, header_at


def _strip_brackets(text: str) -> str:
    return text.strip().strip("[]()").strip()


def _looks_nc(name: str) -> bool:
    return name.lstrip("+").startswith(("/Nck/", "/Channel/", "/DriveVsa/", "/Plc/"))


def _detect_decimal(data: list[tuple[int, list[str]]], delim: str) -> str:
    if delim == ",":
        return "."
    comma = dot = 0
    for _, fields in data[:200]:
        for f in fields:
            if _COMMA_NUMBER.match(f):
                comma += 1
            elif _DOT_NUMBER.match(f):
                dot += 1
    return "," if comma > dot else "."


def _fast_columns(
    data: list[tuple[int, str]], delim: str, dec: str, width: int
) -> list[np.ndarray] | None:
    """Columns by numpy's C reader (~20x faster), or None if anything is unusual.

    Any file this refuses (empty cells, ragged rows, words, inf) goes through
    :func:`_columns`, which accepts or rejects it with a message naming the line.
    """
    lines = [line for _, line in data]
    if dec == "," and delim != ",":
        lines = [line.replace(",", ".") for line in lines]
    try:
        arr = np.loadtxt(
            lines, delimiter=delim, dtype=np.float64, comments=None, ndmin=2, quotechar='"'
        )
    except ValueError:
        return None
    if arr.shape != (len(lines), width) or np.isinf(arr).any():
        return None
    return [np.ascontiguousarray(arr[:, i]) for i in range(width)]


def _columns(data: list[tuple[int, list[str]]], names: list[str], dec: str) -> list[np.ndarray]:
    """Columns parsed cell by cell: empty cells are NaN (filled later), errors name the line."""
    width = len(names)
    cols: list[list[float | None]] = [[] for _ in range(width)]
    for no, fields in data:
        if len(fields) > width:
            if any(fields[width:]):
                raise IngestError(
                    f"line {no}: {len(fields)} fields, but the header has {width} columns", 422
                )
            fields = fields[:width]
        for i in range(width):
            text = fields[i] if i < len(fields) else ""
            if text in _MISSING:
                cols[i].append(None)
                continue
            if dec == ",":
                text = text.replace(",", ".")
            try:
                value = float(text)
            except ValueError:
                raise IngestError(
                    f"line {no}, column {names[i]!r}: {fields[i]!r} is not a number", 422
                ) from None
            if not math.isfinite(value):
                raise IngestError(
                    f"line {no}, column {names[i]!r}: {fields[i]!r} is not finite", 422
                )
            cols[i].append(value)
    return [np.array([np.nan if v is None else v for v in c], dtype=np.float64) for c in cols]


def _find_time(names: list[str], time_column: str | None) -> int:
    if time_column is not None:
        if time_column not in names:
            raise IngestError(
                f"time column {time_column!r} not in the file (columns: {', '.join(names)})", 422
            )
        return names.index(time_column)
    for i, name in enumerate(names):
        if _strip_brackets(name).lower() in TIME_NAMES:
            return i
    for i, name in enumerate(names):
        if name.lower().startswith(("time", "zeit")):
            return i
    raise IngestError(
        f"no time column found (columns: {', '.join(names)}); name it with time_column", 422
    )


def _unit(column: str, unit: str) -> tuple[str, float]:
    key = unit.strip()
    if key in UNITS:
        return UNITS[key]
    raise IngestError(
        f"column {column!r}: unknown unit {unit!r} (known: {', '.join(u for u in UNITS if u)})",
        422,
    )


def _build(
    names: list[str],
    header_units: dict[str, str],
    columns: list[np.ndarray],
    line_nos: list[int],
    units: Mapping[str, str],
    time_column: str | None,
    kinds: Mapping[str, SignalKind | str],
    axis: int | None,
    axis_name: str | None,
    metadata: dict[str, str],
) -> Trace:
    for key in list(units) + list(kinds):
        if key not in names:
            raise IngestError(
                f"unit/kind given for column {key!r}, which the file does not have "
                f"(columns: {', '.join(names)})",
                422,
            )
    ti = _find_time(names, time_column)
    t_name = names[ti]
    t_unit, t_scale = _unit(t_name, units.get(t_name, header_units.get(t_name, "s")))
    if t_unit != "s":
        raise IngestError(f"time column {t_name!r}: unit must be a time unit, not {t_unit!r}", 422)
    t_col = columns[ti]
    empty = np.flatnonzero(np.isnan(t_col))
    if empty.size:
        raise IngestError(
            f"line {line_nos[int(empty[0])]}, time column {t_name!r}: empty time", 422
        )
    time = t_col * t_scale
    back = np.flatnonzero(np.diff(time) <= 0.0)
    if back.size:
        i = int(back[0]) + 1
        raise IngestError(
            f"line {line_nos[i]}, time column {t_name!r}: time {t_col[i]:g} does not increase "
            f"(previous {t_col[i - 1]:g})",
            422,
        )
    if time.size < 2:
        raise IngestError("CSV trace needs at least two data rows", 422)
    signals: list[TraceSignal] = []
    for i, name in enumerate(names):
        if i == ti:
            continue
        col = columns[i]
        present = np.flatnonzero(~np.isnan(col))
        first = int(present[0]) if present.size else None
        if first is None:
            if name.startswith("col") or not name:
                continue  # an empty trailing column from a trailing delimiter
            raise IngestError(f"column {name!r} has no values", 422)
        signals.append(_signal(name, col, first, time, units, header_units, kinds, axis, axis_name))
    if not signals:
        raise IngestError(f"no signal columns besides the time column {t_name!r}", 422)
    return Trace(format=FORMAT, signals=tuple(signals), metadata=metadata)


def _signal(
    name: str,
    col: np.ndarray,
    first: int,
    time: np.ndarray,
    units: Mapping[str, str],
    header_units: dict[str, str],
    kinds: Mapping[str, SignalKind | str],
    axis: int | None,
    axis_name: str | None,
) -> TraceSignal:
    values = col[first:]
    # forward fill the empty cells
    idx = np.where(np.isnan(values), 0, np.arange(values.size))
    np.maximum.accumulate(idx, out=idx)
    values = values[idx]
    variable, nc_axis = split_name(name.lstrip("+"))
    nc = _looks_nc(name) and base_variable(variable) in VARIABLES
    kind = SignalKind.UNKNOWN
    file_unit = units.get(name, header_units.get(name))
    if nc:
        info = variable_info(name.lstrip("+"))
        kind = info.kind
        if file_unit is None:
            file_unit = info.rule.file_unit
    if name in kinds:
        try:
            kind = SignalKind(kinds[name])
        except ValueError:
            raise IngestError(
                f"column {name!r}: unknown kind {kinds[name]!r} "
                f"(known: {', '.join(k.value for k in SignalKind)})",
                422,
            ) from None
    unit, scale = _unit(name, file_unit or "")
    t = time[first:]
    interval = float(np.median(np.diff(t))) if t.size > 1 else float(np.median(np.diff(time)))
    the_axis = nc_axis if nc_axis is not None else axis
    return TraceSignal(
        id=name,
        name=name,
        variable=variable if _looks_nc(name) else name,
        axis=the_axis,
        axis_name=axis_name if axis_name is not None or the_axis is None else f"AX{the_axis}",
        description="",
        kind=kind,
        unit=unit,
        interval=interval,
        time=t.copy(),
        value=values * scale if scale != 1.0 else values,
        file_unit=file_unit or "",
    )
