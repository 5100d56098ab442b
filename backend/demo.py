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
from typing import Any

import numpy as np
from sqlalchemy import select

from backend import units
from backend.db import Database
from backend.demo_traces import simulated_trace_xml
from backend.models import Axis, Job, Machine
from backend.services import uploads
from backend.settings import Settings
from sim_core import templates
from sim_core.machines import GANTRY_AXES, GEISS_AXES

log = logging.getLogger(__name__)

DEMO_LABEL = "demo data"
MACHINE_NAME = "GEISS"
DEG = math.pi / 180.0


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
    """The six axes as rows pointing at the sim_core presets ``GEISS:<axis>`` (travel:
    thesis sec. 4.3; B/C ranges chosen there, the thesis gives none)."""
    master, slave = GANTRY_AXES
    rows = []
    for i, a in enumerate(GEISS_AXES.values()):
        preset = f"GEISS:{a.name}"
        rows.append(
            Axis(
                name=a.name,
                position=i,
                kind=a.kind,
                role=a.role,
                travel_min=a.x_min,
                travel_max=a.x_max,
                travel_source="given",
                drive=DRIVES[a.name],
                master_axis=master if a.name == slave else None,
                template=templates.PRESETS[preset][0],
                preset=preset,
                parameters={},
                parameter_sources={},
            )
        )
    return rows


def install(db: Database, settings: Settings) -> None:
    """Create the GEISS machine (if absent) and store the demo uploads (if absent).

    The healthy Y1 trace is calibrated as Y1's reference model (a queued job), so the
    later "worn" trace is compared against it and its re-fit shows the friction drift.
    """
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
    if not settings.demo_uploads:
        return
    created = 0
    ids: dict[str, int] = {}
    for filename, content, meta, after in demo_uploads():
        stored = uploads.store_bytes(
            db, settings.spool_dir, content, filename, meta, chunk_bytes=settings.blob_chunk_bytes
        )
        upload_id, new = stored.upload_id, stored.created
        ids[filename] = upload_id
        created += new
        if new and after:
            with db.write() as session:
                session.add_all(
                    Job(upload_id=upload_id, kind=kind, args=_resolve(args, ids))
                    for kind, args in after
                )
    if created:
        log.info("stored %d demo upload(s), labelled %r", created, DEMO_LABEL)


def _resolve(args: dict[str, Any], ids: dict[str, int]) -> dict[str, Any]:
    """Job args naming demo files by name get their upload ids."""
    if "upload_names" not in args:
        return args
    rest = {k: v for k, v in args.items() if k != "upload_names"}
    return {**rest, "upload_ids": [ids[n] for n in args["upload_names"]]}


# Friction raised 30 % (Coulomb, static and viscous): the wear the worn demo trace shows.
WORN_FRICTION = {"F_c": 150.0 * 1.3, "F_s": 195.0 * 1.3, "sigma": 200.0 * 1.3}

DemoFile = tuple[str, bytes, uploads.UploadMeta, list[tuple[str, dict[str, Any]]]]


def demo_uploads() -> list[DemoFile]:
    """The generated demo files in upload order: (file name, content, metadata, jobs to
    queue after it)."""
    files: list[DemoFile] = []
    traces: list[tuple[str, datetime, dict[str, float], int, list[tuple[str, dict[str, Any]]]]] = [
        (
            "DEMO-Y1_reference_healthy_trace.xml",
            datetime(2026, 1, 12, 9, 30, tzinfo=UTC),
            {},
            1,
            [("calibrate", {"reference": True, "name": "Y1 reference (demo data, healthy)"})],
        ),
        (
            "DEMO-Y1_after_6_months_friction_up_30pct_trace.xml",
            datetime(2026, 7, 13, 9, 30, tzinfo=UTC),
            WORN_FRICTION,
            2,
            [("calibrate", {"reference": False, "name": "Y1 drift fit (demo data, worn)"})],
        ),
    ]
    for name, when, overrides, seed, after in traces:
        xml = simulated_trace_xml("Y1", overrides=overrides, seed=seed, start_time=when)
        files.append((name, xml, _y1_meta(when), after))
    files += ae_series()
    y2 = uploads.UploadMeta(
        machine=MACHINE_NAME,
        axis="Y2",
        direction="-",
        feed_m_s=units.m_s(20000.0),
        label=DEMO_LABEL,
        is_demo=True,
        recorded_at=datetime(2026, 3, 2, 10, 0, tzinfo=UTC),
    )
    files.append(("DEMO-Y2_minus_20000mm_min_AE.csv", ae_capture_csv(20000, 2), y2, []))
    return files


# Y1+ at 10000 mm/min over 2026: three healthy captures in January make the baseline, then
# one a month with the AE level rising as the nut wears (factor x baseline noise). Chosen
# to pass 2x in spring and 3x in late summer: the dashboard shows the trend, an "elevated"
# warning, and a forecast of when 5x (high wear) will be reached.
WEAR = (1.3, 1.6, 2.0, 2.4, 2.9, 3.3, 3.7, 4.0, 4.3, 4.6)


def ae_series() -> list[DemoFile]:
    files: list[DemoFile] = []
    healthy = [f"DEMO-Y1_plus_10000mm_min_AE_2026-01-{day:02d}.csv" for day in (13, 20, 27)]
    for k, name in enumerate(healthy):
        when = datetime(2026, 1, 13 + 7 * k, 8, 0, tzinfo=UTC)
        after: list[tuple[str, dict[str, Any]]] = []
        if k == len(healthy) - 1:  # once all three are in: the baseline, from their features
            after = [("baseline", {"upload_names": healthy})]
        files.append((name, ae_capture_csv(10000, 10 + k), _y1_meta(when), after))
    for month, factor in enumerate(WEAR, start=2):
        when = datetime(2026, month, 15, 8, 0, tzinfo=UTC)
        name = f"DEMO-Y1_plus_10000mm_min_AE_{when:%Y-%m-%d}.csv"
        files.append((name, ae_capture_csv(10000, 20 + month, wear=factor), _y1_meta(when), []))
    return files


def _y1_meta(when: datetime) -> uploads.UploadMeta:
    """Y1, direction +, 10000 mm/min: how every demo trace and Y1 capture was taken."""
    return uploads.UploadMeta(
        machine=MACHINE_NAME,
        axis="Y1",
        direction="+",
        feed_m_s=units.m_s(10000.0),
        recorded_at=when,
        label=DEMO_LABEL,
        is_demo=True,
    )


def ae_capture_csv(
    feed_mm_min: float, seed: int, *, wear: float = 1.0, fs: float = 1e6, n: int = 32768
) -> bytes:
    """A synthetic AE record in the TiePie Multi Channel CSV layout (``key;value`` header,
    then time and channel columns, semicolon separated).

    Background: white noise whose RMS follows the Table 7-3 trend (0.004 V at 10000 mm/min,
    rising about linearly with feed) times ``wear``, plus a few decaying 150 kHz bursts
    standing in for ball-pass events. Invented numbers with a realistic shape; labelled
    demo data.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    rms = 0.004 * max(feed_mm_min / 10000.0, 0.5) * wear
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
