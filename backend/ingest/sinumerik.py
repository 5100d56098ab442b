"""SINUMERIK Operate "Trace" session XML (840D sl): the parser's entry point.

:func:`parse_sinumerik` checks the head of the file (:func:`is_sinumerik_trace`, schema
version), streams the XML (:mod:`backend.ingest.sinumerik_xml`: expat, with a jitted
reader for the rec rows) and rebuilds each signal on its own time grid in SI units
(:mod:`backend.ingest.sinumerik_signals`). What each NC variable is and its units are in
:mod:`backend.ingest.sinumerik_variables`, re-exported here.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Collection, Mapping
from typing import IO, BinaryIO

from backend.ingest.errors import IngestError
from backend.ingest.sinumerik_signals import (
    MAX_INTERVAL,
    MAX_SAMPLES,
    MIN_INTERVAL,
    RecError,
    build_signals,
    frame_header,
)
from backend.ingest.sinumerik_variables import (
    UNITS_TYPES,
    VARIABLES,
    Quantity,
    UnitRule,
    VariableInfo,
    base_variable,
    split_name,
    variable_info,
)
from backend.ingest.sinumerik_xml import Prefixed, read_frames
from backend.ingest.trace import Trace, TraceFrame, TraceSignal

__all__ = [
    "FORMAT",
    "HEAD_BYTES",
    "KNOWN_VERSIONS",
    "MAX_INTERVAL",
    "MAX_SAMPLES",
    "MIN_INTERVAL",
    "UNITS_TYPES",
    "VARIABLES",
    "Quantity",
    "UnitRule",
    "VariableInfo",
    "base_variable",
    "is_sinumerik_trace",
    "parse_sinumerik",
    "split_name",
    "variable_info",
]

FORMAT = "sinumerik"

KNOWN_VERSIONS = re.compile(r"01\.00\.\d{2}\.\d{2}")
"""Schema versions accepted: 01.00.xx.xx (the sample is 01.00.03.02)."""

HEAD_BYTES = 64 * 1024
"""How much of the file :func:`is_sinumerik_trace` and the version check look at."""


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
    reader = Prefixed(head, stream)
    try:
        return _parse_frames(reader, version, rotary_axes, axis_names)
    except RecError as exc:
        line = None if start is None else _locate_rec(stream, start, exc.frame_no, exc.rec_no)
        raise IngestError(f"line {line}, {exc.message}" if line else exc.message, 422) from None


def _parse_frames(
    reader: Prefixed,
    version: str,
    rotary_axes: Collection[int],
    axis_names: Mapping[int, str] | None,
) -> Trace:
    frames, sample_rates = read_frames(reader)
    if not frames:
        raise IngestError("no <traceData>/<dataFrame> element: the trace holds no data", 422)
    rotary = frozenset(rotary_axes)
    names = dict(axis_names or {})
    signals: list[TraceSignal] = []
    headers: list[TraceFrame] = []
    for no, frame in enumerate(frames):
        headers.append(frame_header(no, frame))
        signals.extend(build_signals(no, frame, headers[-1], rotary, names))
    return Trace(
        format=FORMAT,
        signals=tuple(signals),
        version=version,
        frames=tuple(headers),
        sample_rates=sample_rates,
        metadata={},
    )
