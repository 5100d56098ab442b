"""Axis motion for the 3D view: traces or simulations mapped to one time base (pure numpy).

An :class:`Animation` holds, for a time grid ``t`` (s, from 0), the position of each axis it
moves (m or rad, machine coordinates); axes it does not mention stay at their home pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from backend.ingest.trace import SignalKind, TraceSignal
from backend.viewer.geometry import AXES, LINEAR_AXES

FloatArray = npt.NDArray[np.float64]

# Which recorded signal shows where an axis really is: the direct scale first (measuring
# system 2), then the motor encoder, then the demand.
POSITION_PREFERENCE = (
    SignalKind.POSITION_ACTUAL_2,
    SignalKind.POSITION_ACTUAL_1,
    SignalKind.POSITION_SETPOINT,
)
GANTRY = ("Y1", "Y2")


@dataclass(frozen=True)
class AEHit:
    """An AE hit drawn at the nut position where it happened.

    ``position`` is the machine position of the axis (m) at the hit's arrival,
    ``amplitude_db`` its peak amplitude in dB_AE re 1 uV (None if unknown).
    """

    axis: str
    position: float
    amplitude_db: float | None = None
    t_s: float | None = None

    def __post_init__(self) -> None:
        if self.axis not in LINEAR_AXES:
            raise ValueError(f"AE hit axis {self.axis!r}: only ballscrew axes {LINEAR_AXES}")
        if not math.isfinite(self.position):
            raise ValueError("AE hit position must be finite")


@dataclass(frozen=True, eq=False)
class Animation:
    """Positions of some axes over time.

    Attributes
    ----------
    label
        What is shown (upload, simulation), for the GUI and the recording list.
    t
        Times, s, ascending, starting at 0, shape (n,).
    axes
        Axis name -> positions (m for linear, rad for rotary axes), each shape (n,).
    hits
        AE hits to mark on the screws.
    """

    label: str
    t: FloatArray
    axes: Mapping[str, FloatArray]
    hits: tuple[AEHit, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.t.size < 1:
            raise ValueError("an animation needs at least one time step")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) < 0):
            raise ValueError("animation times must be finite and ascending")
        if not self.axes:
            raise ValueError("an animation must move at least one axis")
        for name, x in self.axes.items():
            if name not in AXES:
                raise ValueError(f"unknown axis {name!r}; the GEISS axes are {', '.join(AXES)}")
            if x.shape != self.t.shape:
                raise ValueError(f"axis {name}: {x.size} positions for {self.t.size} times")
            if not np.all(np.isfinite(x)):
                raise ValueError(f"axis {name}: positions must be finite")

    @property
    def duration(self) -> float:
        """Length of the animation, s."""
        return float(self.t[-1] - self.t[0])

    def at(self, t: float) -> dict[str, float]:
        """Axis positions at time ``t`` (s), linearly interpolated, held at the ends."""
        return {name: float(np.interp(t, self.t, x)) for name, x in self.axes.items()}

    def frame_times(self, fps: float, max_frames: int) -> FloatArray:
        """Frame times at ``fps``, at most ``max_frames`` of them (long runs are sped up)."""
        if fps <= 0 or max_frames < 1:
            raise ValueError("fps must be > 0 and max_frames >= 1")
        n = min(max_frames, max(1, math.floor(self.duration * fps) + 1))
        return np.linspace(self.t[0], self.t[-1], n)


def from_columns(
    label: str, t: Sequence[float], axes: Mapping[str, Sequence[float]], hits: Sequence[AEHit] = ()
) -> Animation:
    """An animation from plain columns (SI), shifted so it starts at t = 0.

    A gantry axis given alone moves both sides (Y1 and Y2 travel together).
    """
    tt = np.asarray(t, dtype=np.float64)
    if tt.ndim != 1 or tt.size < 1:
        raise ValueError("t must be a non-empty list of times")
    xs = {k: np.asarray(v, dtype=np.float64) for k, v in axes.items()}
    _fill_gantry(xs)
    return Animation(label, tt - tt[0], xs, tuple(hits))


def from_trace(
    signals: Sequence[TraceSignal], label: str, axis_hint: str | None = None
) -> Animation:
    """The motion a trace recorded: per axis its best position signal on one time grid.

    Signals without an axis name take ``axis_hint`` (the upload's axis). The grid is that
    of the finest position signal; the others are interpolated onto it.

    Raises
    ------
    ValueError
        If no position signal of a GEISS axis is in the trace.
    """
    chosen: dict[str, TraceSignal] = {}
    for kind in reversed(POSITION_PREFERENCE):  # later (better) kinds overwrite earlier ones
        for sig in signals:
            axis = sig.axis_name if sig.axis_name in AXES else axis_hint
            if sig.kind == kind and axis in AXES and sig.value.size:
                chosen[str(axis)] = sig
    if not chosen:
        raise ValueError(
            "the trace has no position signal (setpoint or actual) of a GEISS axis to animate"
        )
    base = min(chosen.values(), key=lambda s: s.interval)
    t0 = min(float(s.time[0]) for s in chosen.values())
    t1 = max(float(s.time[-1]) for s in chosen.values())
    n = round((t1 - t0) / base.interval) + 1
    grid = t0 + base.interval * np.arange(n, dtype=np.float64)
    xs = {axis: np.interp(grid, s.time, s.value) for axis, s in chosen.items()}
    _fill_gantry(xs)
    return Animation(label, grid - t0, xs)


def hits_from_arrivals(
    animation: Animation,
    axis: str,
    arrivals_s: Sequence[float],
    amplitudes_db: Sequence[float | None],
) -> tuple[AEHit, ...]:
    """Place hits (arrival times on the animation's clock, s) at the nut position then."""
    if axis not in animation.axes:
        raise ValueError(f"the animation does not move axis {axis}: cannot place its AE hits")
    x = animation.axes[axis]
    return tuple(
        AEHit(axis, float(np.interp(t, animation.t, x)), a, float(t))
        for t, a in zip(arrivals_s, amplitudes_db, strict=True)
    )


def _fill_gantry(xs: dict[str, FloatArray]) -> None:
    for a, b in (GANTRY, GANTRY[::-1]):
        if a in xs and b not in xs:
            xs[b] = xs[a].copy()
