"""SINUMERIK traces made by the drive model itself, for demo data and tests.

A trapezoidal move out and back is replayed by the sim_core model of an axis, with chosen
parameter changes (e.g. friction raised to stand for wear); the model's load and motor
positions, following error and i_q get measurement noise and the linear scale's
quantisation, and are written in the SINUMERIK Operate trace format at the 2 ms servo
cycle: what an 840D sl would record, with known truth behind it.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from datetime import datetime

import numpy as np

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from sim_core import machines, with_overrides
from sim_core.residuals import replay

T_SERVO = 0.002  # s, SINUMERIK servo cycle (sample file, sampleRateSettings)
SCALE_RESOLUTION = 50e-9  # m, chosen: LC 183 with 20 um grating, interpolated to 50 nm
NOISE_X = 0.1e-6  # m rms, chosen: a quiet direct scale
NOISE_I = 0.05  # A rms, chosen: current measurement noise of a 9 A motor module
IQ_PEAK_TO_RMS = 1.0 / math.sqrt(2.0)  # the drive traces rms current; the model's i_q is peak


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
    duration_s: float, *, x0: float, distance: float, feed_mm_min: float, accel: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """A move out at 10 % of the duration and back at 55 %, on the servo grid."""
    t = np.arange(0.0, duration_s, T_SERVO)
    v = feed_mm_min / 60e3
    out = trapezoid(t, 0.0, distance, v, accel, 0.1 * duration_s)
    back = trapezoid(t, 0.0, -distance, v, accel, 0.55 * duration_s)
    return t, x0 + out + back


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
) -> bytes:
    """The trace as XML bytes; ``overrides`` change the model (flat sim_core names)."""
    axis = with_overrides(machines.GEISS_AXES[axis_name], dict(overrides or {}))
    x0 = axis.x_min + 0.1
    t, x_ref = out_and_back(duration_s, x0=x0, distance=distance, feed_mm_min=feed_mm_min)
    result = replay(axis, t, x_ref)
    rng = np.random.default_rng(seed)

    def measured(name: str, noise: float, q: float | None = None) -> np.ndarray:
        y = np.interp(t, result.t, result.signal(name)) + rng.normal(0.0, noise, t.size)
        return np.round(y / q) * q if q else y

    x_L = measured("x_L", NOISE_X, SCALE_RESOLUTION)
    x_M = measured("x_M", NOISE_X)
    name = f"/Nck/!SD/nckServoData{{}} [u1, {axis_number}]"
    signals = [
        sinumerik_signal(
            name.format("CmdPos2ndEnc64"),
            x_ref,
            T_SERVO,
            axis_name=axis_name,
            description="Position setpoint (64 bit)",
        ),
        sinumerik_signal(
            name.format("ActPos2ndEnc64"),
            x_L,
            T_SERVO,
            axis_name=axis_name,
            description="Position actual value meas.system 2 (64 bit)",
        ),
        sinumerik_signal(
            name.format("ActPos1stEnc64"),
            x_M,
            T_SERVO,
            axis_name=axis_name,
            description="Position actual value meas.system 1 (64 bit)",
        ),
        sinumerik_signal(
            name.format("CtrlDev64"),
            x_ref - x_L,
            T_SERVO,
            axis_name=axis_name,
            description="Control deviation (64 bit)",
        ),
        sinumerik_signal(
            name.format("ActCurr32"),
            IQ_PEAK_TO_RMS * measured("i_q", 0.0) + rng.normal(0.0, NOISE_I, t.size),
            T_SERVO,
            axis_name=axis_name,
            description="Torque-prod. Current act. Val. i(q) (32 bit)",
        ),
    ]
    out = io.BytesIO()
    write_sinumerik(out, signals, start_time=start_time, decimals=7)
    return out.getvalue()
