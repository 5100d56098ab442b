"""Operations endpoints: liveness, readiness and ``/metrics``.

``GET /api/v1/health`` (the compose healthcheck, in :mod:`backend.api.routes.health`) stays
as it is. ``/live`` answers while the process serves requests; ``/ready`` also checks the
database and, in queue mode, the broker, so a load balancer sends traffic only where it can
be handled. ``/metrics`` is open to loopback clients (a Prometheus agent beside the app);
any other client needs ``Authorization: Bearer <AXISWATCH_METRICS_TOKEN>``, and without a
token configured it is refused (404, as if absent). The plant's reverse proxy never forwards
``/metrics``.
"""

from __future__ import annotations

import hmac
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from pydantic import BaseModel
from sqlalchemy import text

from backend import __version__

router = APIRouter(tags=["operations"])
LOOPBACK = {"127.0.0.1", "::1"}


@router.get("/api/v1/health/live")
def live() -> dict[str, str]:
    return {"status": "ok", "version": __version__}


class Readiness(BaseModel):
    """Whether this process can serve: ``ok`` with every check ``ok`` (or the in-process
    queue), else ``unavailable`` with a 503 and the failing check's error."""

    status: str
    version: str
    database: str
    queue: str


@router.get(
    "/api/v1/health/ready",
    response_model=Readiness,
    responses={503: {"model": Readiness, "description": "a check failed"}},
)
def ready(request: Request) -> JSONResponse:
    checks: dict[str, Any] = {}
    try:
        with request.app.state.db.read() as session:
            session.execute(text("SELECT 1"))
        checks["database"] = "ok"
    except Exception as exc:  # reported, not raised: that is the endpoint's job
        checks["database"] = f"error: {type(exc).__name__}: {exc}"
    check_queue = getattr(request.app.state.runner, "check", None)
    if check_queue is None:
        checks["queue"] = "in-process"
    else:
        try:
            check_queue()
            checks["queue"] = "ok"
        except Exception as exc:
            checks["queue"] = f"error: {type(exc).__name__}: {exc}"
    ok = all(v in ("ok", "in-process") for v in checks.values())
    return JSONResponse(
        {"status": "ok" if ok else "unavailable", "version": __version__, **checks},
        status_code=200 if ok else 503,
    )


@router.get("/metrics", include_in_schema=False)
def metrics(request: Request) -> Response:
    token = request.app.state.settings.metrics_token
    client = request.client.host if request.client else ""
    if client not in LOOPBACK:
        given = request.headers.get("authorization", "")
        if not token or not hmac.compare_digest(given.encode(), f"Bearer {token}".encode()):
            return JSONResponse({"detail": "Not Found"}, status_code=404)
    body = generate_latest(request.app.state.metrics_registry)
    return Response(body, media_type=CONTENT_TYPE_LATEST)
