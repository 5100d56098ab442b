"""Request dependencies shared by the routers."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from pydantic import Field
from sqlalchemy.orm import Session

from backend.db import Database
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
# The same in a request body.
RowIdField = Annotated[int, Field(ge=1, le=2**63 - 1)]
