"""Write traces in the SINUMERIK Operate trace session format (what the parser reads).

Used by tests and the demo-data generator to turn simulated signals into real-format
files: values are written only when their text changes, a row where nothing changed is
left out, and signals of different intervals share one frame, as the controller does.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import IO
from xml.sax.saxutils import quoteattr

import numpy as np
import numpy.typing as npt

from backend.ingest.sinumerik import Quantity, UnitRule, split_name, variable_info
from backend.ingest.trace import Trace, TraceSignal

DEFAULT_VERSION = "01.00.03.02"

_UNITS_TYPE = {
    Quantity.POSITION: "posn",
    Quantity.VELOCITY: "velo",
    Quantity.CURRENT: "current",
}
# For variables not in the parser's table, the unitsType that makes the parser give the
# signal's SI unit back.
_UNITS_TYPE_OF_SI = {
    "m": "posn",
    "rad": "posn",
    "m/s": "velo",
    "rad/s": "velo",
    "A": "current",
}
_ROTARY_UNITS = ("rad", "rad/s")


def sinumerik_signal(
    name: str,
    value: npt.ArrayLike,
    interval: float,
    *,
    t0: float = 0.0,
    description: str = "",
    rotary: bool = False,
    axis_name: str | None = None,
    units_type: str = "",
) -> TraceSignal:
    """A :class:`TraceSignal` for an NC variable from SI values on a uniform grid.

    Parameters
    ----------
    name
        NC variable, e.g. ``"/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 2]"``.
    value
        Samples in SI (m, rad, m/s, rad/s, A, N*m, %), shape (n,).
    interval
        Sampling interval, s (0.002 servo, 0.004 IPO).
    t0
        Time of the first sample, s.
    rotary
        True if the axis is rotary (the file gets degrees instead of mm).
    units_type
        ``unitsType`` for variables not in the table (``posn``, ``velo``, ``current``).
    """
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    info = variable_info(name, units_type, rotary=rotary)
    variable, axis = split_name(name)
    return TraceSignal(
        id="",
        name=name,
        variable=variable,
        axis=axis,
        axis_name=axis_name if axis_name is not None else (None if axis is None else f"AX{axis}"),
        description=description,
        kind=info.kind,
        unit=info.rule.unit,
        interval=float(interval),
        time=t0 + float(interval) * np.arange(v.size, dtype=np.float64),
        value=v.copy(),
        file_unit=info.rule.file_unit,
        data_type="float" if variable.endswith("32") else "double",
    )


def write_sinumerik(
    dest: str | os.PathLike[str] | IO[bytes],
    trace: Trace | Sequence[TraceSignal] | Mapping[str, tuple[npt.ArrayLike, float]],
    *,
    start_time: datetime | None = None,
    version: str = DEFAULT_VERSION,
    decimals: int | None = 6,
    domain: str = "NCU_1",
) -> int:
    """Write signals as a SINUMERIK trace session; return the number of bytes written.

    Parameters
    ----------
    dest
        Path or binary file object.
    trace
        A parsed :class:`Trace` (its first frame's start time is kept), signals (e.g. from
        :func:`sinumerik_signal`), or plain arrays as ``{NC variable: (SI values,
        interval in s)}`` (linear axes, first sample at 0 s). Ids are renumbered f1..fN
        in the given order.
    start_time
        Wall-clock start written to the frame header (default: the trace's, else now);
        a naive datetime is taken as UTC.
    decimals
        Digits after the point for values and times, as the controller writes them (6);
        None writes values with full float precision (``repr``).

    Examples
    --------
    >>> import io
    >>> import numpy as np
    >>> from backend.ingest.sinumerik import parse_sinumerik
    >>> buf = io.BytesIO()
    >>> _ = write_sinumerik(buf, {
    ...     "/Nck/!SD/nckServoDataCmdPos2ndEnc64 [u1, 2]": (np.array([0.0, 1e-3, 1e-3]), 0.002),
    ...     "/Nck/!SD/nckServoDataActCurr32 [u1, 2]": (np.array([0.5, 0.5]), 0.004),
    ... })
    >>> [line.strip() for line in buf.getvalue().decode().splitlines() if "<rec" in line]
    ['<rec time="0.000000" f1="0.000000" f2="0.500000"/>', '<rec time="0.002000" f1="1.000000"/>']
    >>> parse_sinumerik(buf.getvalue()).signals[0].value.tolist()
    [0.0, 0.001, 0.001]
    """
    if isinstance(trace, Trace):
        signals = list(trace.signals)
    elif isinstance(trace, Mapping):
        signals = [sinumerik_signal(name, v, dt) for name, (v, dt) in trace.items()]
    else:
        signals = list(trace)
    if not signals:
        raise ValueError("write_sinumerik needs at least one signal")
    if start_time is None:
        start_time = trace.start_time if isinstance(trace, Trace) else None
    start_time = start_time or datetime.now(UTC)
    # A naive time is taken as UTC (not as the server's local time).
    start_time = (
        start_time.replace(tzinfo=UTC) if start_time.tzinfo is None else start_time
    ).astimezone(UTC)
    text = "".join(_document(signals, start_time, version, decimals, domain)).encode("utf-8")
    if isinstance(dest, str | os.PathLike):
        with open(dest, "wb") as f:
            f.write(text)
    else:
        dest.write(text)
    return len(text)


def _file_rule(sig: TraceSignal) -> tuple[str, UnitRule]:
    """The unitsType to write and the unit rule the parser will apply to this signal.

    Writing is the parser's inverse: known variables take the table's unit; others get
    the unitsType of their SI unit (m -> posn ...), or "none" and are written in SI.
    """
    units_type = _UNITS_TYPE_OF_SI.get(sig.unit, "none")
    info = variable_info(sig.name, units_type, rotary=sig.unit in _ROTARY_UNITS)
    return _UNITS_TYPE.get(info.quantity, "none"), info.rule


def _signal_attrs(sig: TraceSignal, key: str, domain: str) -> str:
    units_type = _file_rule(sig)[0]
    data_type = sig.data_type or "double"
    return (
        f'key={quoteattr(key)} event="255" unitsType="{units_type}" name={quoteattr(sig.name)} '
        f"domain={quoteattr(domain)} description={quoteattr(sig.description)} "
        f'displayRes="5" eventChannel="1" dataType={quoteattr(data_type)}'
    )


def _seconds(x: float) -> str:
    """A time in s as the controller writes it (6 decimals), exact if that would round."""
    text = f"{x:.6f}"
    return text if float(text) == x else repr(x)


def _file_values(sig: TraceSignal) -> np.ndarray:
    scale = _file_rule(sig)[1].scale
    return sig.value / scale if scale != 1.0 else sig.value


_INTEGER_TYPES = frozenset(
    {
        "bool",
        "byte",
        "ubyte",
        "char",
        "word",
        "uword",
        "int",
        "uint",
        "dword",
        "udword",
        "long",
        "ulong",
    }
)


def _format(values: np.ndarray, decimals: int | None, data_type: str = "") -> list[str]:
    if data_type.lower() in _INTEGER_TYPES and np.all(values == np.rint(values)):
        return [str(v) for v in np.rint(values).astype(np.int64).tolist()]
    if decimals is None:
        return [repr(v) for v in values.tolist()]
    fmt = f"%.{decimals}f"
    out = [fmt % v for v in values.tolist()]
    # "-0.000000" and "0.000000" are the same value; keep change detection on values.
    neg_zero = "-" + fmt % 0.0
    return [fmt % 0.0 if s == neg_zero else s for s in out]


def _document(
    signals: list[TraceSignal],
    start_time: datetime,
    version: str,
    decimals: int | None,
    domain: str,
) -> list[str]:
    out: list[str] = [
        '<?xml version="1.0" encoding="utf-8" ?>\n',
        "<!--XML file generated by AxisWatch in the SINUMERIK Solution Line Trace format-->\n",
        f"<traceSession version={quoteattr(version)}>\n",
        "<traceCaptureSetup_V20>\n",
    ]
    intervals = sorted({s.interval for s in signals})
    out.append(
        f' <sampleRateSettings servoSampleRate="{_seconds(intervals[0])}" '
        f'ipo1SampleRate="{_seconds(intervals[-1])}"/>\n'
    )
    out.append(" <signalSettings>\n")
    for i, sig in enumerate(signals, start=1):
        out.append(f" <signal {_signal_attrs(sig, f's{i}', domain)}/>\n")
    out.append(" </signalSettings>\n</traceCaptureSetup_V20>\n")

    # The shared time base: every signal's sample times, in integer ns so that a 2 ms
    # and a 4 ms grid meet exactly.
    ticks = []
    for sig in signals:
        if len(sig) == 0:
            raise ValueError(f"signal {sig.name}: no samples")
        if not (np.all(np.isfinite(sig.value)) and np.all(np.isfinite(sig.time))):
            raise ValueError(f"signal {sig.name}: values and times must be finite")
        t = np.rint(sig.time * 1e9).astype(np.int64)
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"signal {sig.name}: times must increase")
        # The format has one interval per signal: the parser rebuilds t0 + k * interval.
        drift = np.abs(sig.time - sig.time[0] - sig.interval * np.arange(len(sig))).max()
        if drift > 0.25 * sig.interval:
            raise ValueError(
                f"signal {sig.name}: not sampled every {sig.interval:g} s "
                f"(times stray up to {drift:g} s from that grid)"
            )
        ticks.append(t)
    grid = np.unique(np.concatenate(ticks))
    rows: list[list[str]] = [[] for _ in range(grid.size)]
    for i, (sig, t) in enumerate(zip(signals, ticks, strict=True), start=1):
        texts = _format(_file_values(sig), decimals, sig.data_type)
        arr = np.array(texts)
        changed = np.ones(arr.size, dtype=bool)
        changed[1:] = arr[1:] != arr[:-1]
        where = np.searchsorted(grid, t)
        key = f"f{i}"
        for r, j in zip(where[changed].tolist(), np.flatnonzero(changed).tolist(), strict=True):
            rows[r].append(f' {key}="{texts[j]}"')

    time_fmt = "%.6f" if decimals is None else f"%.{max(decimals, 6)}f"
    stop = grid[-1] / 1e9
    stamp = start_time.strftime("%Y-%m-%dT%H:%M:%S.") + f"{start_time.microsecond // 1000:03d}Z"
    out.append('<traceData dataFrames="1">\n <dataFrame>\n')
    out.append(
        f'  <frameHeader dropOuts="0" startTime="{stamp}" stopInc="{time_fmt % stop}" '
        'startTriggerInc="0.000000" stopTriggerInc="0.000000"/>\n'
    )
    for i, sig in enumerate(signals, start=1):
        out.append(
            f"  <dataSignal {_signal_attrs(sig, f's{i}', domain)} "
            f'datapointCount="{len(sig)}" interval="{_seconds(sig.interval)}" id="f{i}"/>\n'
        )
    times = (grid / 1e9).tolist()
    for tt, row in zip(times, rows, strict=True):
        if row:
            out.append(f'  <rec time="{time_fmt % tt}"{"".join(row)}/>\n')
    out.append(" </dataFrame>\n</traceData>\n</traceSession>\n")
    return out


__all__ = ["DEFAULT_VERSION", "sinumerik_signal", "write_sinumerik"]
