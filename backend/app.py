"""The FastAPI app factory. Nothing is built at import time."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI

from backend import __version__, demo, migrations
from backend.api import compression, errors, security_headers
from backend.api.admission import BodyPace, UploadSlots
from backend.api.auth import RequireViewer
from backend.api.hosts import AllowedHosts
from backend.api.routes import (
    ae,
    alarms,
    audit,
    auth,
    axes,
    axis_health,
    docs,
    frontend,
    health,
    jobs,
    machines,
    simulate,
    uploads,
)
from backend.api.routes import viewer as viewer_routes
from backend.auth.ratelimit import RateLimiter
from backend.db import Database
from backend.jobs.runner import Handler, JobRunner
from backend.observability import metrics
from backend.observability import routes as operations
from backend.observability.logs import use_json
from backend.observability.requests import RequestMiddleware
from backend.services import uploads as uploads_service
from backend.settings import Settings, get_settings
from backend.storage import single_writer, spool
from backend.viewer import Viewer

log = logging.getLogger("axiswatch")


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app for ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    db = Database(settings.resolved_database_url, busy_timeout_ms=settings.sqlite_busy_timeout_ms)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if settings.log_format == "json":
            use_json()
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        lock = single_writer.claim(settings.data_dir) if db.url.startswith("sqlite") else None
        migrations.upgrade(db.engine)
        swept = spool.sweep(settings.spool_dir)
        if swept:
            log.warning("removed %d unacknowledged spool file(s) left by an earlier run", swept)
        if orphans := uploads_service.sweep_blobs(db):
            log.warning("removed %d unacknowledged blob file(s) left by an earlier run", orphans)
        if settings.demo:
            demo.install(db, settings)
        app.state.runner.start()
        if settings.viewer_enabled:
            app.state.viewer = Viewer(settings.data_dir / "recordings", port=settings.viser_port)
            app.state.viewer.start()
        log.info("AxisWatch %s ready, database %s", __version__, _redacted(db.url))
        yield
        if app.state.viewer is not None:
            app.state.viewer.stop()
            app.state.viewer = None
        app.state.runner.stop()
        db.dispose()
        if lock is not None:
            lock.close()

    app = FastAPI(
        title="AxisWatch",
        version=__version__,
        description="Condition monitoring for CNC feed drives: model-referenced and AE.",
        lifespan=lifespan,
        # /docs and /redoc come from routes/docs.py, with their assets from this app (no CDN).
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.db = db
    app.state.viewer = None
    app.state.upload_slots = UploadSlots(settings)
    broker_depth = None
    if settings.queue_url:  # plant mode: `axiswatch worker` processes run the jobs
        from backend.queue.broker import make_broker, queue_depth
        from backend.queue.dispatcher import QueueDispatcher

        broker = make_broker(settings.queue_url, settings.queue_namespace)
        app.state.runner = QueueDispatcher(db, broker)
        broker_depth = lambda: queue_depth(broker)  # noqa: E731
    else:
        app.state.runner = JobRunner(db, job_handlers(), warm_up=warm_up)
    app.state.metrics_registry = metrics.app_registry(db, broker_depth)
    errors.install(app)

    app.state.login_limiter = RateLimiter(settings.login_rate_per_minute, window_s=60.0)
    # Inside the security headers' BaseHTTPMiddleware, whose task group would wrap the 408
    # that BodyPace raises from receive() in an ExceptionGroup.
    app.add_middleware(
        BodyPace,
        min_rate_bytes_s=settings.upload_min_rate_bytes_s,
        window_s=settings.upload_rate_window_s,
        deadline_s=settings.upload_deadline_s,
    )
    # Inside the security headers too: their BaseHTTPMiddleware streams every body, which
    # would hide a small response's size from the gzip threshold.
    compression.install(app)
    security_headers.install(app)
    app.add_middleware(AllowedHosts, hosts=settings.allowed_host_list)  # before any work
    # Added last, so outermost: the request id covers every other middleware's responses.
    app.add_middleware(RequestMiddleware, access_log=settings.log_format == "json")

    api = APIRouter(prefix="/api/v1")
    # Open: liveness and logging in. Uploads declare their roles per route.
    api.include_router(health.router)
    api.include_router(auth.router)
    api.include_router(uploads.router)
    # Everything else needs a viewer at least; mutating routes ask for more themselves.
    for module in (machines, jobs, axes, simulate, ae, axis_health, alarms, viewer_routes, audit):
        api.include_router(module.router, dependencies=[RequireViewer])
    app.include_router(api)
    app.include_router(operations.router)
    app.include_router(docs.router)
    app.include_router(viewer_routes.client_router)
    app.include_router(frontend.router)
    app.mount("/static", frontend.static_files(), name="static")
    return app


def job_handlers() -> dict[str, Handler]:
    """Job kind -> handler. Imported here so the science loads once, at start."""
    from backend.services.pipeline import HANDLERS

    return HANDLERS


def warm_up() -> None:
    import sim_core
    import sim_core.ae

    sim_core.warm_up()
    sim_core.ae.warm_up()
    import backend.ingest.ae_sandbox
    import backend.services.ae_features_child  # noqa: F401  (names itself)
    from backend import child_processes

    child_processes.start()  # its start (imports, kernels) would otherwise delay the first upload


def _redacted(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://***@{rest.split('@', 1)[1]}"
    return url
