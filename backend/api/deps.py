"""Request dependencies shared by the routers."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from pydantic import Field
from sqlalchemy.orm import Session

from backend.db import Database
from backend.models import Axis, Upload
from backend.services import rows
from backend.settings import Settings


def get_db(request: Request) -> Database:
    db: Database = request.app.state.db
    return db


def get_settings_dep(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def read_session(db: Annotated[Database, Depends(get_db)]) -> Iterator[Session]:
    with db.read() as session:
        yield session


DatabaseDep = Annotated[Database, Depends(get_db)]
SettingsDep = Annotated[Settings, Depends(get_settings_dep)]
ReadSessionDep = Annotated[Session, Depends(read_session)]


# A row id in a path: positive and within SQLite's / PostgreSQL's 64-bit INTEGER.
RowId = Annotated[int, Path(ge=1, le=2**63 - 1, description="row id")]


def axis_in_path(machine: str, axis: str, session: ReadSessionDep) -> Axis:
    """The axis the path names (``/machines/{machine}/axes/{axis}``), or a 404."""
    return rows.axis_named(session, machine, axis)


def upload_in_path(upload_id: RowId, session: ReadSessionDep) -> Upload:
    """The upload the path names (``/uploads/{upload_id}``), or a 404."""
    return rows.upload(session, upload_id)


# Rows of the request's read session: for routes that read (a writing route looks its
# row up in its own write transaction with backend.services.rows).
AxisDep = Annotated[Axis, Depends(axis_in_path)]
UploadDep = Annotated[Upload, Depends(upload_in_path)]
# The same in a request body.
RowIdField = Annotated[int, Field(ge=1, le=2**63 - 1)]
