"""The audit log (who changed or removed what) and the log of refused uploads."""

from __future__ import annotations

import logging

from sqlalchemy import select
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from backend.db import Database
from backend.models import AuditEntry, UploadRefusal

log = logging.getLogger(__name__)


def record_refusal(
    db: Database,
    *,
    actor: str,
    machine: str,
    axis: str | None,
    filename: str,
    status_code: int,
    message: str,
    field: str | None,
) -> None:
    """Remember a refused upload, so the axis it was meant for shows it. Best effort: a
    busy database must not turn the refusal the client gets into another error."""
    try:
        with db.write() as session:
            session.add(
                UploadRefusal(
                    actor=actor[:128],
                    machine=machine[:64],
                    axis=axis[:16] if axis else None,
                    filename=filename[:255],
                    status_code=status_code,
                    message=message,
                    field=field,
                )
            )
    except SQLAlchemyError as exc:
        log.warning("refusal of %r not recorded: %s", filename, exc)


def refusals(
    session: Session, machine: str | None, axis: str | None, limit: int
) -> list[UploadRefusal]:
    """Refused uploads, newest first."""
    query = select(UploadRefusal)
    if machine is not None:
        query = query.where(UploadRefusal.machine == machine)
    if axis is not None:
        query = query.where(UploadRefusal.axis == axis)
    return list(session.scalars(query.order_by(UploadRefusal.id.desc()).limit(limit)))


def entries(session: Session, limit: int) -> list[AuditEntry]:
    """The audit log, newest first."""
    return list(session.scalars(select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)))
