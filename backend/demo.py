"""The demo machine and its demo data, made by our own code and labelled as such.

``axiswatch serve --demo`` installs the GEISS 5-axis gantry mill with its six axes and a
year of generated uploads (:mod:`backend.demo_plan`: the stories; :mod:`backend.demo_traces`
and :mod:`backend.demo_ae`: the files). Every generated upload carries ``is_demo=True``, the
label :data:`DEMO_LABEL` and a file name starting with ``DEMO-``, so no one mistakes it for
a measurement. The files go through the same path as a user's upload, and the jobs an
engineer would start (calibrations, baselines) are queued after them: comparisons,
calibrations, health and alarms all come out of the real pipeline.

The machine is created before the server answers; the files are generated and stored by a
background thread (:class:`Seeding`, progress in the log and in :data:`SEEDING`), so the
dashboard is up at once and fills as the job runner works through the year. Installing
twice changes nothing (the content is deterministic and deduplicated by SHA-256).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select

from backend import units
from backend.db import Database
from backend.demo_ae import ae_capture_csv
from backend.demo_plan import DemoItem, plan
from backend.jobs import runner
from backend.models import Axis, Job, Machine, Upload
from backend.services import uploads
from backend.settings import Settings
from backend.states import JobKind
from sim_core import templates
from sim_core.machines import GANTRY_AXES, GEISS_AXES

__all__ = ["DEMO_LABEL", "MACHINE_NAME", "SEEDING", "ae_capture_csv", "geiss_axes", "install"]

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


@dataclass
class Seeding:
    """Progress of storing the demo files: ``done`` of ``total``, finished or failed."""

    total: int = 0
    done: int = 0
    created: int = 0
    finished: bool = False
    error: str | None = None
    seconds: float = 0.0


SEEDING = Seeding()
"""The progress of this process's demo seeding (the log says the same)."""


def install(
    db: Database, settings: Settings, *, background: bool = True
) -> threading.Thread | None:
    """Create the GEISS machine (if absent); then store the demo files (if absent), in a
    background thread unless ``background`` is False. Returns the thread, if one runs."""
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
        return None
    if not background:
        seed(db, settings)
        return None
    thread = threading.Thread(
        target=_seed_quietly, args=(db, settings), name="axiswatch-demo-seeding", daemon=True
    )
    thread.start()
    return thread


def _seed_quietly(db: Database, settings: Settings) -> None:
    """The background thread: a failure is logged (by :func:`seed`) and ends the thread."""
    with contextlib.suppress(Exception):  # seed() logged it with its traceback
        seed(db, settings)


def seed(db: Database, settings: Settings, progress: Seeding = SEEDING) -> Seeding:
    """Store every demo file of :func:`backend.demo_plan.plan` in recording order and
    queue the jobs that follow each; progress in ``progress`` and the log."""
    start = time.monotonic()
    items = plan()
    progress.total, progress.done, progress.created = len(items), 0, 0
    progress.finished, progress.error = False, None
    ids = _stored_before(db)
    try:
        for item in items:
            if item.filename in ids:  # stored by an earlier start: not made again
                _queue(db, item, ids[item.filename], ids, only_missing=True)
                created = False
            else:
                created = _store(db, settings, item, ids)
            progress.done += 1
            progress.created += created
            if progress.done % 20 == 0 or progress.done == progress.total:
                log.info("demo data: %d of %d files stored", progress.done, progress.total)
    except Exception as exc:  # a demo that cannot be made is logged, the server runs on
        progress.error = f"{type(exc).__name__}: {exc}"
        log.exception("demo data: stopped after %d of %d files", progress.done, progress.total)
        raise
    finally:
        progress.seconds = time.monotonic() - start
        progress.finished = True
    log.info(
        "demo data: %d file(s) stored (%d new), labelled %r, in %.1f s",
        progress.done,
        progress.created,
        DEMO_LABEL,
        progress.seconds,
    )
    return progress


def _store(db: Database, settings: Settings, item: DemoItem, ids: dict[str, int]) -> bool:
    """Store one demo file (as an upload of its axis; a gantry trace also as its partner
    side's upload) and, when it is new, queue its follow-up jobs."""
    meta = uploads.UploadMeta(
        machine=MACHINE_NAME,
        axis=item.axis,
        direction=item.direction,
        feed_m_s=units.m_s(item.feed_mm_min) if item.feed_mm_min else None,
        recorded_at=item.when,
        label=DEMO_LABEL,
        is_demo=True,
        options=dict(item.options),
    )
    stored = uploads.store_bytes(
        db, settings.spool_dir, item.make(), item.filename, meta,
        chunk_bytes=settings.blob_chunk_bytes,
    )  # fmt: skip
    ids[item.filename] = stored.upload_id
    if stored.created:
        _queue(db, item, stored.upload_id, ids)
    return stored.created


def _queue(
    db: Database, item: DemoItem, upload_id: int, ids: dict[str, int], *, only_missing: bool = False
) -> None:
    """Queue the jobs that follow a demo file (``only_missing``: those a stop between
    storing the file and queueing them left out)."""
    if not item.jobs:
        return
    with db.write() as session:
        by_axis = _uploads_by_axis(session, upload_id)
        for axis, kind, args in item.jobs:
            target = by_axis[axis]
            if only_missing and session.scalar(
                select(Job.id).where(Job.upload_id == target, Job.kind == kind).limit(1)
            ):
                continue
            runner.enqueue(session, target, JobKind(kind), _resolve(args, ids))


def _stored_before(db: Database) -> dict[str, int]:
    """File name -> upload id of the demo files stored by an earlier start."""
    with db.read() as session:
        rows = session.execute(
            select(Upload.original_filename, Upload.id)
            .join(Machine, Upload.machine_id == Machine.id)
            .where(
                Machine.name == MACHINE_NAME,
                Upload.is_demo.is_(True),
                Upload.source_upload_id.is_(None),
            )
        ).all()
    return {name: uid for name, uid in rows if name}


def _uploads_by_axis(session: Any, upload_id: int) -> dict[str, int]:
    """Axis name -> upload id of a stored file: the upload itself and the further axes'
    uploads made from the same trace."""
    rows = session.execute(
        select(Upload.id, Axis.name)
        .join(Axis, Upload.axis_id == Axis.id)
        .where((Upload.id == upload_id) | (Upload.source_upload_id == upload_id))
    ).all()
    return {name: uid for uid, name in rows}


def _resolve(args: dict[str, Any], ids: dict[str, int]) -> dict[str, Any]:
    """Job args naming demo files by name get their upload ids."""
    if "upload_names" not in args:
        return args
    rest = {k: v for k, v in args.items() if k != "upload_names"}
    return {**rest, "upload_ids": [ids[n] for n in args["upload_names"]]}
