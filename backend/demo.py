"""The demo machine and its demo data, made by our own code and labelled as such.

``axiswatch serve --demo`` installs the GEISS 5-axis gantry mill with its six axes and a
few generated uploads. Every generated upload carries ``is_demo=True``, the label
:data:`DEMO_LABEL` and a file name starting with ``DEMO-``, so no one mistakes it for
a measurement. Installing twice changes nothing (the content is deterministic and
deduplicated by SHA-256).
"""

from __future__ import annotations

import io
import logging
import math
from datetime import UTC, datetime

import numpy as np
from scipy import signal
from sqlalchemy import select

from backend.db import Database
from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from backend.models import Axis, Machine
from backend.services import uploads
from backend.settings import Settings
from sim_core.machines import GANTRY_AXES, GEISS_AXES

log = logging.getLogger(__name__)

DEMO_LABEL = "demo data"
MACHINE_NAME = "GEISS"
DEG = math.pi / 180.0
KV_SIEMENS_TO_SI = 1000.0 / 60.0  # 1 (m/min)/mm = 16.6667 1/s (thesis eq. 4-4)


_LINEAR_DRIVE = (
    "Siemens 1FK7083-5AF71 PMSM, toothed belt i=1.5, "
    "Rexroth FAR 32x32 driven-nut ballscrew, Heidenhain LC 183"
)
# What the dashboard shows as each axis's drive; the physics is in sim_core.machines.
DRIVES = {
    "X": _LINEAR_DRIVE,
    "Y1": _LINEAR_DRIVE,
    "Y2": _LINEAR_DRIVE,
    "Z": _LINEAR_DRIVE.replace("PMSM", "PMSM with brake"),
    "B": "Harmonic Drive FHA-32C-50 direct drive, ratio 50, 22-bit motor encoder",
    "C": "Harmonic Drive FHA-40C-50 direct drive, ratio 50, 22-bit motor encoder",
}


def geiss_axes() -> list[Axis]:
    """The six axes as rows, from the sim_core presets (travel: thesis sec. 4.3; B/C ranges
    chosen there, the thesis gives none)."""
    master, slave = GANTRY_AXES
    return [
        Axis(
            name=a.name,
            position=i,
            kind=a.kind,
            role=a.role,
            travel_min=a.x_min,
            travel_max=a.x_max,
            drive=DRIVES[a.name],
            master_axis=master if a.name == slave else None,
        )
        for i, a in enumerate(GEISS_AXES.values())
    ]


def install(db: Database, settings: Settings) -> None:
    """Create the GEISS machine (if absent) and store the demo uploads (if absent)."""
    with db.write() as session:
        if session.scalar(select(Machine).where(Machine.name == MACHINE_NAME)) is None:
            machine = Machine(
                name=MACHINE_NAME,
                description="GEISS 5-axis gantry milling machine (demo machine; its uploads "
                "are generated demo data, not measurements)",
                control="SINUMERIK 840D sl / SINAMICS S120",
                is_demo=True,
            )
            machine.axes = geiss_axes()
            session.add(machine)
            log.info("created demo machine %s with axes %s", MACHINE_NAME, ", ".join(GEISS_AXES))
    created = 0
    for filename, content, meta in demo_uploads():
        _, new = uploads.store_bytes(
            db, settings.spool_dir, content, filename, meta, chunk_bytes=settings.blob_chunk_bytes
        )
        created += new
    if created:
        log.info("stored %d demo upload(s), labelled %r", created, DEMO_LABEL)


def demo_uploads() -> list[tuple[str, bytes, uploads.UploadMeta]]:
    """The generated demo files: (file name, content, metadata)."""
    trace_meta = uploads.UploadMeta(
        machine=MACHINE_NAME,
        axis="Y1",
        direction="+",
        feed_m_s=10000 * uploads.MM_PER_MIN,
        recorded_at=datetime(2026, 1, 12, 9, 30, tzinfo=UTC),
        label=DEMO_LABEL,
        is_demo=True,
    )
    files = [("DEMO-Y1_trapezoid_10000mm_min_trace.xml", y1_trace_xml(), trace_meta)]
    for axis, direction, feed_mm_min, seed in (("Y1", "+", 10000, 1), ("Y2", "-", 20000, 2)):
        meta = uploads.UploadMeta(
            machine=MACHINE_NAME,
            axis=axis,
            direction=direction,
            feed_m_s=feed_mm_min * uploads.MM_PER_MIN,
            label=DEMO_LABEL,
            is_demo=True,
        )
        sign = "plus" if direction == "+" else "minus"
        name = f"DEMO-{axis}_{sign}_{feed_mm_min}mm_min_AE.csv"
        files.append((name, ae_capture_csv(feed_mm_min, seed), meta))
    return files


def y1_trace_xml(*, feed_mm_min: float = 10000.0, T_s: float = 0.002) -> bytes:
    """A SINUMERIK Operate trace of a Y1 move 100 -> 600 mm and back, in the real format.

    The setpoint is a trapezoidal move (feed ``feed_mm_min``, 1 m/s^2); the "actual"
    position is that setpoint through the simplified closed position loop of thesis
    eq. 4-2, G(s) = Kv / (T_v s^2 + s + Kv), with Kv = 2 (m/min)/mm and T_v = 4 ms, plus
    0.2 um encoder-like noise. A kinematic stand-in for a measurement, labelled demo data.
    """
    kv = 2.0 * KV_SIEMENS_TO_SI  # 2 (m/min)/mm: a common 840D setting for a gantry axis
    T_v = 0.004  # s, chosen because it keeps Kv well below 1/(4 T_v) (eq. 4-3)
    v = feed_mm_min * uploads.MM_PER_MIN
    a = 1.0  # m/s^2, chosen because it is a gentle gantry acceleration
    t = np.arange(0.0, 8.0, T_s)
    x_ref = 0.1 + _trapezoid(t - 0.5, 0.5, v, a) - _trapezoid(t - 4.5, 0.5, v, a)
    _, x_act, _ = signal.lsim(([kv], [T_v, 1.0, kv]), x_ref - x_ref[0], t)
    x_act = x_act + x_ref[0] + np.random.default_rng(3).normal(0.0, 0.2e-6, t.size)
    v_ref = np.gradient(x_ref, T_s)
    name = "/Nck/!SD/nckServoData{} [u1, 2]"
    signals = [
        sinumerik_signal(
            name.format("CmdPos1stEnc64"),
            x_ref,
            T_s,
            axis_name="Y1",
            description="position setpoint (demo data)",
        ),
        sinumerik_signal(
            name.format("ActPos1stEnc64"),
            x_act,
            T_s,
            axis_name="Y1",
            description="actual position meas. system 1 (demo data)",
        ),
        sinumerik_signal(
            name.format("CtrlDev64"),
            x_ref - x_act,
            T_s,
            axis_name="Y1",
            description="control deviation (demo data)",
        ),
        sinumerik_signal(
            name.format("CmdVelCtrlIn64"),
            v_ref[::2],
            2 * T_s,
            axis_name="Y1",
            description="velocity setpoint, IPO cycle (demo data)",
        ),
    ]
    out = io.BytesIO()
    write_sinumerik(out, signals, start_time=datetime(2026, 1, 12, 9, 30, tzinfo=UTC))
    return out.getvalue()


def _trapezoid(t: np.ndarray, distance: float, v: float, a: float) -> np.ndarray:
    """Position of a trapezoidal-velocity move of ``distance`` m starting at t = 0."""
    t_a = v / a
    if a * t_a**2 > distance:  # triangular: never reaches v
        t_a = math.sqrt(distance / a)
        v = a * t_a
    t_c = distance / v - t_a
    t_end = 2 * t_a + t_c
    tc = np.clip(t, 0.0, t_end)
    accel = 0.5 * a * np.minimum(tc, t_a) ** 2
    cruise = v * np.clip(tc - t_a, 0.0, t_c)
    td = np.clip(tc - t_a - t_c, 0.0, t_a)
    decel = v * td - 0.5 * a * td**2
    return accel + cruise + decel


def ae_capture_csv(feed_mm_min: float, seed: int, *, fs: float = 1e6, n: int = 32768) -> bytes:
    """A synthetic AE record in the TiePie Multi Channel CSV layout (``key;value`` header,
    then time and channel columns, semicolon separated).

    Background: white noise whose RMS follows the Table 7-3 trend (0.004 V at 10000 mm/min,
    rising about linearly with feed), plus a few decaying 150 kHz bursts standing in for
    ball-pass events. Invented numbers with a realistic shape; labelled demo data.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    rms = 0.004 * max(feed_mm_min / 10000.0, 0.5)
    x = rng.normal(0.0, rms, n)
    for t0 in rng.uniform(0.1 * n / fs, 0.9 * n / fs, 4):
        tau = t - t0
        burst = np.where(tau >= 0, np.exp(-np.clip(tau, 0, None) / 40e-6), 0.0)
        x += 8 * rms * burst * np.sin(2 * np.pi * 150e3 * tau)
    out = io.StringIO()
    out.write("DEMO DATA;generated by AxisWatch, not a measurement\n")
    out.write("Instrument;TiePie Handyscope HS4 (simulated)\n")
    out.write(f"Sample frequency;{fs:.0f} Hz\n")
    out.write(f"Record length;{n}\n")
    out.write("Time (s);Ch1 (V)\n")
    for ti, xi in zip(t, x, strict=True):
        out.write(f"{ti:.7f};{xi:.6e}\n")
    return out.getvalue().encode()
