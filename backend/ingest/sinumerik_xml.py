"""SINUMERIK trace session XML: stream the file into per-frame signal writes.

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

expat (:mod:`xml.parsers.expat`) reads every byte in chunks of :data:`CHUNK_BYTES`, so
memory holds one chunk and the compact per-signal arrays, never the document. Its
callbacks read the setup, the frame headers and the signal declarations. Once a frame's
rec rows run on past a chunk, the callbacks are switched off and the rows that follow are
read from the same bytes by the jitted :func:`~backend.ingest._sinumerik_recs.scan_recs`
(about a third of the callbacks' cost); at the first thing it does not read (the frame's
end, a comment, a row it doubts) the callbacks take over again from that byte, so every
row is read once and odd rows get the full checks and messages of :func:`_rec`.
"""

from __future__ import annotations

import io
import xml.parsers.expat as expat
from typing import IO

import numpy as np

from backend.ingest import _sinumerik_recs as recs
from backend.ingest.errors import IngestError
from backend.ingest.sinumerik_signals import (
    FrameData,
    RecError,
    add_signal,
    describe,
    rec_text,
)

CHUNK_BYTES = 64 * 1024
"""Bytes handed to expat (and the row scanner) at a time."""

FAST_ROWS = True
"""Read rec rows with the jitted scanner (False: expat's callbacks read every row)."""


class Prefixed(io.RawIOBase):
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


def read_frames(reader: Prefixed) -> tuple[list[FrameData], dict[str, float]]:
    """The frames and the sample-rate settings of a trace session (422 on bad XML)."""
    scan = _Scan()
    try:
        scan.run(reader)
    except expat.ExpatError as exc:
        line, col = exc.lineno, exc.offset
        reason = str(exc).split(":")[0]
        if reader.eof and line >= reader.lines:
            reason = f"the file ends before the XML is complete, truncated? ({reason})"
        raise IngestError(
            f"XML not well-formed at line {line}, column {col}: {reason}", 422
        ) from None
    except LookupError as exc:  # an XML declaration naming an encoding Python lacks
        raise IngestError(f"XML declaration names an unknown encoding ({exc})", 422) from None
    if scan.frame is not None:  # expat reports truncation before we get here
        raise IngestError("dataFrame not closed", 422)
    return scan.frames, scan.sample_rates


def _tag(name: str) -> str:
    """ElementTree's spelling of a namespaced name (``{uri}tag``)."""
    return "{" + name if "}" in name else name


class _Scan:
    """expat's callbacks and the switch between them and the row scanner."""

    def __init__(self) -> None:
        # "}" separates namespace and name, as in ElementTree: a namespaced "rec" is not one.
        self.parser = expat.ParserCreate(namespace_separator="}")
        self.frames: list[FrameData] = []
        self.sample_rates: dict[str, float] = {}
        self.frame: FrameData | None = None
        self.depth = 0  # open elements, rec rows of a frame not counted
        self.block = ""  # the root's child being read, outside frames
        self.rates: list[dict[str, str]] = []  # open sampleRateSettings' attributes
        self.last_rec = -1  # byte offset of the row just read, while nothing else followed
        self._callbacks(True)

    def _callbacks(self, on: bool) -> None:
        self.parser.StartElementHandler = self._start if on else None
        self.parser.EndElementHandler = self._end if on else None

    def _start(self, name: str, attrs: dict[str, str]) -> None:
        frame = self.frame
        if frame is not None:
            if name == "rec":
                _rec(len(self.frames), frame, attrs)
                self.last_rec = self.parser.CurrentByteIndex
                return
            self.last_rec = -1
            self.depth += 1
            if name == "dataFrame" and self.block == "traceData":
                self.frame = FrameData()
            elif name == "dataSignal":
                add_signal(len(self.frames), frame, attrs)
            elif name == "frameHeader":
                frame.header = attrs
            return
        self.depth += 1
        if self.depth == 1:
            if name != "traceSession":
                raise IngestError(f"XML root element is <{_tag(name)}>, not <traceSession>", 415)
        elif name == "dataFrame" and self.block == "traceData":
            self.frame = FrameData()
        elif self.depth == 2:
            self.block = name
        if name == "sampleRateSettings":
            self.rates.append(attrs)

    def _end(self, name: str) -> None:
        frame = self.frame
        if frame is not None:
            if name == "rec":
                return
            self.last_rec = -1
            self.depth -= 1
            if name == "dataFrame":
                self.frames.append(frame)
                self.frame = None
            return
        self.depth -= 1
        if name == "sampleRateSettings" and self.rates:
            attrs = self.rates.pop()
            if not self.sample_rates or self.block.endswith("_V20"):
                self.sample_rates.clear()
                for key, text in attrs.items():
                    try:
                        self.sample_rates[key] = float(text)
                    except ValueError:
                        continue
        if self.depth == 1:
            self.block = ""

    def run(self, reader: Prefixed) -> None:
        """Feed the whole stream to expat, rec rows to the scanner where it can."""
        parse = self.parser.Parse
        base = 0  # offset of ``chunk`` in the stream
        prev, prev_base = b"", 0
        rows: _Rows | None = None  # the scanner's state while it reads the rows
        while chunk := reader.read(CHUNK_BYTES):
            if rows is None:
                parse(chunk, False)
            else:
                stop = rows.scan(chunk)
                if stop is None:
                    parse(chunk, False)  # the scanner read these rows; callbacks off
                else:
                    cut = max(0, stop - base)
                    if cut:
                        parse(chunk[:cut], False)
                    self._callbacks(True)
                    rows = None
                    self.last_rec = -1
                    parse(chunk[cut:], False)
            if rows is None and FAST_ROWS and self.frame is not None and self.last_rec >= 0:
                rows = self._rows_from(self.last_rec, chunk, base, prev, prev_base)
            prev, prev_base = chunk, base
            base += len(chunk)
        parse(b"", True)

    def _rows_from(
        self, at: int, chunk: bytes, base: int, prev: bytes, prev_base: int
    ) -> _Rows | None:
        """Hand the rows from the one at byte ``at`` (already read) on to the scanner."""
        assert self.frame is not None
        if at >= base:
            pending = chunk[at - base :]
        elif at >= prev_base:
            pending = prev[at - prev_base :] + chunk
        else:  # a row longer than a chunk: the callbacks go on
            return None
        self._callbacks(False)
        return _Rows(self.frame, len(self.frames), pending, at)


class _Rows:
    """The scanner's side: rows of one frame from a byte offset on."""

    def __init__(self, frame: FrameData, frame_no: int, pending: bytes, at: int) -> None:
        self.frame = frame
        self.frame_no = frame_no
        self.pending = pending  # bytes from ``at`` not yet read (a row cut by the chunk)
        self.at = at
        self.skip_first = True  # the row at ``at`` was read by the callbacks
        self.ids = list(frame.signals)
        names = [b"time"] + [sid.encode("utf-8") for sid in self.ids]
        self.keys = np.frombuffer(b"".join(names), dtype=np.uint8)
        self.key_off = np.cumsum([0] + [len(n) for n in names], dtype=np.int64)
        self.out_rec = self.out_key = self.out_slow = np.empty(0, np.int32)
        self.out_val = np.empty(0, np.float64)

    def scan(self, chunk: bytes) -> int | None:
        """Read the rows in ``pending + chunk``; the stream offset where the scanner
        stopped, or None if it read all there is (a cut row stays pending)."""
        data = self.pending + chunk
        buf = np.frombuffer(data, dtype=np.uint8)
        cap = buf.size // 4 + 1
        if self.out_val.size < cap:  # kept between calls: one chunk's worth, ~0.5 MB
            self.out_rec = np.empty(cap, np.int32)
            self.out_key = np.empty(cap, np.int32)
            self.out_val = np.empty(cap, np.float64)
            self.out_slow = np.empty(3 * cap, np.int32)
        out_rec, out_key = self.out_rec, self.out_key
        out_val, out_slow = self.out_val, self.out_slow
        status, consumed, n_rec, n_val, n_slow, skipped = recs.scan_recs(
            buf,
            self.keys,
            self.key_off,
            self.skip_first,
            out_rec,
            out_key,
            out_val,
            out_slow,
            recs.POW10,
        )
        if skipped:
            self.skip_first = False
        for j in range(n_slow):  # numbers outside the exact fast path: float() itself
            i, s, e = out_slow[3 * j : 3 * j + 3]
            out_val[i] = float(data[s:e])
        if n_rec:
            self._store(out_rec[:n_val], out_key[:n_val], out_val[:n_val], n_rec)
        if status == recs.NEED_MORE:
            self.pending = data[consumed:]
            self.at += consumed
            return None
        return self.at + consumed

    def _store(self, row: np.ndarray, key: np.ndarray, val: np.ndarray, n_rec: int) -> None:
        frame = self.frame
        first = len(frame.rec_times)
        is_time = key == 0
        frame.rec_times.frombytes(val[is_time].tobytes())
        assert len(frame.rec_times) == first + n_rec  # one time per row (scanner checks)
        order = np.argsort(key, kind="stable")
        bounds = np.searchsorted(key[order], np.arange(1, len(self.ids) + 2))
        for k, sid in enumerate(self.ids):
            part = order[bounds[k] : bounds[k + 1]]
            if part.size:
                sig = frame.signals[sid]
                sig.recs.frombytes((row[part] + first).astype(np.intc).tobytes())
                sig.vals.frombytes(val[part].tobytes())


def _rec(frame_no: int, frame: FrameData, attrs: dict[str, str]) -> None:
    """Read one rec row given by expat."""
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
        _rec_error(frame_no, rec_no, frame, attrs)


def _rec_error(frame_no: int, rec_no: int, frame: FrameData, attrs: dict[str, str]) -> None:
    """Find what is wrong with a rec row that failed the fast path and raise 422."""
    time = attrs.get("time")
    where = rec_text(frame_no, rec_no, time)
    if time is None:
        raise RecError(f"{where}: no time attribute", frame_no, rec_no)
    try:
        float(time)
    except ValueError:
        raise RecError(f"{where}: time {time!r} is not a number", frame_no, rec_no) from None
    for key, text in attrs.items():
        if key == "time":
            continue
        sig = frame.signals.get(key)
        if sig is None:
            declared = ", ".join(frame.signals) or "none"
            raise RecError(
                f"{where}: attribute {_tag(key)}={text!r} names no declared dataSignal "
                f"(declared: {declared})",
                frame_no,
                rec_no,
            )
        try:
            float(text)
        except ValueError:
            raise RecError(
                f"{where}: {describe(sig)} value {text!r} is not a number", frame_no, rec_no
            ) from None
    raise IngestError(f"{where}: invalid rec", 422)  # pragma: no cover - defensive


recs.warm_up()  # compile (or load the cache of) the row scanner at import, not per upload
