"""The FastAPI app factory. Nothing is built at import time."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI
from fastapi.staticfiles import StaticFiles

from backend import __version__, demo, migrations
from backend.api import errors
from backend.api.routes import frontend, health, machines, uploads
from backend.db import Database
from backend.settings import Settings, get_settings
from backend.storage import spool

log = logging.getLogger("axiswatch")


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app for ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    db = Database(settings.resolved_database_url, busy_timeout_ms=settings.sqlite_busy_timeout_ms)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        migrations.upgrade(db.engine)
        swept = spool.sweep(settings.spool_dir)
        if swept:
            log.warning("removed %d unacknowledged spool file(s) left by an earlier run", swept)
        if settings.demo:
            demo.install(db, settings)
        log.info("AxisWatch %s ready, database %s", __version__, _redacted(db.url))
        yield
        db.dispose()

    app = FastAPI(
        title="AxisWatch",
        version=__version__,
        description="Condition monitoring for CNC feed drives: model-referenced and AE.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.db = db
    errors.install(app)

    api = APIRouter(prefix="/api/v1")
    api.include_router(health.router)
    api.include_router(machines.router)
    api.include_router(uploads.router)
    app.include_router(api)
    app.include_router(frontend.router)
    app.mount("/static", StaticFiles(directory=frontend.FRONTEND_DIR), name="static")
    return app


def _redacted(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://***@{rest.split('@', 1)[1]}"
    return url
