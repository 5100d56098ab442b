"""Generic CSV trace import, for controllers other than SINUMERIK.

A CSV trace is a table of named signal columns, with a time column or a fixed sample
period. The first lines (metadata, header, units row) are read here; the data block goes
to pandas' C reader. What each column is (kind, axis, unit) is decided by
:mod:`backend.ingest.csv_columns`: the caller's ``columns`` / ``units`` / ``kinds``, units in
the header (``x [mm]``, ``x (mm)``, a units row under the names), SINUMERIK NC variable
names as Operate's own CSV export writes them (``/Nck/!SD/nckServoDataActCurr32 [u1; 2]``),
``<axis>_ActualPosition``-style names, and the usual unit of a kind (reported as assumed).

Tolerated: a UTF-8 BOM or Latin-1 text, ``,`` ``;`` tab or ``|`` as delimiter, decimal
comma, free-form ``key;value`` lines above the header, empty cells (the last value
holds: value-on-change exports), blank lines, an empty trailing column, and text columns.

Text columns: a column is text when its first non-empty data cell is not a number
(``Machining_Process``: ``Prep``, ``Layer 1 Up``); it is dropped and listed in
``metadata["ignored_columns"]``. A column whose first value is a number is numeric, and a
later word in it is an error naming line, column and value. A column the caller names
(``columns``, ``units``, ``kinds``, ``time_column``) is always numeric.

Everything else raises :class:`IngestError` naming line, column and value.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
import re
from collections.abc import Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import numpy as np
import pandas as pd

from backend.ingest.csv_columns import (
    TIME_NAMES,
    UNITS,
    ColumnPlan,
    ColumnSpec,
    find_time,
    header_names,
    looks_nc,
    parse_columns,
    parse_kinds,
    plan_columns,
    resolve_spec,
    si_unit,
    strip_brackets,
)
from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import split_name
from backend.ingest.trace import SignalKind, Trace, TraceSignal, file_axes

__all__ = [
    "FORMAT",
    "TIME_NAMES",
    "UNITS",
    "ColumnSpec",
    "file_axes",
    "parse_columns",
    "parse_csv_trace",
]

FORMAT = "csv"

HEADER_LINES = 1000
"""The header (and any metadata above it) must start within this many non-blank lines."""

_DELIMITERS = ("\t", ";", "|", ",")  # priority order: a comma may be a decimal comma
_COMMA_NUMBER = re.compile(r"^[+-]?\d+,\d+(?:[eE][+-]?\d+)?$")
_DOT_NUMBER = re.compile(r"^[+-]?\d*\.\d+(?:[eE][+-]?\d+)?$")
_MISSING = frozenset({"", "nan", "NaN", "NAN", "null", "NULL", "NA", "n/a"})
_EOL = re.compile(r"\r\n|\r|\n")  # what pandas' C reader ends a line at
_DECIMAL_ROWS = 200  # data rows the decimal separator is detected from
_PANDAS_MAJOR = int(pd.__version__.split(".")[0])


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
    columns: Mapping[str, ColumnSpec] | None = None,
    sample_period_s: float | None = None,
    rotary_axes: Collection[str] = (),
) -> Trace:
    """Read a generic CSV trace into SI signals.

    Parameters
    ----------
    source
        Path, the file as bytes, or a binary file object (CSV is read whole).
    units
        Column name -> unit (a key of :data:`UNITS`, e.g. ``"mm"``, ``"rpm"``, ``"ms"``).
        Overrides units found in the header.
    time_column
        Name of the time column; default: the first column named like :data:`TIME_NAMES`.
        Its unit (default s) converts it to s; it must increase strictly.
    kinds
        Column name -> :class:`SignalKind` (its value or an alias of
        :data:`~backend.ingest.csv_columns.KIND_ALIASES`).
    delimiter, decimal
        Force the field delimiter / decimal separator instead of detecting them.
    axis, axis_name
        The upload's axis: columns that name no axis of their own belong to it.
    columns
        The ``columns`` spec from :func:`parse_columns`: kind, axis and unit by column.
    sample_period_s
        Sample period, s, for a file without a time column: time = ``arange(n) * period``.
        A time column in the file wins.
    rotary_axes
        Axis names (as the file or the spec writes them) of rotary axes: positions and
        velocities without a given unit are taken in deg and deg/min, not mm and mm/min.

    Returns
    -------
    Trace
        ``format="csv"``; one :class:`TraceSignal` per numeric signal column, ``id`` and
        ``name`` the column header, ``interval`` the median time step. Leading empty cells
        of a column are dropped, later ones take the last value above them. ``metadata``:
        the file's ``key;value`` lines, ``delimiter``, ``decimal``, ``time_column`` or
        ``sample_period_s``, and where there are any ``assumed_units``
        (``"X1_ActualPosition=mm; time=s"``) and ``ignored_columns`` (text columns,
        ``"; "``-separated).

    Raises
    ------
    IngestError
        415 for binary (non-text) content, 422 for text that is not a usable trace.

    Examples
    --------
    >>> data = b"X1_ActualPosition,X1_ActualVelocity,Machining_Process\\n1,0,Prep\\n2,10,Cut\\n"
    >>> trace = parse_csv_trace(data, sample_period_s=0.1, units={"X1_ActualVelocity": "mm/s"})
    >>> [(s.kind.value, s.axis_name, s.unit) for s in trace]
    [('position_actual_1', 'X1', 'm'), ('velocity_actual', 'X1', 'm/s')]
    >>> trace.signals[1].value.tolist(), trace.metadata["ignored_columns"]
    ([0.0, 0.01], 'Machining_Process')
    >>> trace.metadata["assumed_units"]
    'X1_ActualPosition=mm'
    """
    if decimal is not None and decimal not in (".", ","):
        raise IngestError(f"decimal separator must be '.' or ',', got {decimal!r}", 422)
    if sample_period_s is not None and not (math.isfinite(sample_period_s) and sample_period_s > 0):
        raise IngestError(f"sample_period_s must be a finite number > 0 s, got {sample_period_s}")
    raw = _read(source)
    table = _read_table(raw, *_decode(raw), delimiter, decimal)
    names = table.names
    units = dict(units or {})
    kinds_ = parse_kinds(kinds or {})
    for key in list(units) + list(kinds_):
        if key not in names:
            raise IngestError(
                f"unit/kind given for column {key!r}, which the file does not have "
                f"(columns: {', '.join(names)})",
                422,
            )
    specs = resolve_spec(columns or {}, names)
    for name, spec in specs.items():
        if spec.unit is not None and name in units and units[name] != spec.unit:
            raise IngestError(
                f"column {name!r}: unit given twice ({units[name]!r} in units, "
                f"{spec.item!r} in columns)",
                422,
            )
    forced = set(units) | set(kinds_) | set(specs)
    ti = find_time(names, time_column)
    if ti is not None and names[ti] in specs:
        raise IngestError(f"columns: item {specs[names[ti]].item!r} names the time column", 422)
    if (
        ti is not None
        and time_column is None
        and sample_period_s is not None
        and names[ti] not in forced
        and table.numeric(ti, forced=False) is None
    ):
        ti = None  # a text column named like time (a date): the period gives the time
    meta = dict(table.metadata)
    assumed: list[str] = []
    if ti is None:
        if sample_period_s is None:
            raise IngestError(
                f"no time column found (columns: {', '.join(names)}); "
                "give sample_period_s (e.g. 0.1) or time_column",
                422,
            )
        time = np.arange(table.rows, dtype=np.float64) * sample_period_s
        meta["sample_period_s"] = repr(float(sample_period_s))
    else:
        hint = "; give sample_period_s (e.g. 0.1) or time_column" if time_column is None else ""
        time = _time(table, ti, units, assumed, hint)
        meta["time_column"] = names[ti]
    if time.size < 2:
        raise IngestError("CSV trace needs at least two data rows", 422)
    values: dict[str, np.ndarray] = {}
    ignored: list[str] = []
    for j, name in enumerate(names):
        if j == ti:
            continue
        col = table.numeric(j, forced=name in forced)
        if col is None:
            ignored.append(name)
        elif not np.isnan(col).all():
            values[name] = col
        elif not (name.startswith("col") or not name) or name in forced:
            raise IngestError(f"column {name!r} has no values", 422)
        # else: an empty trailing column from a trailing delimiter
    if not values:
        besides = f"the time column {names[ti]!r}" if ti is not None else "the time"
        text = f"; text columns ignored: {', '.join(ignored)}" if ignored else ""
        raise IngestError(f"no numeric signal columns besides {besides}{text}", 422)
    plans = plan_columns(
        list(values),
        units=units,
        header_units=table.header_units,
        kinds=kinds_,
        specs=specs,
        axis=axis,
        axis_name=axis_name,
        rotary_axes=rotary_axes,
    )
    signals = []
    intervals: dict[int, float] = {}  # by first sample: most signals share one
    for name, col in values.items():
        plan = plans[name]
        if plan.assumed:
            assumed.append(f"{name}={plan.file_unit}")
        signals.append(_signal(name, col, time, plan, intervals))
    if assumed:
        meta["assumed_units"] = "; ".join(assumed)
    if ignored:
        meta["ignored_columns"] = "; ".join(ignored)
    return Trace(format=FORMAT, signals=tuple(signals), metadata=meta)


# -- reading ------------------------------------------------------------------------------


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


def _decode(raw: bytes) -> tuple[str, str]:
    """The text and its codec: UTF-8 (with or without BOM), else Latin-1."""
    try:
        return raw.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        return raw.decode("latin-1"), "latin-1"


def _lines(text: str, start: int = 0, first_no: int = 1) -> Iterator[tuple[int, int, str]]:
    """(line number, offset, line) of the lines of ``text`` from offset ``start``."""
    no, pos = first_no, start
    for m in _EOL.finditer(text, start):
        yield no, pos, text[pos : m.start()]
        pos, no = m.end(), no + 1
    if pos < len(text):
        yield no, pos, text[pos:]


def _split(line: str, delim: str) -> list[str]:
    if '"' not in line:  # the common case, ~5x faster than the csv module
        return [f.strip() for f in line.split(delim)]
    try:
        return [f.strip() for f in next(csv.reader([line], delimiter=delim))]
    except csv.Error as exc:  # over-long quoted fields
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


def _tail_lines(text: str, n: int = 50) -> list[str]:
    """The last ``n`` non-blank lines of ``text``."""
    window = 65536
    while True:
        tail = text[-window:]
        lines = _EOL.split(tail)
        if len(tail) < len(text):
            lines = lines[1:]  # cut by the window
        found = [line for line in lines if line.strip()][-n:]
        if len(found) >= n or len(tail) == len(text):
            return found
        window *= 4


def _is_number(text: str) -> bool:
    if text in _MISSING:
        return True
    try:
        float(text.replace(",", ".", 1) if "," in text and "." not in text else text)
    except ValueError:
        return False
    return True


def _counts(fields: list[str]) -> tuple[int, int]:
    """(numbers, words) among the non-empty cells of a row."""
    numbers = words = 0
    for f in fields:
        if f not in _MISSING:
            if _is_number(f):
                numbers += 1
            else:
                words += 1
    return numbers, words


def _is_data_row(fields: list[str], above: list[str] | None) -> bool:
    """An all-numeric row of two or more fields, or a mostly numeric one under a header.

    The second case lets text columns in (``198,0,...,Prep``): a row with at least two
    numbers and no more words than numbers counts when the row above is all words (or
    units) of at least as many fields: the header, or a units row.
    """
    if len(fields) < 2:
        return False
    numbers, words = _counts(fields)
    if numbers and not words:
        return True
    if above is None or numbers < 2 or words > numbers or len(above) < 2:
        return False
    while fields and not fields[-1]:
        fields = fields[:-1]
    above_numbers, above_words = _counts(above)
    units_row = all(strip_brackets(f) in UNITS for f in above)  # "1" is a unit there
    return (units_row or not above_numbers) and above_words > 0 and len(above) >= len(fields)


@dataclass
class _Table:
    """The file read: column names, header units, and the data block parsed by pandas."""

    names: list[str]
    header_units: dict[str, str]
    frame: pd.DataFrame
    text: str
    start: int
    first_line: int
    delimiter: str
    decimal: str
    metadata: dict[str, str]
    _line_nos: list[int] | None = field(default=None, repr=False)

    @property
    def rows(self) -> int:
        return len(self.frame)

    def line_no(self, row: int) -> int:
        """File line number of data row ``row`` (blank lines skipped as pandas does)."""
        if self._line_nos is None:
            blank = " \t".replace(self.delimiter, "")
            self._line_nos = [
                no
                for no, _, line in _lines(self.text, self.start, self.first_line)
                if line.strip(blank)
            ]
        return self._line_nos[row]

    def cell(self, row: int, col: int) -> str:
        """The cell as written in the file."""
        no = self.line_no(row)
        for n, _, line in _lines(self.text, self.start, self.first_line):
            if n == no:
                fields = _split(line, self.delimiter)
                return fields[col] if col < len(fields) else ""
        return ""

    def numeric(self, col: int, *, forced: bool, hint: str = "") -> np.ndarray | None:
        """Column ``col`` as float64, NaN where empty; None for a text column (see the
        module docstring) unless ``forced``. Raises naming the first cell that is no
        finite number, ``hint`` appended."""
        s = self.frame[col]
        name = self.names[col]
        if s.dtype.kind in "iuf":
            values = s.to_numpy(dtype=np.float64, na_value=np.nan)
        else:
            if not forced and not _is_number(_first_cell(s)):
                return None  # a text column
            text = s.astype(object).where(s.notna(), "").astype(str).str.strip()
            missing = text.isin(_MISSING).to_numpy()
            if self.decimal == ",":
                text = text.str.replace(",", ".", regex=False)
            num = pd.to_numeric(text.where(~missing, ""), errors="coerce")
            values = num.to_numpy(dtype=np.float64, na_value=np.nan)
            bad = np.flatnonzero(np.isnan(values) & ~missing)
            if bad.size:
                row = int(bad[0])
                raise IngestError(
                    f"line {self.line_no(row)}, column {name!r}: "
                    f"{self.cell(row, col)!r} is not a number{hint}",
                    422,
                )
        inf = np.flatnonzero(np.isinf(values))
        if inf.size:
            row = int(inf[0])
            raise IngestError(
                f"line {self.line_no(row)}, column {name!r}: {self.cell(row, col)!r} is not finite",
                422,
            )
        return values


def _first_cell(s: pd.Series) -> str:
    """The first non-empty cell of a column read as strings, stripped; "" if none."""
    for value in s[s.notna()]:
        cell = str(value).strip()
        if cell not in _MISSING:
            return cell
    return ""


def _read_table(
    raw: bytes, text: str, encoding: str, delimiter: str | None, decimal: str | None
) -> _Table:
    tail = _tail_lines(text)
    if not tail:
        raise IngestError("CSV file holds only blank lines", 422)
    delim = delimiter or _detect_delimiter(tail)
    # Metadata, header and units row sit in the first lines; only those are split here.
    rows: list[tuple[int, int, list[str]]] = []
    lines = _lines(text)
    data_at = None
    for no, pos, line in lines:
        if not line.strip():
            continue
        fields = _split(line, delim)
        rows.append((no, pos, fields))
        if _is_data_row(fields, rows[-2][2] if len(rows) > 1 else None):
            data_at = len(rows) - 1
            break
        if len(rows) >= HEADER_LINES:
            break
    if data_at is None:
        raise IngestError(
            f"no numeric data rows found in the first {len(rows)} lines: not a CSV trace", 422
        )
    header_at = data_at - 1 if data_at > 0 and len(rows[data_at - 1][2]) >= 2 else None
    width = len(rows[data_at][2])
    if header_at is not None:
        width = max(width, len(rows[header_at][2]))
    header_rows = [(no, f) for no, _, f in rows]
    names, header_units, names_at = header_names(header_rows, header_at, width)
    metadata = _metadata(header_rows[: names_at if names_at is not None else data_at])
    first_no, start, first = rows[data_at]
    after = (_split(line, delim) for _, _, line in itertools.islice(lines, _DECIMAL_ROWS))
    sample = [first, *after]
    dec = decimal or _detect_decimal(sample, delim)
    offset = start
    if encoding == "utf-8":
        offset = len(text[:start].encode()) + (3 if raw.startswith(b"\xef\xbb\xbf") else 0)
    # pandas reads bytes about twice as fast as a str (it would encode it again)
    frame = _pandas(memoryview(raw)[offset:], encoding, (text, start, first_no), delim, dec, width)
    metadata |= {"delimiter": delim, "decimal": dec}
    return _Table(names, header_units, frame, text, start, first_no, delim, dec, metadata)


def _pandas(
    data: memoryview,
    encoding: str,
    where: tuple[str, int, int],
    delim: str,
    dec: str,
    width: int,
) -> pd.DataFrame:
    """The data block by pandas' C reader: numeric columns float/int, others strings.

    A row of more fields than the header is an error naming its line, unless the extra
    fields are all empty (a trailing delimiter).
    """
    options: dict[str, Any] = {
        "sep": delim,
        "decimal": dec,
        "header": None,
        "index_col": False,
        "engine": "c",
        "na_values": sorted(_MISSING),
        "keep_default_na": False,
        "skip_blank_lines": True,
        "quotechar": '"',
        "low_memory": False,
        "encoding": encoding,
    }
    if _PANDAS_MAJOR < 3:  # pandas 3 parses every number as float() would, pandas 2 only so
        options["float_precision"] = "round_trip"
    try:
        return pd.read_csv(io.BytesIO(data), names=range(width), **options)
    except pd.errors.ParserError as exc:  # too many fields, or broken quoting
        widest = width
        for no, _, line in _lines(*where):
            fields = _split(line, delim)
            if len(fields) > width and any(fields[width:]):
                raise IngestError(
                    f"line {no}: {len(fields)} fields, but the header has {width} columns", 422
                ) from None
            widest = max(widest, len(fields))
        if widest == width:
            reason = str(exc).replace("Error tokenizing data. C error: ", "").strip()
            raise IngestError(f"unreadable CSV data: {reason}", 422) from None
    try:
        frame = pd.read_csv(io.BytesIO(data), names=range(widest), **options)
    except (ValueError, OverflowError) as exc:  # ParserError is a ValueError
        raise IngestError(f"unreadable CSV data: {exc}"[:300], 422) from None
    return frame.iloc[:, :width]


def _metadata(rows: list[tuple[int, list[str]]]) -> dict[str, str]:
    meta: dict[str, str] = {}
    for _, fields in rows:
        if fields and fields[0]:
            meta[fields[0].rstrip(":")] = " ".join(f for f in fields[1:] if f)
    return meta


def _detect_decimal(rows: list[list[str]], delim: str) -> str:
    if delim == ",":
        return "."
    comma = dot = 0
    for fields in rows:
        for f in fields:
            if _COMMA_NUMBER.match(f):
                comma += 1
            elif _DOT_NUMBER.match(f):
                dot += 1
    return "," if comma > dot else "."


# -- building the trace -------------------------------------------------------------------


def _time(
    table: _Table, ti: int, units: Mapping[str, str], assumed: list[str], hint: str
) -> np.ndarray:
    t_name = table.names[ti]
    given = units.get(t_name, table.header_units.get(t_name))
    if given is None:
        assumed.append(f"{t_name}=s")
    t_unit, t_scale = si_unit(t_name, given or "s")
    if t_unit != "s":
        raise IngestError(f"time column {t_name!r}: unit must be a time unit, not {t_unit!r}", 422)
    t_col = table.numeric(ti, forced=True, hint=hint)
    assert t_col is not None  # forced: a number or an error
    empty = np.flatnonzero(np.isnan(t_col))
    if empty.size:
        raise IngestError(
            f"line {table.line_no(int(empty[0]))}, time column {t_name!r}: empty time", 422
        )
    time = t_col * t_scale
    back = np.flatnonzero(np.diff(time) <= 0.0)
    if back.size:
        i = int(back[0]) + 1
        raise IngestError(
            f"line {table.line_no(i)}, time column {t_name!r}: time {t_col[i]:g} does not "
            f"increase (previous {t_col[i - 1]:g})",
            422,
        )
    return time


def _signal(
    name: str, col: np.ndarray, time: np.ndarray, plan: ColumnPlan, intervals: dict[int, float]
) -> TraceSignal:
    first = int(np.flatnonzero(~np.isnan(col))[0])
    values = col[first:]
    # forward fill the empty cells
    idx = np.where(np.isnan(values), 0, np.arange(values.size))
    np.maximum.accumulate(idx, out=idx)
    values = values[idx]
    unit, scale = si_unit(name, plan.file_unit)
    t = time[first:]
    if first not in intervals:
        steps = np.diff(t if t.size > 1 else time)
        intervals[first] = float(np.median(steps))
    interval = intervals[first]
    return TraceSignal(
        id=name,
        name=name,
        variable=split_name(name.lstrip("+"))[0] if looks_nc(name) else name,
        axis=plan.axis,
        axis_name=plan.axis_name,
        description="",
        kind=plan.kind,
        unit=unit,
        interval=interval,
        time=t.copy(),
        value=values * scale if scale != 1.0 else values,
        file_unit=plan.file_unit,
    )
