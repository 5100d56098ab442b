"""Domain tables (SQLAlchemy 2.0 typed models). SI units in every column.

The schema itself is owned by the Alembic migrations in ``backend/migrations``;
these classes must match them (a test compares the two).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator

from backend.states import AlarmStatus, JobStatus, UploadStatus, one_of


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every engine (SQLite keeps no offset: store UTC
    and attach it again on the way out)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime: AxisWatch stores only timezone-aware times")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    pass


class Machine(Base):
    __tablename__ = "machines"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    control: Mapped[str] = mapped_column(String(128), default="")
    is_demo: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

    axes: Mapped[list[Axis]] = relationship(
        back_populates="machine", order_by="Axis.position", cascade="all, delete-orphan"
    )


class Axis(Base):
    """One feed drive. Travel limits in m (linear) or rad (rotary); NULL: not known yet
    (``travel_source`` says where known limits came from).

    The drive model is the ``sim_core.templates`` template ``template`` built with
    ``parameters`` (flat name -> SI value), or the preset ``preset`` (e.g. ``GEISS:X``)
    with ``parameters`` as overrides. ``parameter_sources`` says where each value came
    from (``"user"``, or the machine-data line it was read from); ``drive`` is the
    human description of the drive (motor, train, encoder).
    """

    __tablename__ = "axes"
    __table_args__ = (
        UniqueConstraint("machine_id", "name"),
        CheckConstraint("kind IN ('linear', 'rotary')", name="axis_kind"),
        CheckConstraint("travel_min < travel_max", name="axis_travel_order"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(16))
    position: Mapped[int] = mapped_column(Integer, default=0)
    kind: Mapped[str] = mapped_column(String(16))
    role: Mapped[str] = mapped_column(String(64), default="")
    travel_min: Mapped[float | None] = mapped_column(Float, nullable=True)
    travel_max: Mapped[float | None] = mapped_column(Float, nullable=True)
    # "given" | "machine data" | "learned" | "unknown"
    travel_source: Mapped[str] = mapped_column(String(16), default="given", server_default="given")
    drive: Mapped[str] = mapped_column(Text, default="")
    master_axis: Mapped[str | None] = mapped_column(String(16), nullable=True)
    template: Mapped[str | None] = mapped_column(String(32), nullable=True)
    preset: Mapped[str | None] = mapped_column(String(32), nullable=True)
    parameters: Mapped[dict[str, float]] = mapped_column(
        JSON, default=dict, server_default=text("'{}'")
    )
    parameter_sources: Mapped[dict[str, str]] = mapped_column(
        JSON, default=dict, server_default=text("'{}'")
    )
    # {filename, axis, applied (AppliedMachineData.to_dict()), n_unused, attached_at}
    machine_data: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)

    machine: Mapped[Machine] = relationship(back_populates="axes")


class Upload(Base):
    """An uploaded file. Its content is the file ``content_key`` of the blob store beside a
    SQLite database (:mod:`backend.storage.blobs`), else :class:`UploadChunk` rows."""

    __tablename__ = "uploads"
    __table_args__ = (
        CheckConstraint("direction IN ('+', '-') OR direction IS NULL", name="upload_direction"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id", ondelete="RESTRICT"))
    axis_id: Mapped[int | None] = mapped_column(
        ForeignKey("axes.id", ondelete="RESTRICT"), nullable=True
    )
    # Metadata only: never used as a path.
    original_filename: Mapped[str] = mapped_column(String(255), default="")
    kind: Mapped[str] = mapped_column(String(32))
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    direction: Mapped[str | None] = mapped_column(String(1), nullable=True)
    feed_m_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    recorded_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    received_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    status: Mapped[str] = mapped_column(String(16), default=UploadStatus.STORED)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    is_demo: Mapped[bool] = mapped_column(Boolean, default=False)
    label: Mapped[str] = mapped_column(String(128), default="")
    # What parsing found (signal / record counts, sample rates, axes), for listings.
    summary: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    # Key of the content's file in the blob store; NULL: the content is in upload_chunks.
    content_key: Mapped[str | None] = mapped_column(String(100), nullable=True, default=None)
    # The form fields that decide how the file is parsed (axis_map, units, columns, ...),
    # as sent: a correction re-parses the stored content with them.
    options: Mapped[dict[str, str]] = mapped_column(JSON, default=dict)
    # Set on the later uploads of a file that held several machine axes: the upload that
    # holds the file and its signals (its ``sha256`` is the file's, this row's is derived),
    # and is deleted with it (by the service: SQLite cannot add a foreign key to a table).
    source_upload_id: Mapped[int | None] = mapped_column(
        Integer, nullable=True, default=None, index=True
    )

    machine: Mapped[Machine] = relationship()
    axis: Mapped[Axis | None] = relationship()


class UploadChunk(Base):
    """Upload content as ordered BLOB chunks (PostgreSQL, and SQLite uploads stored before
    revision 0006; newer SQLite uploads are blob files, see :class:`Upload`)."""

    __tablename__ = "upload_chunks"

    upload_id: Mapped[int] = mapped_column(
        ForeignKey("uploads.id", ondelete="CASCADE"), primary_key=True
    )
    seq: Mapped[int] = mapped_column(Integer, primary_key=True)
    data: Mapped[bytes] = mapped_column(LargeBinary)


class Result(Base):
    """A result computed from an upload (features, comparison, calibration, ...).

    ``payload`` holds small JSON metadata and metrics; ``data`` optional bulk arrays.
    """

    __tablename__ = "results"
    __table_args__ = (UniqueConstraint("upload_id", "kind", "version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    upload_id: Mapped[int] = mapped_column(ForeignKey("uploads.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(32))
    version: Mapped[str] = mapped_column(String(32), default="1")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)


class Signal(Base):
    """One parsed trace signal, stored columnar: values (and times unless uniform) as
    little-endian float64 BLOBs, never one row per sample."""

    __tablename__ = "signals"
    __table_args__ = (UniqueConstraint("upload_id", "signal_id"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    upload_id: Mapped[int] = mapped_column(ForeignKey("uploads.id", ondelete="CASCADE"))
    signal_id: Mapped[str] = mapped_column(String(64))
    name: Mapped[str] = mapped_column(Text)
    variable: Mapped[str] = mapped_column(String(128), default="")
    axis_number: Mapped[int | None] = mapped_column(Integer, nullable=True)
    axis_name: Mapped[str | None] = mapped_column(String(16), nullable=True)
    kind: Mapped[str] = mapped_column(String(32))
    unit: Mapped[str] = mapped_column(String(16), default="")
    file_unit: Mapped[str] = mapped_column(String(16), default="")
    interval_s: Mapped[float] = mapped_column(Float)
    n: Mapped[int] = mapped_column(Integer)
    t0_s: Mapped[float] = mapped_column(Float)
    # NULL when the samples sit on the uniform grid t0_s + k * interval_s.
    time: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    value: Mapped[bytes] = mapped_column(LargeBinary)


class Job(Base):
    """A unit of processing for an upload, run off the request path."""

    __tablename__ = "jobs"
    __table_args__ = (CheckConstraint(one_of("status", JobStatus), name="job_status"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    upload_id: Mapped[int] = mapped_column(ForeignKey("uploads.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(32))
    status: Mapped[str] = mapped_column(String(16), default=JobStatus.QUEUED)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    args: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


class ParameterSet(Base):
    """Model parameters of one axis: a calibration result, or a set saved by a user.

    ``values`` maps the flat sim_core parameter names to SI values; ``ci`` holds the
    95 % confidence half-widths of fitted values; ``upload_id`` and ``model_version``
    are the provenance of a calibration.
    """

    __tablename__ = "parameter_sets"
    __table_args__ = (
        CheckConstraint("source IN ('calibration', 'user')", name="parameter_set_source"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    axis_id: Mapped[int] = mapped_column(ForeignKey("axes.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(128))
    source: Mapped[str] = mapped_column(String(16))
    # The axis's reference model: later traces are compared against the newest one.
    is_reference: Mapped[bool] = mapped_column(Boolean, default=False)
    upload_id: Mapped[int | None] = mapped_column(
        ForeignKey("uploads.id", ondelete="SET NULL"), nullable=True
    )
    model_version: Mapped[str] = mapped_column(String(32), default="")
    values: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    ci: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    fit: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AERecordRow(Base):
    """One AE record (a transient or a TiePie record) of an upload, samples in volts as
    little-endian float32 (the instruments' 12-16 bit ADCs lose nothing in float32): ``n``
    values from value ``samples_offset`` of the blob file ``samples_key`` (SQLite), else the
    ``samples`` BLOB."""

    __tablename__ = "ae_records"
    __table_args__ = (UniqueConstraint("upload_id", "index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    upload_id: Mapped[int] = mapped_column(ForeignKey("uploads.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    channel: Mapped[str] = mapped_column(String(32), default="1")
    sample_rate_hz: Mapped[float] = mapped_column(Float)
    pretrigger: Mapped[int] = mapped_column(Integer, default=0)
    timestamp: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    time_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    threshold_v: Mapped[float | None] = mapped_column(Float, nullable=True)
    n: Mapped[int] = mapped_column(Integer)
    samples: Mapped[bytes] = mapped_column(LargeBinary)  # empty when samples_key is set
    samples_key: Mapped[str | None] = mapped_column(String(64), nullable=True, default=None)
    samples_offset: Mapped[int | None] = mapped_column(BigInteger, nullable=True, default=None)


class AuditEntry(Base):
    """Who changed or removed what, when: deletions and corrections of uploads."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    actor: Mapped[str] = mapped_column(String(128))
    action: Mapped[str] = mapped_column(String(32))
    subject: Mapped[str] = mapped_column(String(128))
    detail: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class UploadRefusal(Base):
    """An upload the service refused (nothing stored): shown beside the axis it was for."""

    __tablename__ = "upload_refusals"
    __table_args__ = (Index("ix_upload_refusals_machine_at", "machine", "at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    actor: Mapped[str] = mapped_column(String(128))
    machine: Mapped[str] = mapped_column(String(64))
    axis: Mapped[str | None] = mapped_column(String(16), nullable=True)
    filename: Mapped[str] = mapped_column(String(255), default="")
    status_code: Mapped[int] = mapped_column(Integer)
    message: Mapped[str] = mapped_column(Text)
    field: Mapped[str | None] = mapped_column(String(64), nullable=True)


class IdempotencyKey(Base):
    """A client's ``Idempotency-Key`` for an upload: a retried request gets the same upload."""

    __tablename__ = "idempotency_keys"

    key: Mapped[str] = mapped_column(String(128), primary_key=True)
    upload_id: Mapped[int] = mapped_column(ForeignKey("uploads.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Baseline(Base):
    """A healthy reference of one feature on one axis, direction and feed band.

    ``value`` is the mean of ``n`` healthy records and ``u`` the standard uncertainty of
    that mean (s / sqrt(n), thesis eq. 6-10); ``feed_m_s`` the records' median feed.
    """

    __tablename__ = "baselines"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    axis_id: Mapped[int] = mapped_column(ForeignKey("axes.id", ondelete="CASCADE"))
    feature: Mapped[str] = mapped_column(String(32), default="rms")
    direction: Mapped[str | None] = mapped_column(String(1), nullable=True)
    feed_m_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    feed_min_m_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    feed_max_m_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    value: Mapped[float] = mapped_column(Float)
    u: Mapped[float] = mapped_column(Float)
    n: Mapped[int] = mapped_column(Integer)
    upload_ids: Mapped[list[int]] = mapped_column(JSON, default=list)
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AlarmRules(Base):
    """The alarm rules of one axis (JSON, validated by the health service)."""

    __tablename__ = "alarm_rules"

    axis_id: Mapped[int] = mapped_column(
        ForeignKey("axes.id", ondelete="CASCADE"), primary_key=True
    )
    rules: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Alarm(Base):
    """A raised alarm with what triggered it; acknowledged and cleared by people/rules."""

    __tablename__ = "alarms"
    __table_args__ = (CheckConstraint(one_of("status", AlarmStatus), name="alarm_status"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    axis_id: Mapped[int] = mapped_column(ForeignKey("axes.id", ondelete="CASCADE"))
    source: Mapped[str] = mapped_column(String(64))
    severity: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16), default=AlarmStatus.ACTIVE)
    message: Mapped[str] = mapped_column(Text)
    explanation: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    sensor_doubtful: Mapped[bool] = mapped_column(Boolean, default=False)
    raised_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    acknowledged_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    acknowledged_by: Mapped[str | None] = mapped_column(String(64), nullable=True)
    cleared_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


class SensorCheck(Base):
    """A pencil-lead-break check of an axis's AE sensor (``mounting`` counts remounts)."""

    __tablename__ = "sensor_checks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    axis_id: Mapped[int] = mapped_column(ForeignKey("axes.id", ondelete="CASCADE"))
    mounting: Mapped[int] = mapped_column(Integer, default=1)
    amplitude_v: Mapped[float] = mapped_column(Float)
    duration_s: Mapped[float] = mapped_column(Float)
    recorded_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class User(Base):
    """A person: Argon2id password hash, role, lockout state after failed logins."""

    __tablename__ = "users"
    __table_args__ = (CheckConstraint("role IN ('viewer', 'engineer', 'admin')", name="user_role"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))
    disabled: Mapped[bool] = mapped_column(Boolean, default=False)
    failed_logins: Mapped[int] = mapped_column(Integer, default=0)
    locked_until: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class ApiToken(Base):
    """A machine's API token: only its SHA-256 is stored (the token has 256 random bits,
    so a fast hash is enough); scoped to a role and machines, expiring, revocable."""

    __tablename__ = "api_tokens"
    __table_args__ = (
        CheckConstraint("role IN ('uploader', 'viewer', 'engineer', 'admin')", name="token_role"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(128), default="")
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    role: Mapped[str] = mapped_column(String(16))
    machines: Mapped[list[str]] = mapped_column(JSON, default=list)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    last_used_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


class UserSession(Base):
    """A browser session: the cookie's SHA-256, its CSRF token, idle and absolute expiry."""

    __tablename__ = "sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    csrf_token: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_seen_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime)

    user: Mapped[User] = relationship()
