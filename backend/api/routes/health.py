"""Liveness of the service and its database (behind the compose healthcheck)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from sqlalchemy import text

from backend import __version__
from backend.api.deps import DatabaseDep
from backend.api.schemas import HealthOut

router = APIRouter(tags=["health"])


@router.get(
    "/health",
    response_model=HealthOut,
    responses={503: {"model": HealthOut, "description": "the database does not answer"}},
)
def health(db: DatabaseDep) -> HealthOut | JSONResponse:
    try:
        with db.read() as session:
            session.execute(text("SELECT 1"))
    except Exception as exc:  # any database failure is reported, not raised
        body = HealthOut(status="degraded", version=__version__, database=f"error: {exc}")
        return JSONResponse(body.model_dump(), status_code=503)
    return HealthOut(status="ok", version=__version__, database="ok")
