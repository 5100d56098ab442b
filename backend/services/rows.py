"""Rows looked up by what a person calls them, or :class:`~backend.errors.NotFoundError`."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.errors import NotFoundError
from backend.models import Axis, Machine, Upload


def axis_named(session: Session, machine: str, axis: str) -> Axis:
    """Axis ``axis`` of machine ``machine``."""
    found = session.scalar(
        select(Axis).join(Machine).where(Machine.name == machine, Axis.name == axis)
    )
    if found is None:
        raise NotFoundError(f"axis {axis!r} of machine {machine!r} not found")
    return found


def upload(session: Session, upload_id: int) -> Upload:
    """Upload ``upload_id``."""
    found = session.get(Upload, upload_id)
    if found is None:
        raise NotFoundError(f"upload {upload_id} not found")
    return found
