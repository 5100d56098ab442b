"""The results store: what a job computed for an upload, one row per (upload, kind).

Every service that writes or reads a result does it here, so no service has to import
another to reach its results. A re-run supersedes the earlier result of its kind.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import Database
from backend.models import Result


class ResultKind(StrEnum):
    """The kinds of stored result (``results.kind``)."""

    COMPARISON = "comparison"  # measured vs model, residual metrics (services.comparison)
    DUTY = "duty"  # the ballscrew's load spectrum from a run (services.life)
    AE_CAPTURE = "ae_capture"  # an AE file's metadata and instrument hits (services.ae_store)
    AE_FEATURES = "ae_features"  # per-record AE features (services.ae_features)
    HEALTH = "health"  # load factor against the baseline (services.health)


def store(
    db: Database, upload_id: int, kind: ResultKind, payload: dict[str, Any], data: bytes | None
) -> None:
    """Replace an upload's result of ``kind`` in its own transaction."""
    with db.write() as session:
        put(session, upload_id, kind, payload, data)


def put(
    session: Session,
    upload_id: int,
    kind: ResultKind,
    payload: dict[str, Any],
    data: bytes | None = None,
) -> None:
    """Replace an upload's result of ``kind`` inside the caller's transaction."""
    session.execute(delete(Result).where(Result.upload_id == upload_id, Result.kind == kind))
    session.add(Result(upload_id=upload_id, kind=kind, payload=payload, data=data))


def get(session: Session, upload_id: int, kind: ResultKind) -> Result | None:
    """The upload's result of ``kind``, or None while there is none."""
    return session.scalar(select(Result).where(Result.upload_id == upload_id, Result.kind == kind))


def drop(session: Session, upload_id: int, kind: ResultKind) -> None:
    """Delete the upload's result of ``kind`` (there may be none)."""
    session.execute(delete(Result).where(Result.upload_id == upload_id, Result.kind == kind))
