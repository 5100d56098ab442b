"""SINUMERIK Operate "Trace" session XML (840D sl): streaming parser and variable table.

File layout (``traceSession`` 01.00.xx.xx)::

    <traceSession version="01.00.03.02">
      <traceCaptureSetup_V20> sampleRateSettings, signalSettings </traceCaptureSetup_V20>
      (traceDisplaySetup_V20, older traceCaptureSetup duplicates, trigger settings: ignored)
      <traceData dataFrames="1">
        <dataFrame>
          <frameHeader startTime=".." stopInc=".." dropOuts=".."/>
          <dataSignal id="f1" name="/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 2]"
                      interval="0.002000" datapointCount="1500" unitsType="posn" .../>
          <rec time="0.000000" f1=".." f2=".."/>
          ...

A value is written only when it changes and a row with no change is left out, so each
signal is rebuilt on its own uniform grid ``t0 + k * interval`` (k < datapointCount) by
forward-filling the values written. Signals at servo (2 ms) and IPO (4 ms) rate share
one frame. No unit strings are written: the unit follows from the NC variable
(:data:`VARIABLES`) or, for variables not in the table, from ``unitsType``.

The file is parsed with :func:`xml.etree.ElementTree.iterparse`, each ``rec`` is
consumed as it ends and the frame's children are cleared every few hundred rows, so
memory holds the compact per-signal arrays, not the document.
"""

from __future__ import annotations

import array
import enum
import io
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import IO, BinaryIO

import numpy as np

from backend.ingest.errors import IngestError
from backend.ingest.trace import SignalKind, Trace, TraceFrame, TraceSignal

FORMAT = "sinumerik"

KNOWN_VERSIONS = re.compile(r"01\.00\.\d{2}\.\d{2}")
"""Schema versions accepted: 01.00.xx.xx (the sample is 01.00.03.02)."""

HEAD_BYTES = 64 * 1024
"""How much of the file :func:`is_sinumerik_trace` and the version check look at."""

MIN_INTERVAL = 1e-6
"""Shortest sampling interval accepted, s (drive current-control cycles are tens of us)."""
MAX_INTERVAL = 3600.0
"""Longest sampling interval accepted, s."""
MAX_SAMPLES = 20_000_000
"""Most samples one signal may have (11 h at 2 ms; 160 MB per float64 array)."""

_CLEAR_EVERY = 512  # rec rows between clearing the frame's children (memory vs. overhead)


class Quantity(enum.StrEnum):
    """Physical quantity of a variable, which decides its file unit and SI unit."""

    POSITION = "position"
    VELOCITY = "velocity"
    SPEED = "speed"
    CURRENT = "current"
    TORQUE = "torque"
    PERCENT = "percent"
    NONE = "none"


@dataclass(frozen=True)
class UnitRule:
    """File unit, SI unit and the factor SI = file * scale."""

    file_unit: str
    unit: str
    scale: float


_DEG = math.pi / 180.0
_LINEAR: dict[Quantity, UnitRule] = {
    Quantity.POSITION: UnitRule("mm", "m", 1e-3),
    Quantity.VELOCITY: UnitRule("mm/min", "m/s", 1e-3 / 60.0),
    Quantity.SPEED: UnitRule("rpm", "rad/s", 2.0 * math.pi / 60.0),
    Quantity.CURRENT: UnitRule("A", "A", 1.0),
    Quantity.TORQUE: UnitRule("Nm", "N*m", 1.0),
    Quantity.PERCENT: UnitRule("%", "%", 1.0),
    Quantity.NONE: UnitRule("", "", 1.0),
}
# Rotary axes: positions in degrees, axis velocities in deg/min; the rest as linear axes.
_ROTARY: dict[Quantity, UnitRule] = {
    **_LINEAR,
    Quantity.POSITION: UnitRule("deg", "rad", _DEG),
    Quantity.VELOCITY: UnitRule("deg/min", "rad/s", _DEG / 60.0),
}

VARIABLES: dict[str, tuple[SignalKind, Quantity]] = {
    # Servo trace data /Nck/!SD/..., written with a 32 or 64 suffix (float or double).
    "nckServoDataCmdPos1stEnc": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "nckServoDataCmdPos2ndEnc": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "nckServoDataActPos1stEnc": (SignalKind.POSITION_ACTUAL_1, Quantity.POSITION),
    "nckServoDataActPos2ndEnc": (SignalKind.POSITION_ACTUAL_2, Quantity.POSITION),
    "nckServoDataCtrlDev": (SignalKind.CONTROL_DEVIATION, Quantity.POSITION),
    "nckServoDataContDev": (SignalKind.CONTOUR_DEVIATION, Quantity.POSITION),
    "nckServoDataCmdVelCtrlIn": (SignalKind.VELOCITY_SETPOINT, Quantity.VELOCITY),
    "nckServoDataActVelMot": (SignalKind.MOTOR_SPEED, Quantity.SPEED),
    "nckServoDataActCurr": (SignalKind.IQ, Quantity.CURRENT),
    "nckServoDataCmdTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "nckServoDataDrvLoad": (SignalKind.LOAD, Quantity.PERCENT),
    # Axis data /Nck/!SEMA/... (OPI block SEMA) and the matching system variables.
    "cmdContrPos": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "measPos1": (SignalKind.POSITION_ACTUAL_1, Quantity.POSITION),
    "measPos2": (SignalKind.POSITION_ACTUAL_2, Quantity.POSITION),
    "lag": (SignalKind.FOLLOWING_ERROR, Quantity.POSITION),
    "vaLagError": (SignalKind.FOLLOWING_ERROR, Quantity.POSITION),
    "aaVactB": (SignalKind.VELOCITY_ACTUAL, Quantity.VELOCITY),
    "aaVactM": (SignalKind.VELOCITY_ACTUAL, Quantity.VELOCITY),
    "aaCurr": (SignalKind.IQ, Quantity.CURRENT),
    "vaCurr": (SignalKind.IQ, Quantity.CURRENT),
    "aaTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "vaTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "aaLoad": (SignalKind.LOAD, Quantity.PERCENT),
    "vaLoad": (SignalKind.LOAD, Quantity.PERCENT),
}
"""NC variable (without path, axis index and the 32/64 suffix) -> (kind, quantity)."""

UNITS_TYPES: dict[str, Quantity] = {
    "posn": Quantity.POSITION,
    "velo": Quantity.VELOCITY,
    "current": Quantity.CURRENT,
    "none": Quantity.NONE,
}
"""``unitsType`` -> quantity, used for variables not in :data:`VARIABLES`."""

_NAME = re.compile(r"^(?P<path>.*/)?(?P<var>[^/\[\]\s]+)\s*(?:\[(?P<index>[^\]]*)\])?\s*$")
_INDEX = re.compile(r"\s*u(?P<unit>\d+)\s*[,;\s]\s*(?P<axis>\d+)\s*")
_BITS = re.compile(r"^(nckServoData\w+?)(?:32|64)$")


@dataclass(frozen=True)
class VariableInfo:
    """What the variable name says about a signal."""

    variable: str
    axis: int | None
    kind: SignalKind
    quantity: Quantity
    rule: UnitRule


def split_name(name: str) -> tuple[str, int | None]:
    """Variable and axis number of an NC variable name.

    ``"/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 2]"`` -> ``("nckServoDataActPos1stEnc64", 2)``;
    the CSV export's ``[u1; 2]`` is accepted too.
    """
    m = _NAME.match(name)
    if m is None:
        return name.strip(), None
    axis = None
    index = m.group("index")
    if index is not None:
        im = _INDEX.fullmatch(index)
        if im is not None:
            axis = int(im.group("axis"))
    return m.group("var"), axis


def base_variable(variable: str) -> str:
    """The variable without its 32/64-bit suffix (servo data only)."""
    m = _BITS.match(variable)
    return m.group(1) if m else variable


def variable_info(name: str, units_type: str = "", *, rotary: bool = False) -> VariableInfo:
    """Kind and unit rule of a signal from its NC variable name (and ``unitsType``).

    Parameters
    ----------
    name
        Full NC variable name, e.g. ``/Nck/!SD/nckServoDataActCurr32 [u1, 2]``.
    units_type
        The ``unitsType`` attribute; decides the quantity of variables not in the table.
    rotary
        True for a rotary axis: positions in degrees (-> rad), velocities in deg/min (-> rad/s).
    """
    variable, axis = split_name(name)
    entry = VARIABLES.get(base_variable(variable))
    if entry is None:
        kind, quantity = SignalKind.UNKNOWN, UNITS_TYPES.get(units_type, Quantity.NONE)
    else:
        kind, quantity = entry
    rule = (_ROTARY if rotary else _LINEAR)[quantity]
    return VariableInfo(variable, axis, kind, quantity, rule)


def is_sinumerik_trace(head: bytes) -> bool:
    """True if these first bytes of a file look like a SINUMERIK trace session."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return text.startswith(b"<") and re.search(rb"<traceSession[\s>]", head) is not None


def _check_head(head: bytes) -> str:
    """Check the start of the file; return the declared schema version or raise 415."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if not text:
        what = "empty file (0 bytes)" if not head else "file holds only whitespace"
        raise IngestError(f"{what}: not a SINUMERIK trace session", 415)
    if not text.startswith(b"<"):
        raise IngestError(
            f"not XML (starts with {text[:16]!r}): not a SINUMERIK trace session", 415
        )
    if b"<!ENTITY" in head or b"<!DOCTYPE" in head:
        raise IngestError("XML with DTD/entity declarations is not accepted", 415)
    m = re.search(rb"<traceSession(?P<attrs>[\s][^>]*)?>", head)
    if m is None:
        root = re.search(rb"<([A-Za-z_][\w.:-]*)", re.sub(rb"<[?!][^>]*>", b"", text))
        found = root.group(1).decode("latin-1") if root else "none"
        raise IngestError(
            f"XML root element is <{found}>, not <traceSession>: not a SINUMERIK trace", 415
        )
    vm = re.search(rb"""\bversion\s*=\s*["']([^"']*)["']""", m.group("attrs") or b"")
    if vm is None:
        raise IngestError("<traceSession> has no version attribute", 415)
    version = vm.group(1).decode("latin-1")
    if not KNOWN_VERSIONS.fullmatch(version):
        raise IngestError(
            f"unknown traceSession schema version {version!r} (known: 01.00.xx.xx)", 415
        )
    return version


class _Prefixed(io.RawIOBase):
    """A reader that returns ``head`` first, then the rest of ``stream``.

    It counts the lines handed out, so a parse error can be told to sit at the very end
    of the file (a truncated file) rather than somewhere inside it.
    """

    def __init__(self, head: bytes, stream: IO[bytes]) -> None:
        self._head = head
        self._stream = stream
        self.lines = 1
        self.eof = False

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        if self._head:
            if size < 0 or size >= len(self._head):
                out, self._head = self._head, b""
            else:
                out, self._head = self._head[:size], self._head[size:]
        else:
            out = self._stream.read(size)
            if not out:
                self.eof = True
        self.lines += out.count(b"\n")
        return out


class _RecError(IngestError):
    """An error at one rec row; :func:`_parse_stream` adds the row's line number."""

    def __init__(self, message: str, frame_no: int, rec_no: int) -> None:
        super().__init__(message, 422)
        self.frame_no = frame_no
        self.rec_no = rec_no


def _locate_rec(stream: IO[bytes], start: int, frame_no: int, rec_no: int) -> int | None:
    """Line number of rec #rec_no (0-based) of dataFrame #frame_no, by a rescan from
    ``start``; None if the stream cannot be re-read. Only runs when reporting an error."""
    try:
        stream.seek(start)
    except (OSError, ValueError):
        return None
    frames_seen, recs_seen = -1, 0
    for line_no, line in enumerate(stream, start=1):
        if b"<dataFrame" in line:
            frames_seen += line.count(b"<dataFrame")
            recs_seen = 0
        if frames_seen == frame_no and b"<rec" in line:
            recs_seen += line.count(b"<rec ") + line.count(b"<rec/")
            if recs_seen > rec_no:
                return line_no
    return None


class _Signal:
    """Accumulates one dataSignal's writes: rec numbers and values."""

    __slots__ = ("attrs", "recs", "vals")

    def __init__(self, attrs: dict[str, str]) -> None:
        self.attrs = attrs
        self.recs = array.array("i")
        self.vals = array.array("d")


class _Frame:
    def __init__(self) -> None:
        self.header: dict[str, str] = {}
        self.signals: dict[str, _Signal] = {}
        self.rec_times = array.array("d")


def _describe(sig: _Signal) -> str:
    return f"signal {sig.attrs.get('id', '?')} ({sig.attrs.get('name', '?')})"


def _rec_text(frame_no: int, rec_no: int, time: str | None) -> str:
    at = f" (time={time})" if time is not None else ""
    return f"dataFrame {frame_no + 1}, rec #{rec_no + 1}{at}"


def parse_sinumerik(
    source: str | os.PathLike[str] | bytes | BinaryIO,
    *,
    rotary_axes: Collection[int] = (),
    axis_names: Mapping[int, str] | None = None,
) -> Trace:
    """Parse a SINUMERIK Operate trace session into SI signals on their own time grids.

    Parameters
    ----------
    source
        Path, the whole file as bytes, or a binary file object (read once, streaming).
    rotary_axes
        Axis numbers (N of ``[u1, N]``) that are rotary: positions deg -> rad,
        velocities deg/min -> rad/s. Other axes are linear: mm -> m, mm/min -> m/s.
    axis_names
        Axis number -> name (e.g. ``{2: "Y1"}``); unnamed axes are called ``AX<N>``.

    Returns
    -------
    Trace
        ``format="sinumerik"``, one :class:`TraceSignal` per dataSignal per frame.

    Raises
    ------
    IngestError
        415 if the file is not a trace session or declares an unknown schema version,
        422 if it is one but its content is invalid (the message names element, signal,
        rec and value).
    Examples
    --------
    >>> trace = parse_sinumerik(
    ...     "tests/data/sinumerik-trace/synthetic_Y1_trapezoid.xml", axis_names={2: "Y1"}
    ... )
    >>> [(s.id, s.kind.value, s.unit, s.interval, len(s)) for s in trace][4:6]
    [('f5', 'iq', 'A', 0.002, 1500), ('f6', 'position_actual_1', 'm', 0.004, 750)]
    >>> round(float(trace.find("position_setpoint", axis=2).value[-1]), 9)  # 100 mm
    0.1
    """
    if isinstance(source, bytes | bytearray | memoryview):
        return _parse_stream(io.BytesIO(bytes(source)), rotary_axes, axis_names)
    if isinstance(source, str | os.PathLike):
        with open(source, "rb") as f:
            return _parse_stream(f, rotary_axes, axis_names)
    return _parse_stream(source, rotary_axes, axis_names)


def _parse_stream(
    stream: IO[bytes], rotary_axes: Collection[int], axis_names: Mapping[int, str] | None
) -> Trace:
    try:
        start = stream.tell() if stream.seekable() else None
    except (OSError, ValueError, AttributeError):
        start = None
    head = stream.read(HEAD_BYTES)
    if not isinstance(head, bytes):
        raise TypeError("source must be opened in binary mode")
    version = _check_head(head)
    reader = _Prefixed(head, stream)
    try:
        return _parse_frames(reader, version, rotary_axes, axis_names)
    except _RecError as exc:
        line = None if start is None else _locate_rec(stream, start, exc.frame_no, exc.rec_no)
        raise IngestError(f"line {line}, {exc.message}" if line else exc.message, 422) from None


def _parse_frames(
    reader: _Prefixed,
    version: str,
    rotary_axes: Collection[int],
    axis_names: Mapping[int, str] | None,
) -> Trace:
    frames: list[_Frame] = []
    sample_rates: dict[str, float] = {}
    try:
        _scan(reader, frames, sample_rates)
    except ET.ParseError as exc:
        line, col = exc.position
        reason = str(exc).split(":")[0]
        if reader.eof and line >= reader.lines:
            reason = f"the file ends before the XML is complete, truncated? ({reason})"
        raise IngestError(
            f"XML not well-formed at line {line}, column {col}: {reason}", 422
        ) from None
    except LookupError as exc:  # an XML declaration naming an encoding Python lacks
        raise IngestError(f"XML declaration names an unknown encoding ({exc})", 422) from None
    if not frames:
        raise IngestError("no <traceData>/<dataFrame> element: the trace holds no data", 422)
    rotary = frozenset(rotary_axes)
    names = dict(axis_names or {})
    signals: list[TraceSignal] = []
    headers: list[TraceFrame] = []
    for no, frame in enumerate(frames):
        headers.append(_frame_header(no, frame))
        signals.extend(_build_signals(no, frame, headers[-1], rotary, names))
    return Trace(
        format=FORMAT,
        signals=tuple(signals),
        version=version,
        frames=tuple(headers),
        sample_rates=sample_rates,
        metadata={},
    )


def _scan(reader: _Prefixed, frames: list[_Frame], sample_rates: dict[str, float]) -> None:
    """Stream the XML; fill one :class:`_Frame` per dataFrame (raises ParseError as is)."""
    events: Iterator[tuple[str, ET.Element]] = ET.iterparse(reader, events=("start", "end"))
    root: ET.Element | None = None
    frame_el: ET.Element | None = None
    frame: _Frame | None = None
    block = ""
    since_clear = 0
    for event, el in events:
        tag = el.tag
        if event == "start":
            if root is None:
                root = el
                if tag != "traceSession":
                    raise IngestError(f"XML root element is <{tag}>, not <traceSession>", 415)
            elif tag == "dataFrame" and block == "traceData":
                frame_el, frame = el, _Frame()
            elif frame is None and el in root:
                block = tag
            continue
        if frame is not None:
            if tag == "rec":
                attrs = el.attrib
                rec_no = len(frame.rec_times)
                try:
                    frame.rec_times.append(float(attrs["time"]))
                    sigs = frame.signals
                    for key, text in attrs.items():
                        if key != "time":
                            sig = sigs[key]
                            sig.recs.append(rec_no)
                            sig.vals.append(float(text))
                except (KeyError, ValueError):
                    _rec_error(len(frames), rec_no, frame, attrs)
                since_clear += 1
                if since_clear >= _CLEAR_EVERY and frame_el is not None:
                    frame_el.clear()
                    since_clear = 0
            elif tag == "dataSignal":
                _add_signal(len(frames), frame, dict(el.attrib))
            elif tag == "frameHeader":
                frame.header = dict(el.attrib)
            elif tag == "dataFrame":
                frames.append(frame)
                el.clear()
                frame_el, frame = None, None
            continue
        if tag == "sampleRateSettings" and (not sample_rates or block.endswith("_V20")):
            sample_rates.clear()
            for key, text in el.attrib.items():
                try:
                    sample_rates[key] = float(text)
                except ValueError:
                    continue
        if root is not None and el in root:
            el.clear()
            block = ""
    if frame is not None:  # the XML parser reports truncation before we get here
        raise IngestError("dataFrame not closed", 422)


def _rec_error(frame_no: int, rec_no: int, frame: _Frame, attrs: dict[str, str]) -> None:
    """Find what is wrong with a rec row that failed the fast path and raise 422."""
    time = attrs.get("time")
    where = _rec_text(frame_no, rec_no, time)
    if time is None:
        raise _RecError(f"{where}: no time attribute", frame_no, rec_no)
    try:
        float(time)
    except ValueError:
        raise _RecError(f"{where}: time {time!r} is not a number", frame_no, rec_no) from None
    for key, text in attrs.items():
        if key == "time":
            continue
        sig = frame.signals.get(key)
        if sig is None:
            declared = ", ".join(frame.signals) or "none"
            raise _RecError(
                f"{where}: attribute {key}={text!r} names no declared dataSignal "
                f"(declared: {declared})",
                frame_no,
                rec_no,
            )
        try:
            float(text)
        except ValueError:
            raise _RecError(
                f"{where}: {_describe(sig)} value {text!r} is not a number", frame_no, rec_no
            ) from None
    raise IngestError(f"{where}: invalid rec", 422)  # pragma: no cover - defensive


def _add_signal(frame_no: int, frame: _Frame, attrs: dict[str, str]) -> None:
    where = f"dataFrame {frame_no + 1}, dataSignal #{len(frame.signals) + 1}"
    sid = attrs.get("id")
    if not sid:
        raise IngestError(f"{where} ({attrs.get('name', '?')}): no id attribute", 422)
    if sid == "time":
        raise IngestError(f"{where}: id 'time' clashes with the rec time attribute", 422)
    if sid in frame.signals:
        raise IngestError(f"{where}: duplicate dataSignal id {sid!r}", 422)
    if not attrs.get("name"):
        raise IngestError(f"{where} (id {sid}): no name attribute", 422)
    frame.signals[sid] = _Signal(attrs)


def _frame_header(frame_no: int, frame: _Frame) -> TraceFrame:
    h = frame.header
    where = f"dataFrame {frame_no + 1}, frameHeader"
    start: datetime | None = None
    if h.get("startTime"):
        try:
            start = datetime.fromisoformat(h["startTime"])
        except ValueError:
            raise IngestError(f"{where}: startTime {h['startTime']!r} is not a date", 422) from None
    stop: float | None = None
    if h.get("stopInc"):
        stop = _number(h["stopInc"], f"{where}: stopInc")
    drops = 0
    if h.get("dropOuts"):
        try:
            drops = int(h["dropOuts"])
        except ValueError:
            raise IngestError(
                f"{where}: dropOuts {h['dropOuts']!r} is not an integer", 422
            ) from None
    return TraceFrame(start_time=start, stop_inc=stop, drop_outs=drops)


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise IngestError(f"{what} {text!r} is not a number", 422) from None
    if not math.isfinite(value):
        raise IngestError(f"{what} {text!r} is not finite", 422)
    return value


def _build_signals(
    frame_no: int,
    frame: _Frame,
    header: TraceFrame,
    rotary: frozenset[int],
    axis_names: dict[int, str],
) -> list[TraceSignal]:
    where = f"dataFrame {frame_no + 1}"
    if not frame.signals:
        raise IngestError(f"{where} is empty: it declares no dataSignal", 422)
    if not frame.rec_times:
        raise IngestError(f"{where} is empty: it has no rec rows", 422)
    rec_t = np.frombuffer(frame.rec_times, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(rec_t))
    if bad.size:
        i = int(bad[0])
        raise _RecError(
            f"{_rec_text(frame_no, i, repr(rec_t[i]))}: time is not finite", frame_no, i
        )
    back = np.flatnonzero(np.diff(rec_t) < 0.0)
    if back.size:
        i = int(back[0]) + 1
        raise _RecError(
            f"{_rec_text(frame_no, i, f'{rec_t[i]:.6f}')}: time goes backwards "
            f"(previous rec at {rec_t[i - 1]:.6f})",
            frame_no,
            i,
        )
    bounded = header.stop_inc is not None
    t_end = max(header.stop_inc, rec_t[-1]) if header.stop_inc is not None else float(rec_t[-1])
    # Pop each accumulator as its signal is built, so raw writes and finished arrays
    # are not all held at once.
    out = []
    pending = frame.signals
    for sid in list(pending):
        out.append(
            _build_signal(frame_no, pending.pop(sid), rec_t, t_end, bounded, rotary, axis_names)
        )
    return out


def _build_signal(
    frame_no: int,
    sig: _Signal,
    rec_t: np.ndarray,
    t_end: float,
    bounded: bool,
    rotary: frozenset[int],
    axis_names: dict[int, str],
) -> TraceSignal:
    attrs = sig.attrs
    what = f"dataFrame {frame_no + 1}, {_describe(sig)}"
    if "interval" not in attrs:
        raise IngestError(f"{what}: no interval attribute", 422)
    interval = _number(attrs["interval"], f"{what}: interval")
    if not MIN_INTERVAL <= interval <= MAX_INTERVAL:
        raise IngestError(
            f"{what}: interval {attrs['interval']!r} outside {MIN_INTERVAL:g}..{MAX_INTERVAL:g} s",
            422,
        )
    if not sig.recs:
        raise IngestError(f"{what}: no value in any rec row", 422)
    recs = np.frombuffer(sig.recs, dtype=np.intc)
    vals = np.frombuffer(sig.vals, dtype=np.float64)
    nonfinite = np.flatnonzero(~np.isfinite(vals))
    if nonfinite.size:
        i = int(nonfinite[0])
        raise _RecError(
            f"{what}: value {vals[i]!r} at time {rec_t[recs[i]]:.6f} is not finite",
            frame_no,
            int(recs[i]),
        )
    t_write = rec_t[recs]
    t0 = float(t_write[0])
    k_float = (t_write - t0) / interval
    if k_float[-1] >= MAX_SAMPLES:
        raise IngestError(
            f"{what}: value at time {t_write[-1]:.6f} lies more than {MAX_SAMPLES} samples "
            "after the signal's first sample",
            422,
        )
    k = np.rint(k_float).astype(np.int64)
    off = np.flatnonzero(np.abs(k_float - k) > 0.25)
    if off.size:
        i = int(off[0])
        raise _RecError(
            f"{what}: value at time {t_write[i]:.6f} is off its {interval:g} s sampling grid "
            f"(first sample at {t0:.6f})",
            frame_no,
            int(recs[i]),
        )
    dup = np.flatnonzero(np.diff(k) <= 0)
    if dup.size:
        i = int(dup[0]) + 1
        raise _RecError(
            f"{what}: two values for the sample at time {t0 + k[i] * interval:.6f}",
            frame_no,
            int(recs[i]),
        )
    count_text = attrs.get("datapointCount")
    if count_text:
        try:
            n = int(count_text)
        except ValueError:
            raise IngestError(
                f"{what}: datapointCount {count_text!r} is not an integer", 422
            ) from None
        if n <= int(k[-1]):
            raise IngestError(
                f"{what}: value at time {t_write[-1]:.6f} lies beyond its "
                f"datapointCount={n} samples of {interval:g} s",
                422,
            )
        # The frame's duration bounds the count (1 % and 2 samples of slack), which also
        # keeps a forged count from allocating arbitrary memory.
        fits = math.floor((t_end - t0) / interval + 0.25) + 1
        if n > MAX_SAMPLES or (bounded and n > fits * 1.01 + 2):
            raise IngestError(
                f"{what}: datapointCount={n} does not fit the frame, which ends at "
                f"{t_end:.6f} s ({fits} samples of {interval:g} s)",
                422,
            )
    else:
        n = min(max(int(k[-1]), math.floor((t_end - t0) / interval + 0.25)) + 1, MAX_SAMPLES)
    # Forward fill: sample j takes the last value written at or before it.
    pick = np.full(n, -1, dtype=np.int64)
    pick[k] = np.arange(k.size, dtype=np.int64)
    np.maximum.accumulate(pick, out=pick)
    variable, axis = split_name(attrs["name"])
    info = variable_info(attrs["name"], attrs.get("unitsType", ""), rotary=axis in rotary)
    value = vals[pick] * info.rule.scale if info.rule.scale != 1.0 else vals[pick].copy()
    axis_name = None if axis is None else axis_names.get(axis, f"AX{axis}")
    return TraceSignal(
        id=attrs["id"],
        name=attrs["name"],
        variable=variable,
        axis=axis,
        axis_name=axis_name,
        description=attrs.get("description", ""),
        kind=info.kind,
        unit=info.rule.unit,
        interval=interval,
        time=t0 + interval * np.arange(n, dtype=np.float64),
        value=value,
        file_unit=info.rule.file_unit,
        data_type=attrs.get("dataType", ""),
        frame=frame_no,
    )
