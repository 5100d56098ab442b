"""Refuse requests whose ``Host`` header names no host this server answers to.

A DNS-rebinding page (``http://rebind.attacker.example:8000/``, its name re-pointed at
127.0.0.1 after the page loaded) is same-origin with its own name, so the browser lets it
read whatever this server answers, a ``--local-viewer`` server's data included. The one
thing it cannot change is the ``Host`` header: it carries the attacker's name. So requests
(and websockets) for a host not in ``AXISWATCH_ALLOWED_HOSTS`` get 400 before any route
runs (as Django's ``ALLOWED_HOSTS``). Starlette's ``TrustedHostMiddleware`` would do the
check, but answers a plain-text "Invalid host header"; this one answers in the API's error
shape, naming the host and the setting that admits it.
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Receive, Scope, Send

SETTING = "AXISWATCH_ALLOWED_HOSTS"


def host_name(header: str) -> str:
    """The name in a ``Host`` header, without the port: ``[::1]:8000`` -> ``::1``."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1 : header.find("]")] if "]" in header else header
    name, _, port = header.rpartition(":")
    return name if name and port.isdigit() and ":" not in name else header


def allowed(name: str, patterns: list[str]) -> bool:
    """``name`` matches one of ``patterns``: equal, ``*`` (any), or ``*.domain`` (a
    subdomain of ``domain``, not ``domain`` itself)."""
    for pattern in patterns:
        if pattern == "*" or pattern == name:
            return True
        if pattern.startswith("*.") and name.endswith(pattern[1:]):
            return True
    return False


class AllowedHosts:
    """Pure ASGI middleware: 400 (HTTP) or a refused handshake (websocket) for a ``Host``
    that is not allowed; everything else passes untouched."""

    def __init__(self, app: ASGIApp, *, hosts: list[str]) -> None:
        self.app = app
        self.hosts = [h.lower() for h in hosts]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        raw = dict(scope.get("headers") or []).get(b"host")
        header = raw.decode("latin-1") if raw is not None else None
        if header is not None and allowed(host_name(header), self.hosts):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})  # before accept: a 403
            return
        message = (
            "request without a Host header refused"
            if header is None
            else f"Host {header[:200]!r} is not a name of this server; to serve it, add "
            f"{host_name(header)[:200]!r} to {SETTING}"
        )
        body = json.dumps({"detail": message, "field": None}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 400,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})
