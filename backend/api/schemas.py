"""Response schemas. Units at the edge are in the field names (``_mm``, ``_deg``, ``_mm_min``)."""

from __future__ import annotations

import math
from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel

from backend.models import Axis, Job, Machine, Upload
from backend.services.uploads import MM_PER_MIN


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"]
    version: str
    database: str


class AxisOut(BaseModel):
    name: str
    kind: Literal["linear", "rotary"]
    role: str
    master_axis: str | None
    drive: str
    travel_min: float
    travel_max: float
    travel_unit: Literal["mm", "deg"]

    @classmethod
    def of(cls, axis: Axis) -> AxisOut:
        linear = axis.kind == "linear"
        scale = 1e3 if linear else 180.0 / math.pi
        return cls(
            name=axis.name,
            kind="linear" if linear else "rotary",
            role=axis.role,
            master_axis=axis.master_axis,
            drive=axis.drive,
            travel_min=round(axis.travel_min * scale, 6),
            travel_max=round(axis.travel_max * scale, 6),
            travel_unit="mm" if linear else "deg",
        )


class MachineOut(BaseModel):
    name: str
    description: str
    control: str
    is_demo: bool
    axes: list[AxisOut]

    @classmethod
    def of(cls, machine: Machine) -> MachineOut:
        return cls(
            name=machine.name,
            description=machine.description,
            control=machine.control,
            is_demo=machine.is_demo,
            axes=[AxisOut.of(a) for a in machine.axes],
        )


class UploadCreated(BaseModel):
    id: int
    kind: str
    sha256: str
    status: str


class UploadOut(BaseModel):
    id: int
    machine: str
    axis: str | None
    original_filename: str
    kind: str
    size_bytes: int
    sha256: str
    direction: str | None
    feed_mm_min: float | None
    recorded_at: datetime | None
    received_at: datetime
    status: str
    error: str | None
    is_demo: bool
    label: str
    summary: dict[str, Any]

    @classmethod
    def of(cls, upload: Upload) -> UploadOut:
        return cls(
            id=upload.id,
            machine=upload.machine.name,
            axis=upload.axis.name if upload.axis else None,
            original_filename=upload.original_filename,
            kind=upload.kind,
            size_bytes=upload.size_bytes,
            sha256=upload.sha256,
            direction=upload.direction,
            feed_mm_min=None if upload.feed_m_s is None else round(upload.feed_m_s / MM_PER_MIN, 6),
            recorded_at=upload.recorded_at,
            received_at=upload.received_at,
            status=upload.status,
            error=upload.error,
            is_demo=upload.is_demo,
            label=upload.label,
            summary=upload.summary or {},
        )


class JobOut(BaseModel):
    id: int
    upload_id: int
    kind: str
    status: str
    progress: float
    message: str
    error: str | None
    attempts: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None

    @classmethod
    def of(cls, job: Job) -> JobOut:
        return cls.model_validate(job, from_attributes=True)


class SignalOut(BaseModel):
    id: str
    name: str
    kind: str
    unit: str
    axis: str | None
    interval_s: float
    n: int


class UploadDetail(UploadOut):
    jobs: list[JobOut]
    signals: list[SignalOut]


class TraceSignalOut(SignalOut):
    t: list[float]
    v: list[float]
    downsampled: bool


class TraceOut(BaseModel):
    upload_id: int
    max_points: int
    signals: list[TraceSignalOut]
