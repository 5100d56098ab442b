"""The states and kinds the database stores as text, one enum each.

The ORM's check constraints are written from these (:func:`one_of`), so the database,
the code and the API's schemas hold the same values. ``StrEnum`` members compare equal
to their text, so rows read back compare with them directly.
"""

from __future__ import annotations

from enum import StrEnum


class JobKind(StrEnum):
    """What a job does (``jobs.kind``); the handlers are ``services.pipeline.HANDLERS``."""

    COMPARE = "compare"  # a trace against the axis's reference model
    CALIBRATE = "calibrate"  # fit the model's parameters to a trace
    AE_FEATURES = "ae_features"  # every record's AE features
    BASELINE = "baseline"  # an AE baseline from healthy captures' features


class JobStatus(StrEnum):
    """Where a job is (``jobs.status``)."""

    QUEUED = "queued"
    PROCESSING = "processing"
    DONE = "done"
    FAILED = "failed"


class UploadStatus(StrEnum):
    """Where an upload's processing is (``uploads.status``): ``stored`` when it needs
    none, else the state of its jobs taken together."""

    STORED = "stored"
    QUEUED = "queued"
    PROCESSING = "processing"
    DONE = "done"
    FAILED = "failed"


class AlarmStatus(StrEnum):
    """An alarm's state (``alarms.status``): open while active or acknowledged."""

    ACTIVE = "active"
    ACKNOWLEDGED = "acknowledged"
    CLEARED = "cleared"


OPEN_ALARM = (AlarmStatus.ACTIVE, AlarmStatus.ACKNOWLEDGED)
UNFINISHED_JOB = (JobStatus.QUEUED, JobStatus.PROCESSING)


def one_of(column: str, enum: type[StrEnum]) -> str:
    """The SQL of a check constraint that ``column`` holds a value of ``enum``."""
    return f"{column} IN ({', '.join(repr(m.value) for m in enum)})"
