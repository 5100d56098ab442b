"""Per-request id, latency metrics and one structured access log line per request.

``X-Request-ID`` from the client (or the reverse proxy) is kept when it is a sane token,
otherwise one is made; it is echoed on the response and attached to every log record
written while the request runs (:data:`request_id`).
"""

from __future__ import annotations

import logging
import re
import time
import uuid
from contextvars import ContextVar

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.observability import metrics

request_id: ContextVar[str | None] = ContextVar("axiswatch_request_id", default=None)
log = logging.getLogger("axiswatch.access")

_SANE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
_UPLOAD_PREFIX = "/api/v1/uploads"
_PARAM = re.compile(r"{(\w+)(?::\w+)?}")


class RequestMiddleware:
    """Pure ASGI middleware (streams bodies through; never buffers an upload)."""

    def __init__(self, app: ASGIApp, *, access_log: bool = False) -> None:
        self.app = app
        # Off with text logs (uvicorn already writes an access line); on with JSON logs.
        self.access_log = access_log

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        incoming = dict(scope.get("headers") or []).get(b"x-request-id", b"").decode("latin-1")
        rid = incoming if _SANE_ID.match(incoming) else uuid.uuid4().hex
        token = request_id.set(rid)
        started = time.perf_counter()
        status = 500
        counting = scope["method"] == "POST" and scope["path"].startswith(_UPLOAD_PREFIX)

        async def receive_counted() -> Message:
            message = await receive()
            if message["type"] == "http.request":
                metrics.UPLOAD_BYTES.inc(len(message.get("body", b"")))
            return message

        async def send_with_id(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
                message.setdefault("headers", [])
                message["headers"] = [
                    *message["headers"],
                    (b"x-request-id", rid.encode("latin-1")),
                ]
            await send(message)

        try:
            await self.app(scope, receive_counted if counting else receive, send_with_id)
        finally:
            elapsed = time.perf_counter() - started
            route = _route_template(scope)
            metrics.REQUEST_SECONDS.labels(scope["method"], route).observe(elapsed)
            metrics.REQUESTS.labels(scope["method"], route, str(status)).inc()
            if self.access_log:
                log.info(
                    "%s %s %d %.1f ms",
                    scope["method"],
                    scope["path"],
                    status,
                    1000 * elapsed,
                    extra={
                        "method": scope["method"],
                        "path": scope["path"],
                        "route": route,
                        "status": status,
                        "duration_ms": round(1000 * elapsed, 2),
                    },
                )
            request_id.reset(token)


def _route_template(scope: Scope) -> str:
    """The matched route's template (``/api/v1/uploads/{upload_id}``): bounded label values.

    FastAPI keeps included routers nested, so the route knows only its own part
    (``/uploads/{upload_id}``); the router prefixes are what the path has before it.
    """
    route = scope.get("route")
    template = getattr(route, "path", None)
    if not template:
        return "unmatched"
    params = scope.get("path_params") or {}
    rendered = _PARAM.sub(lambda m: str(params.get(m.group(1), "")), template)
    path = str(scope["path"])
    if rendered and path.endswith(rendered):
        return path[: len(path) - len(rendered)] + str(template)
    return str(template)
