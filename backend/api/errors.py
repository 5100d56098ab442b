"""Every error leaves the API as ``{"detail": <message>, "field": <name or null>}``."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException

from backend.errors import NotFoundError
from backend.ingest.errors import IngestError
from backend.services.axis_specs import MachineError
from backend.services.uploads import UploadError
from backend.storage.spool import SpoolError


def error_body(
    status_code: int, message: str, field: str | None = None, **extra: object
) -> JSONResponse:
    return JSONResponse({"detail": message, "field": field, **extra}, status_code=status_code)


def install(app: FastAPI) -> None:
    @app.exception_handler(UploadError)
    async def _rejected(_: Request, exc: UploadError) -> JSONResponse:
        return error_body(exc.status_code, exc.message, exc.field, **exc.extra)

    @app.exception_handler(MachineError)
    async def _machine(_: Request, exc: MachineError) -> JSONResponse:
        return error_body(exc.status_code, exc.message, exc.field)

    @app.exception_handler(SpoolError)
    async def _spool(_: Request, exc: SpoolError) -> JSONResponse:
        return error_body(exc.status_code, exc.message, exc.field)

    @app.exception_handler(IngestError)
    async def _ingest(_: Request, exc: IngestError) -> JSONResponse:
        return error_body(exc.status_code, exc.message, exc.field)

    @app.exception_handler(NotFoundError)
    async def _not_found(_: Request, exc: NotFoundError) -> JSONResponse:
        return error_body(404, exc.message, exc.field)

    @app.exception_handler(HTTPException)
    async def _http(_: Request, exc: HTTPException) -> JSONResponse:
        response = error_body(exc.status_code, str(exc.detail))
        for name, value in (exc.headers or {}).items():  # e.g. Retry-After, WWW-Authenticate
            response.headers[name] = value
        return response

    @app.exception_handler(OperationalError)
    async def _database_busy(_: Request, exc: OperationalError) -> JSONResponse:
        # Another process (an admin command, a backup) held the database past the busy
        # timeout: a temporary condition, so say when to come back. Anything else is a bug.
        if "locked" not in str(exc.orig) and "busy" not in str(exc.orig):
            raise exc
        response = error_body(503, "the database is busy; retry shortly")
        response.headers["Retry-After"] = "2"
        return response

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid request"}
        loc = [str(part) for part in first.get("loc", ()) if part not in ("body", "query", "path")]
        field = loc[-1] if loc else None
        where = f"{field}: " if field else ""
        return JSONResponse(
            {
                "detail": f"{where}{first.get('msg')}",
                "field": field,
                "errors": jsonable_encoder(exc.errors(), custom_encoder={Exception: str}),
            },
            status_code=422,
        )
