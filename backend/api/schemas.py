"""Response schemas. Units at the edge are in the field names (``_mm``, ``_deg``, ``_mm_min``)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from backend import units
from backend.models import Axis, Job, Machine, Upload
from backend.services.axis_specs import display_scale


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"]
    version: str
    database: str


class MachineDataSummary(BaseModel):
    """The machine-data file last attached to an axis."""

    filename: str
    axis: str | None = Field(description="the file's axis (AX7) the values came from")
    attached_at: str
    n_unused: int = Field(description="entries of the file AxisWatch does not use")
    kind: str | None = None
    limits: dict[str, float | None] = Field(
        default_factory=dict, description="v_max (m/s | rad/s), a_max (m/s^2 | rad/s^2)"
    )

    @classmethod
    def of(cls, stored: dict[str, Any] | None) -> MachineDataSummary | None:
        if not stored:
            return None
        applied = stored.get("applied") or {}
        limits = applied.get("limits") if isinstance(applied, dict) else None
        return cls(
            filename=str(stored.get("filename") or ""),
            axis=stored.get("axis"),
            attached_at=str(stored.get("attached_at") or ""),
            n_unused=int(stored.get("n_unused") or 0),
            kind=applied.get("kind") if isinstance(applied, dict) else None,
            limits=limits if isinstance(limits, dict) else {},
        )


class AxisOut(BaseModel):
    name: str
    kind: Literal["linear", "rotary"]
    role: str
    master_axis: str | None
    drive: str | None = Field(description="drive template (GET /api/v1/drive-templates)")
    description: str = Field(description="the drive in words (motor, train, encoder)")
    preset: str | None = Field(description="preset the model comes from, e.g. GEISS:X")
    travel_min: float | None = Field(description="in travel_unit; null: not known yet")
    travel_max: float | None = Field(description="in travel_unit; null: not known yet")
    travel_unit: Literal["mm", "deg"]
    travel_source: str = Field(description="given | machine data | learned | unknown")
    parameters: dict[str, float] = Field(description="flat name -> SI value set on this axis")
    parameter_sources: dict[str, str] = Field(
        description="flat name -> where the value came from ('user', a machine-data line)"
    )
    machine_data: MachineDataSummary | None
    has_reference: bool = Field(description="a reference parameter set exists for the axis")

    @classmethod
    def of(cls, axis: Axis, has_reference: bool = False) -> AxisOut:
        linear = axis.kind == "linear"
        scale = display_scale(axis.kind)
        return cls(
            name=axis.name,
            kind="linear" if linear else "rotary",
            role=axis.role,
            master_axis=axis.master_axis,
            drive=axis.template,
            description=axis.drive or "",
            preset=axis.preset,
            travel_min=None if axis.travel_min is None else round(axis.travel_min * scale, 6),
            travel_max=None if axis.travel_max is None else round(axis.travel_max * scale, 6),
            travel_unit="mm" if linear else "deg",
            travel_source=axis.travel_source,
            parameters={k: float(v) for k, v in (axis.parameters or {}).items()},
            parameter_sources=dict(axis.parameter_sources or {}),
            machine_data=MachineDataSummary.of(axis.machine_data),
            has_reference=has_reference,
        )


class MachineOut(BaseModel):
    name: str
    description: str
    control: str
    is_demo: bool
    axes: list[AxisOut]

    @classmethod
    def of(
        cls, machine: Machine, reference_axes: set[int] | frozenset[int] = frozenset()
    ) -> MachineOut:
        return cls(
            name=machine.name,
            description=machine.description,
            control=machine.control,
            is_demo=machine.is_demo,
            axes=[AxisOut.of(a, a.id in reference_axes) for a in machine.axes],
        )


# Inputs are loosely typed on purpose: the machine service checks every field and names
# it with its place in the document (axes[1].drive), which pydantic's errors cannot.
_TRAVEL_DOC = "mm (linear) or deg (rotary), as GET returns it; give both or neither"


class AxisIn(BaseModel):
    """A new axis of a machine."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="as in the traces: 1-16 letters, digits, _", examples=["X1"])
    kind: str | None = Field(
        None,
        description="linear | rotary; default: the drive template's kind",
        json_schema_extra={"enum": ["linear", "rotary"]},
    )
    drive: str | None = Field(
        None, description="drive template (GET /api/v1/drive-templates)", examples=["ballscrew"]
    )
    preset: str | None = Field(None, description="a preset instead, e.g. GEISS:X")
    travel_min: float | None = Field(None, description=_TRAVEL_DOC)
    travel_max: float | None = Field(None, description=_TRAVEL_DOC)
    parameters: dict[str, float] = Field(
        default_factory=dict, description="flat name -> SI value (the template's names)"
    )
    role: str = Field("", description="where the axis sits, e.g. 'gantry slave'")
    description: str = Field("", description="the drive in words (motor, train, encoder)")
    master_axis: str | None = Field(None, description="gantry slave: the master axis's name")


class MachineIn(BaseModel):
    """A new machine with its axes."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="1-64 letters, digits, _ . -", examples=["DMU-50"])
    description: str = ""
    control: str = Field("", examples=["SINUMERIK 840D sl"])
    axes: list[AxisIn] = Field(default_factory=list)


class AxisPatch(BaseModel):
    """A partial change of an axis: only the fields sent change; ``parameters`` are merged
    into the axis's, a null value removes one."""

    model_config = ConfigDict(extra="forbid")

    kind: str | None = Field(None, json_schema_extra={"enum": ["linear", "rotary"]})
    drive: str | None = None
    preset: str | None = None
    travel_min: float | None = Field(None, description=_TRAVEL_DOC)
    travel_max: float | None = Field(None, description=_TRAVEL_DOC)
    parameters: dict[str, float | None] | None = None
    role: str | None = None
    description: str | None = None
    master_axis: str | None = None


class AxisMachineDataOut(AxisOut):
    """The axis after a machine-data file was applied, and what it did."""

    md_axis: str | None = Field(description="the file's axis the values came from")
    applied: dict[str, str] = Field(description="parameters set: name -> machine-data line")
    kept: list[str] = Field(description="values typed by a user: kept, not overwritten")
    not_in_model: list[str] = Field(
        description="stored, but not parameters of the full drive model (e.g. reduced-model values)"
    )
    travel: str = Field(description="what happened to the travel")


class TemplateParameterOut(BaseModel):
    name: str
    unit: str
    default: float
    meaning: str
    source: str


class DriveTemplateOut(BaseModel):
    name: str
    kind: Literal["linear", "rotary"]
    title: str
    description: str
    parameters: list[TemplateParameterOut]


class UploadCreated(BaseModel):
    id: int
    kind: str
    sha256: str
    status: str
    updated: bool = False
    """The same content had failed before and was corrected with the metadata sent now."""
    axes: list[str] = []
    """A trace's machine axes, this upload's own first."""
    parts: list[int] = []
    """The uploads made for the trace's further axes (one per axis)."""


class RefusalOut(BaseModel):
    """An upload that was refused, nothing stored."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    at: datetime
    machine: str
    axis: str | None
    filename: str
    status_code: int
    message: str
    field: str | None


class AuditOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    at: datetime
    actor: str
    action: str
    subject: str
    detail: dict[str, Any]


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
    options: dict[str, str] = {}
    """The parse options it was sent with (axis_map, units, columns, ...)."""
    source_upload_id: int | None = None
    """For a further axis of a file: the upload that holds the file (and its SHA-256)."""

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
            feed_mm_min=None
            if upload.feed_m_s is None
            else round(upload.feed_m_s * units.MM_MIN_PER_M_S, 6),
            recorded_at=upload.recorded_at,
            received_at=upload.received_at,
            status=upload.status,
            error=upload.error,
            is_demo=upload.is_demo,
            label=upload.label,
            summary=upload.summary or {},
            options=upload.options or {},
            source_upload_id=upload.source_upload_id,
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
