"""Parsed-trace data types shared by the trace readers (SINUMERIK XML, generic CSV).

A :class:`Trace` is what one uploaded trace file holds: file metadata and a list of
:class:`TraceSignal`. Every signal carries its own time base (its own sampling
interval), because one SINUMERIK frame mixes servo-rate (2 ms) and IPO-rate (4 ms)
signals. Times are in s from the start of the recording, values in SI units
(m, rad, m/s, rad/s, A, N*m) except load, which stays in % as the drive reports it.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class SignalKind(enum.StrEnum):
    """What a traced signal measures, independent of the controller's variable name."""

    POSITION_SETPOINT = "position_setpoint"
    POSITION_ACTUAL_1 = "position_actual_1"
    """Actual position, measuring system 1 (motor encoder)."""
    POSITION_ACTUAL_2 = "position_actual_2"
    """Actual position, measuring system 2 (direct, e.g. linear scale)."""
    FOLLOWING_ERROR = "following_error"
    CONTROL_DEVIATION = "control_deviation"
    CONTOUR_DEVIATION = "contour_deviation"
    VELOCITY_SETPOINT = "velocity_setpoint"
    VELOCITY_ACTUAL = "velocity_actual"
    MOTOR_SPEED = "motor_speed"
    """Motor-side actual speed (rpm in the file, rad/s here)."""
    IQ = "iq"
    """Torque-producing current, actual value, A."""
    TORQUE_SETPOINT = "torque_setpoint"
    LOAD = "load"
    """Drive utilisation, % (torque setpoint / torque limit)."""
    UNKNOWN = "unknown"


@dataclass(frozen=True, eq=False)
class TraceSignal:
    """One recorded signal on its own uniform time base.

    Attributes
    ----------
    id
        The signal's id in its file (SINUMERIK ``f1``..``fN``, CSV: the column name).
    name
        Full variable name as written, e.g. ``/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 2]``.
    variable
        The variable without path and index, e.g. ``nckServoDataActPos1stEnc64``.
    axis
        Axis number N from ``[u1, N]``, or None when the variable has no axis index.
    axis_name
        Axis name (from the caller's mapping, else ``AX<N>``), or None.
    description
        Description text written by the controller (may be empty).
    kind
        What the signal measures (:class:`SignalKind`).
    unit
        SI unit of :attr:`value`: ``m``, ``rad``, ``m/s``, ``rad/s``, ``A``, ``N*m``, ``%``,
        ``s`` or ``""`` (dimensionless / unknown quantity).
    interval
        Sampling interval, s.
    time
        Sample times, s, float64, shape (n,).
    value
        Sample values in :attr:`unit`, float64, shape (n,).
    file_unit
        Unit the values had in the file (``mm``, ``mm/min``, ``rpm`` ...), ``""`` if none.
    data_type
        Controller data type as written (``double``, ``float``, ``uword``...), ``""`` if none.
    frame
        Index of the data frame the signal came from (0 for single-frame files).
    """

    id: str
    name: str
    variable: str
    axis: int | None
    axis_name: str | None
    description: str
    kind: SignalKind
    unit: str
    interval: float
    time: FloatArray
    value: FloatArray
    file_unit: str = ""
    data_type: str = ""
    frame: int = 0

    def __post_init__(self) -> None:
        if self.time.shape != self.value.shape or self.time.ndim != 1:
            raise ValueError(
                f"signal {self.id}: time {self.time.shape} and value {self.value.shape} "
                "must be 1-D arrays of equal length"
            )
        if not self.interval > 0.0:
            raise ValueError(f"signal {self.id}: interval must be > 0 s, got {self.interval}")

    def __len__(self) -> int:
        return int(self.time.shape[0])


@dataclass(frozen=True)
class TraceFrame:
    """Header of one recorded data frame.

    Attributes
    ----------
    start_time
        Wall-clock time of the frame's first sample (timezone-aware when the file says so).
    stop_inc
        Time of the last sample relative to the start, s, as the controller wrote it.
    drop_outs
        Number of samples the controller reported as lost.
    """

    start_time: datetime | None
    stop_inc: float | None
    drop_outs: int = 0


@dataclass(frozen=True, eq=False)
class Trace:
    """One trace file: metadata plus its signals.

    Attributes
    ----------
    format
        ``"sinumerik"`` or ``"csv"``.
    signals
        The signals in file order.
    version
        Schema version the file declares (SINUMERIK ``traceSession`` version), or None.
    frames
        Frame headers; ``TraceSignal.frame`` indexes this tuple.
    sample_rates
        Controller cycle times from the file, s (e.g. ``servoSampleRate``: 0.002).
    metadata
        Other header key/values kept as text (CSV header lines, domains...).
    """

    format: str
    signals: tuple[TraceSignal, ...]
    version: str | None = None
    frames: tuple[TraceFrame, ...] = ()
    sample_rates: dict[str, float] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def start_time(self) -> datetime | None:
        """Wall-clock start of the first frame, or None."""
        return self.frames[0].start_time if self.frames else None

    @property
    def axes(self) -> list[int]:
        """Axis numbers present, sorted."""
        return sorted({s.axis for s in self.signals if s.axis is not None})

    def __iter__(self) -> Iterator[TraceSignal]:
        return iter(self.signals)

    def __len__(self) -> int:
        return len(self.signals)

    def by_id(self, signal_id: str) -> TraceSignal:
        """The signal with this id; KeyError if there is none."""
        for s in self.signals:
            if s.id == signal_id:
                return s
        raise KeyError(signal_id)

    def select(
        self, kind: SignalKind | str | None = None, axis: int | None = None
    ) -> list[TraceSignal]:
        """Signals of a kind and/or axis, in file order."""
        want = SignalKind(kind) if kind is not None else None
        return [
            s
            for s in self.signals
            if (want is None or s.kind is want) and (axis is None or s.axis == axis)
        ]

    def find(self, kind: SignalKind | str, axis: int | None = None) -> TraceSignal | None:
        """The first signal of a kind (and axis), or None."""
        found = self.select(kind, axis)
        return found[0] if found else None


def file_axes(trace: Trace) -> list[str]:
    """The axis names of a trace's signals, in file order (first appearance), each once.

    For a CSV export of several axes (``X1_ActualPosition``, ``Y1_ActualPosition`` ...) these
    are the file's own names (``["X1", "Y1"]``), to be mapped to the machine's axes.
    """
    return list(dict.fromkeys(s.axis_name for s in trace.signals if s.axis_name is not None))
