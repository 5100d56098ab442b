"""SINUMERIK trace signals: rebuild each dataSignal's samples from the values written.

A value is written only when it changes and a row with no change is left out, so each
signal is rebuilt on its own uniform grid ``t0 + k * interval`` (k < datapointCount) by
forward-filling the values written. :mod:`backend.ingest.sinumerik_xml` collects, per
frame, the rec times and each signal's (rec number, value) writes into a
:class:`FrameData`; :func:`build_signals` checks them and turns them into SI
:class:`~backend.ingest.trace.TraceSignal` objects.
"""

from __future__ import annotations

import array
import math
from datetime import datetime

import numpy as np

from backend.ingest.errors import IngestError
from backend.ingest.sinumerik_variables import split_name, variable_info
from backend.ingest.trace import TraceFrame, TraceSignal

MIN_INTERVAL = 1e-6
"""Shortest sampling interval accepted, s (drive current-control cycles are tens of us)."""
MAX_INTERVAL = 3600.0
"""Longest sampling interval accepted, s."""
MAX_SAMPLES = 20_000_000
"""Most samples one signal may have (11 h at 2 ms; 160 MB per float64 array)."""


class RecError(IngestError):
    """An error at one rec row; the parser adds the row's line number."""

    def __init__(self, message: str, frame_no: int, rec_no: int) -> None:
        super().__init__(message, 422)
        self.frame_no = frame_no
        self.rec_no = rec_no


class SignalWrites:
    """Accumulates one dataSignal's writes: rec numbers and values."""

    __slots__ = ("attrs", "recs", "vals")

    def __init__(self, attrs: dict[str, str]) -> None:
        self.attrs = attrs
        self.recs = array.array("i")
        self.vals = array.array("d")


class FrameData:
    """One dataFrame as read: header attributes, declared signals, rec times."""

    def __init__(self) -> None:
        self.header: dict[str, str] = {}
        self.signals: dict[str, SignalWrites] = {}
        self.rec_times = array.array("d")


def describe(sig: SignalWrites) -> str:
    return f"signal {sig.attrs.get('id', '?')} ({sig.attrs.get('name', '?')})"


def rec_text(frame_no: int, rec_no: int, time: str | None) -> str:
    at = f" (time={time})" if time is not None else ""
    return f"dataFrame {frame_no + 1}, rec #{rec_no + 1}{at}"


def add_signal(frame_no: int, frame: FrameData, attrs: dict[str, str]) -> None:
    """Declare a dataSignal of the frame (422 for a missing or clashing id or name)."""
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
    frame.signals[sid] = SignalWrites(attrs)


def frame_header(frame_no: int, frame: FrameData) -> TraceFrame:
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


def build_signals(
    frame_no: int,
    frame: FrameData,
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
        raise RecError(f"{rec_text(frame_no, i, repr(rec_t[i]))}: time is not finite", frame_no, i)
    back = np.flatnonzero(np.diff(rec_t) < 0.0)
    if back.size:
        i = int(back[0]) + 1
        raise RecError(
            f"{rec_text(frame_no, i, f'{rec_t[i]:.6f}')}: time goes backwards "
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
    sig: SignalWrites,
    rec_t: np.ndarray,
    t_end: float,
    bounded: bool,
    rotary: frozenset[int],
    axis_names: dict[int, str],
) -> TraceSignal:
    attrs = sig.attrs
    what = f"dataFrame {frame_no + 1}, {describe(sig)}"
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
        raise RecError(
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
        raise RecError(
            f"{what}: value at time {t_write[i]:.6f} is off its {interval:g} s sampling grid "
            f"(first sample at {t0:.6f})",
            frame_no,
            int(recs[i]),
        )
    dup = np.flatnonzero(np.diff(k) <= 0)
    if dup.size:
        i = int(dup[0]) + 1
        raise RecError(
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
