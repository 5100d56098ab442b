"""SINUMERIK traces made by the drive model itself, for demo data and tests.

A trapezoidal move out and back is replayed by the sim_core model of an axis (or of the
coupled gantry pair), with chosen parameter changes (e.g. friction raised to stand for
wear); the model's load and motor positions, following error and i_q get measurement
noise and the encoder's quantisation, and are written in the SINUMERIK Operate trace
format at the 2 ms servo cycle: what an 840D sl would record, with known truth behind it.
Rotary axes are written as the control writes them: positions in degrees.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from datetime import datetime

import numpy as np

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from backend.ingest.trace import TraceSignal
from sim_core import machines, with_overrides
from sim_core.machines import Axis
from sim_core.residuals import replay
from sim_core.results import SimulationResult

T_SERVO = 0.002  # s, SINUMERIK servo cycle (sample file, sampleRateSettings)
SCALE_RESOLUTION = 50e-9  # m, chosen: LC 183 with 20 um grating, interpolated to 50 nm
NOISE_X = 0.1e-6  # m rms, chosen: a quiet direct scale
# rad: the FHA's 22-bit motor encoder seen through the ratio 50 (demo DRIVES of B and C)
ANGLE_RESOLUTION = 2 * math.pi / 2**22 / 50
NOISE_ANGLE = 0.2e-6  # rad rms, chosen: a few encoder counts at the output
NOISE_I = 0.05  # A rms, chosen: current measurement noise of a 9 A motor module
IQ_PEAK_TO_RMS = 1.0 / math.sqrt(2.0)  # the drive traces rms current; the model's i_q is peak
# The controller's axis numbers of the GEISS ([u1, N] in the trace), in machine-data order.
AXIS_NUMBERS = {name: i + 1 for i, name in enumerate(machines.GEISS_AXES)}


def trapezoid(
    t: np.ndarray, x0: float, distance: float, v: float, a: float, t_start: float
) -> np.ndarray:
    """Positions of a move of ``distance`` (m) starting at ``t_start`` with trapezoidal
    velocity (cruise ``v`` m/s, acceleration ``a`` m/s^2)."""
    t_a = v / a
    if a * t_a**2 > abs(distance):  # never reaches v: triangular
        t_a = math.sqrt(abs(distance) / a)
        v = a * t_a
    t_c = abs(distance) / v - t_a
    tc = np.clip(t - t_start, 0.0, 2 * t_a + t_c)
    s = (
        0.5 * a * np.minimum(tc, t_a) ** 2
        + v * np.clip(tc - t_a, 0.0, t_c)
        + v * np.clip(tc - t_a - t_c, 0.0, t_a)
        - 0.5 * a * np.clip(tc - t_a - t_c, 0.0, t_a) ** 2
    )
    return x0 + math.copysign(1.0, distance) * s


def out_and_back(
    duration_s: float,
    *,
    x0: float,
    distance: float,
    feed_mm_min: float | None = None,
    accel: float = 1.0,
    speed: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A move out at 10 % of the duration and back at 55 %, on the servo grid; cruise at
    ``speed`` (m/s | rad/s) or ``feed_mm_min``."""
    t = np.arange(0.0, duration_s, T_SERVO)
    if speed is None:
        if feed_mm_min is None:
            raise ValueError("out_and_back needs speed or feed_mm_min")
        speed = feed_mm_min / 60e3
    out = trapezoid(t, 0.0, distance, speed, accel, 0.1 * duration_s)
    back = trapezoid(t, 0.0, -distance, speed, accel, 0.55 * duration_s)
    return t, x0 + out + back


def _signals(
    axis: Axis,
    number: int,
    t: np.ndarray,
    x_ref: np.ndarray,
    result: SimulationResult,
    rng: np.random.Generator,
    side: str | None = None,
) -> list[TraceSignal]:
    """What the control records of one axis: set, scale and motor positions, following
    error and i_q (rms), with noise and quantisation; degrees for a rotary axis."""
    rotary = axis.kind == "rotary"
    noise, q = (NOISE_ANGLE, ANGLE_RESOLUTION) if rotary else (NOISE_X, SCALE_RESOLUTION)

    def model(name: str) -> np.ndarray:
        y = result.signal(name, side) if side else result.signal(name)
        return np.interp(t, result.t, y)

    x_L = np.round((model("x_L") + rng.normal(0.0, noise, t.size)) / q) * q
    x_M = model("x_M") + rng.normal(0.0, noise, t.size)
    i_q = IQ_PEAK_TO_RMS * model("i_q") + rng.normal(0.0, NOISE_I, t.size)
    name = f"/Nck/!SD/nckServoData{{}} [u1, {number}]"
    rows = [
        ("CmdPos2ndEnc64", x_ref, "Position setpoint (64 bit)"),
        ("ActPos2ndEnc64", x_L, "Position actual value meas.system 2 (64 bit)"),
        ("ActPos1stEnc64", x_M, "Position actual value meas.system 1 (64 bit)"),
        ("CtrlDev64", x_ref - x_L, "Control deviation (64 bit)"),
        ("ActCurr32", i_q, "Torque-prod. Current act. Val. i(q) (32 bit)"),
    ]
    return [
        sinumerik_signal(
            name.format(var),
            value,
            T_SERVO,
            axis_name=axis.name,
            description=text,
            rotary=rotary and var != "ActCurr32",
        )
        for var, value, text in rows
    ]


def _xml(signals: list[TraceSignal], start_time: datetime | None) -> bytes:
    out = io.BytesIO()
    write_sinumerik(out, signals, start_time=start_time, decimals=7)
    return out.getvalue()


def simulated_trace_xml(
    axis_name: str = "Y1",
    *,
    overrides: Mapping[str, float] | None = None,
    duration_s: float = 8.0,
    distance: float = 0.3,
    feed_mm_min: float = 10000.0,
    seed: int = 0,
    start_time: datetime | None = None,
    axis_number: int = 2,
    speed: float | None = None,
) -> bytes:
    """The trace of one axis as XML bytes; ``overrides`` change the model (flat sim_core
    names). ``distance`` in m (rad for a rotary axis), cruise at ``speed`` (m/s | rad/s)
    or ``feed_mm_min``."""
    axis = with_overrides(machines.GEISS_AXES[axis_name], dict(overrides or {}))
    x0 = axis.x_min + 0.1
    t, x_ref = out_and_back(
        duration_s, x0=x0, distance=distance, feed_mm_min=feed_mm_min, speed=speed
    )
    result = replay(axis, t, x_ref)
    rng = np.random.default_rng(seed)
    return _xml(_signals(axis, axis_number, t, x_ref, result, rng), start_time)


def gantry_trace_xml(
    *,
    overrides: Mapping[str, Mapping[str, float]] | None = None,
    duration_s: float = 8.0,
    distance: float = 0.3,
    feed_mm_min: float = 10000.0,
    seed: int = 0,
    start_time: datetime | None = None,
) -> bytes:
    """One trace of both gantry sides (Y1 on axis 2, Y2 on axis 3), replayed through the
    coupled gantry model (:data:`sim_core.machines.GEISS_GANTRY`): the master's set
    position drives both, the beam couples the carriages. ``overrides`` per side name."""
    master, slave = machines.GANTRY_AXES
    sides = [
        with_overrides(machines.GEISS_AXES[n], dict((overrides or {}).get(n, {})))
        for n in (master, slave)
    ]
    t, x_ref = out_and_back(
        duration_s, x0=sides[0].x_min + 0.1, distance=distance, feed_mm_min=feed_mm_min
    )
    result = replay(sides, t, x_ref, gantry=machines.GEISS_GANTRY)
    rng = np.random.default_rng(seed)
    signals = []
    for axis in sides:
        signals += _signals(axis, AXIS_NUMBERS[axis.name], t, x_ref, result, rng, axis.name)
    return _xml(signals, start_time)
