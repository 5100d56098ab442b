"""Security headers on every response.

The dashboard's CSP allows scripts from this origin only — no inline script. Plotly's
WebGL traces (regl) compile their draw calls with ``new Function``, so ``'unsafe-eval'``
is allowed; styles may be inline (Plotly sets style attributes). viser's one-file client
is an inline bootstrap script: its route allows exactly that script by its SHA-256, and so
does Swagger UI's configuration script on /docs (``csp_with_script_sources``; a route's own
CSP header wins over the default below).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable

from fastapi import FastAPI, Request, Response

CSP = "; ".join(
    [
        "default-src 'self'",
        "script-src 'self' 'unsafe-eval'",
        "style-src 'self' 'unsafe-inline'",
        "img-src 'self' data: blob:",
        "font-src 'self' data:",
        "connect-src 'self'",
        "worker-src 'self' blob:",
        "frame-src 'self'",
        "frame-ancestors 'self'",
        "object-src 'none'",
        "base-uri 'self'",
        "form-action 'self'",
    ]
)
HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "SAMEORIGIN",
    "Referrer-Policy": "same-origin",
    "Cross-Origin-Opener-Policy": "same-origin",
}


def csp_with_script_sources(*sources: str) -> str:
    """The dashboard's CSP with ``sources`` (e.g. ``'sha256-...'``) added to script-src, for
    one route's response (the API docs' inline configuration script), not the whole app."""
    if not sources:
        raise ValueError("name at least one script source to add")
    base = "script-src 'self' 'unsafe-eval'"
    return CSP.replace(base, " ".join((base, *sources)))


def install(app: FastAPI) -> None:
    @app.middleware("http")
    async def _headers(
        request: Request, call_next: Callable[[Request], Awaitable[Response]]
    ) -> Response:
        response = await call_next(request)
        response.headers.setdefault("Content-Security-Policy", CSP)
        for name, value in HEADERS.items():
            response.headers.setdefault(name, value)
        return response
