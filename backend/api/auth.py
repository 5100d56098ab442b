"""Who is calling: session cookie, Bearer token, or (if enabled) the local viewer.

Every route declares the role it needs with one of the ``Require*`` dependencies; a
request without valid credentials gets 401, one with too small a role 403. State-changing
requests from a browser session must carry the session's CSRF token in ``X-CSRF-Token``
(and, when the browser sends an ``Origin``, come from this origin).
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import timedelta
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Depends, HTTPException, Request
from starlette.requests import HTTPConnection

from backend.auth.credentials import session_row, token_row
from backend.auth.roles import Principal, Role
from backend.db import Database
from backend.models import utcnow
from backend.settings import Settings

SESSION_COOKIE = "axiswatch_session"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
TOUCH_EVERY = timedelta(seconds=60)  # last-seen writes at most once a minute per session


def authenticate(request: HTTPConnection) -> Principal | None:
    """Resolve the caller, or None when the request carries no valid credentials."""
    db: Database = request.app.state.db
    settings: Settings = request.app.state.settings
    header = request.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        with db.read() as session:
            row = token_row(session, header[7:].strip())
            if row is None:
                return None
            principal = Principal(
                "token",
                row.name or row.prefix,
                row.role,  # type: ignore[arg-type]
                tuple(row.machines) if row.machines else None,
            )
            token_id, stale = (
                row.id,
                row.last_used_at is None or row.last_used_at + TOUCH_EVERY <= utcnow(),
            )
        if stale:
            _touch_token(db, token_id)
        return principal
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        idle = timedelta(minutes=settings.session_idle_minutes)
        with db.read() as session:
            srow = session_row(session, cookie, idle=idle)
            found = (
                None
                if srow is None
                else (
                    Principal(
                        "session",
                        srow.user.username,
                        srow.user.role,  # type: ignore[arg-type]
                        csrf=srow.csrf_token,
                    ),
                    srow.id,
                    srow.last_seen_at + TOUCH_EVERY <= utcnow(),
                )
            )
        if found is not None:
            principal, session_id, stale = found
            if stale:
                _touch_session(db, session_id)
            return principal
    client = request.client.host if request.client else ""
    if settings.local_viewer and client in ("127.0.0.1", "::1"):
        return Principal("local", "local viewer", "viewer")
    return None


def _touch_token(db: Database, token_id: int) -> None:
    from backend.models import ApiToken

    with db.write() as session:
        row = session.get(ApiToken, token_id)
        if row is not None:
            row.last_used_at = utcnow()


def _touch_session(db: Database, session_id: int) -> None:
    from backend.models import UserSession

    with db.write() as session:
        row = session.get(UserSession, session_id)
        if row is not None:
            row.last_seen_at = utcnow()


def check_csrf(request: Request, principal: Principal) -> None:
    if principal.kind != "session" or request.method in SAFE_METHODS:
        return
    origin = request.headers.get("origin")
    if origin and urlsplit(origin).netloc != request.headers.get("host", ""):
        raise HTTPException(403, f"cross-site request refused (Origin {origin})")
    if request.headers.get(CSRF_HEADER) != principal.csrf:
        raise HTTPException(403, "missing or wrong X-CSRF-Token header for this session")


def require(role: Role) -> Callable[[Request], Principal]:
    """A dependency: the caller, who must hold ``role`` (or a higher one)."""

    def dependency(request: Request) -> Principal:
        principal = authenticate(request)
        if principal is None:
            raise HTTPException(
                401, "log in (POST /api/v1/auth/login) or send 'Authorization: Bearer <token>'"
            )
        if not principal.at_least(role):
            raise HTTPException(403, f"this needs the {role} role; you are {principal.role}")
        check_csrf(request, principal)
        request.state.principal = principal
        return principal

    return dependency


def require_uploader(request: Request) -> Principal:
    """Uploads: machine tokens (role uploader, checked per machine later) or engineers."""
    principal = authenticate(request)
    if principal is None:
        raise HTTPException(401, "send 'Authorization: Bearer <token>' or log in")
    if principal.role != "uploader" and not principal.at_least("engineer"):
        raise HTTPException(
            403, f"uploading needs an uploader token or the engineer role; you are {principal.role}"
        )
    check_csrf(request, principal)
    request.state.principal = principal
    return principal


Viewer = Annotated[Principal, Depends(require("viewer"))]
Engineer = Annotated[Principal, Depends(require("engineer"))]
Admin = Annotated[Principal, Depends(require("admin"))]
Uploader = Annotated[Principal, Depends(require_uploader)]
RequireViewer = Depends(require("viewer"))
RequireEngineer = Depends(require("engineer"))
RequireAdmin = Depends(require("admin"))
