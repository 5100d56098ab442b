"""Log in and out (browser sessions), who am I; users and API tokens (admin)."""

from __future__ import annotations

import math
import shlex
from datetime import datetime, timedelta
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import select

from backend.api.auth import SESSION_COOKIE, Admin, authenticate
from backend.api.deps import DatabaseDep, RowId, SettingsDep
from backend.auth import credentials, passwords
from backend.auth.roles import TOKEN_ROLES, USER_ROLES
from backend.models import ApiToken, User, UserSession, utcnow
from backend.settings import Settings

router = APIRouter(tags=["auth"])
GENERIC = "invalid username or password"


class LoginIn(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


class SessionOut(BaseModel):
    """A browser session started: who, and the CSRF token for state-changing requests."""

    username: str
    role: str
    csrf_token: str


class LoggedOut(BaseModel):
    logged_out: bool


class MeOut(BaseModel):
    """The caller: a user's session, an API token, or the local viewer."""

    name: str
    role: str
    kind: str = Field(description="session, token or local")
    machines: list[str] | None = Field(description="a token's machine scope; null: all")
    csrf_token: str | None = Field(description="a session's CSRF token, else null")


class UserOut(BaseModel):
    id: int
    username: str
    role: str
    disabled: bool = False
    created_at: datetime | None = None


class TokenOut(BaseModel):
    """An API token as listed (never the token itself: only its prefix)."""

    id: int
    name: str
    prefix: str
    role: str
    machines: list[str] | None
    created_at: datetime
    expires_at: datetime | None
    revoked_at: datetime | None
    last_used_at: datetime | None


class NewTokenOut(TokenOut):
    token: str = Field(description="the token: shown this once, stored only as a hash")


@router.post("/auth/login", response_model=SessionOut)
def login(body: LoginIn, request: Request, db: DatabaseDep, settings: SettingsDep) -> Response:
    """Start a browser session: an HttpOnly, SameSite=Strict cookie (Secure over TLS) and
    the CSRF token to send as ``X-CSRF-Token`` on state-changing requests."""
    client = request.client.host if request.client else "?"
    wait = request.app.state.login_limiter.hit(client)
    if wait is not None:
        raise HTTPException(
            429,
            f"too many login attempts; try again in {math.ceil(wait)} s",
            headers={"Retry-After": str(math.ceil(wait))},
        )
    with db.write() as session:
        user = session.scalar(select(User).where(User.username == body.username))
        now = utcnow()
        # Every refusal looks alike (401, one message, one Argon2 verification): a locked
        # account answered 423 at once, which told an outsider the name exists.
        locked = user is not None and user.locked_until is not None and user.locked_until > now
        ok = passwords.verify_password(user.password_hash if user else None, body.password)
        if user is None or locked or not ok or user.disabled:
            if user is not None and not locked:
                user.failed_logins += 1
                if user.failed_logins >= settings.login_max_failures:
                    user.locked_until = now + timedelta(minutes=settings.lockout_minutes)
                    user.failed_logins = 0
            failed = True
        else:
            failed = False
            user.failed_logins = 0
            absolute = timedelta(hours=settings.session_absolute_hours)
            cookie, csrf = credentials.new_session(session, user, absolute=absolute)
            name, role = user.username, user.role
    if failed:  # committed above: the failure count survives the 401
        raise HTTPException(
            401,
            f"{GENERIC} (after {settings.login_max_failures} failed logins an account is "
            f"locked for {settings.lockout_minutes:g} min)",
        )
    response = JSONResponse({"username": name, "role": role, "csrf_token": csrf})
    response.set_cookie(
        SESSION_COOKIE,
        cookie,
        max_age=int(absolute.total_seconds()),
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
        path="/",
    )
    return response


@router.post("/auth/logout", response_model=LoggedOut)
def logout(request: Request, db: DatabaseDep) -> Response:
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        with db.write() as session:
            row = session.scalar(
                select(UserSession).where(UserSession.token_hash == credentials.digest(cookie))
            )
            if row is not None:
                session.delete(row)
    response = JSONResponse({"logged_out": True})
    response.delete_cookie(SESSION_COOKIE, path="/")
    return response


@router.get("/auth/me", response_model=MeOut)
def me(request: Request) -> dict[str, Any]:
    """The caller (401 without credentials); a session also gets its CSRF token back."""
    principal = authenticate(request)
    if principal is None:
        raise HTTPException(401, "not logged in")
    return {
        "name": principal.name,
        "role": principal.role,
        "kind": principal.kind,
        "machines": list(principal.machines) if principal.machines else None,
        "csrf_token": principal.csrf,
    }


class AuthStatusOut(BaseModel):
    users_exist: bool = Field(description="at least one enabled user can log in")
    local_viewer: bool = Field(description="requests from 127.0.0.1 read without a login")
    first_user_command: str | None = Field(
        None,
        description="while no user exists: the command, run on the server, that creates the "
        "first one (it asks for the password)",
    )


@router.get("/auth/status", response_model=AuthStatusOut)
def auth_status(db: DatabaseDep, settings: SettingsDep) -> AuthStatusOut:
    """What the login page needs before anyone has logged in (open, like the login itself)."""
    with db.read() as session:
        exists = session.scalar(select(User.id).where(User.disabled.is_(False)).limit(1))
    return AuthStatusOut(
        users_exist=exists is not None,
        local_viewer=settings.local_viewer,
        first_user_command=None if exists is not None else first_user_command(settings),
    )


def first_user_command(settings: Settings) -> str:
    """``axiswatch user create`` (backend/commands/accounts.py) for this server's database:
    its data dir, unless the database is elsewhere (AXISWATCH_DATABASE_URL, which the
    command reads from the environment like the server)."""
    words = ["axiswatch", "user", "create"]
    if not settings.database_url:
        words += ["--data-dir", str(settings.data_dir.resolve())]
    words += ["--username", "admin", "--role", "admin"]
    return shlex.join(words)


class UserIn(BaseModel):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._@-]+$")
    password: str = Field(min_length=passwords.MIN_LENGTH, max_length=1024)
    role: str = Field(pattern="^(viewer|engineer|admin)$")


def create_user(db: Any, username: str, password: str, role: str) -> dict[str, Any]:
    if role not in USER_ROLES:
        raise ValueError(f"role must be one of {', '.join(USER_ROLES)}")
    with db.write() as session:
        if session.scalar(select(User).where(User.username == username)) is not None:
            raise ValueError(f"user {username!r} exists already")
        user = User(username=username, password_hash=passwords.hash_password(password), role=role)
        session.add(user)
        session.flush()
        return {"id": user.id, "username": user.username, "role": user.role}


@router.get("/users", response_model=list[UserOut])
def list_users(_: Admin, db: DatabaseDep) -> list[dict[str, Any]]:
    with db.read() as session:
        return [
            {
                "id": u.id,
                "username": u.username,
                "role": u.role,
                "disabled": u.disabled,
                "created_at": u.created_at,
            }
            for u in session.scalars(select(User))
        ]


@router.post("/users", status_code=201, response_model=UserOut, response_model_exclude_unset=True)
def add_user(body: UserIn, _: Admin, db: DatabaseDep) -> dict[str, Any]:
    try:
        return create_user(db, body.username, body.password, body.role)
    except ValueError as exc:
        raise HTTPException(409 if "exists" in str(exc) else 422, str(exc)) from exc


class TokenIn(BaseModel):
    role: str = Field("uploader", pattern="^(uploader|viewer|engineer|admin)$")
    machines: list[str] = Field(default_factory=list, description="scope (uploader); [] = all")
    name: str = Field("", max_length=128)
    expires_days: float | None = Field(365.0, gt=0, description="null: never")


def create_token(
    db: Any, role: str, machines: list[str], name: str, expires_days: float | None
) -> tuple[dict[str, Any], str]:
    if role not in TOKEN_ROLES:
        raise ValueError(f"role must be one of {', '.join(TOKEN_ROLES)}")
    expires = None if expires_days is None else utcnow() + timedelta(days=expires_days)
    with db.write() as session:
        row, token = credentials.new_token(
            session, role=role, machines=machines, name=name, expires_at=expires
        )
        return token_view(row), token


def token_view(t: ApiToken) -> dict[str, Any]:
    return {
        "id": t.id,
        "name": t.name,
        "prefix": t.prefix,
        "role": t.role,
        "machines": t.machines,
        "created_at": t.created_at,
        "expires_at": t.expires_at,
        "revoked_at": t.revoked_at,
        "last_used_at": t.last_used_at,
    }


@router.get("/tokens", response_model=list[TokenOut])
def list_tokens(_: Admin, db: DatabaseDep) -> list[dict[str, Any]]:
    with db.read() as session:
        return [token_view(t) for t in session.scalars(select(ApiToken).order_by(ApiToken.id))]


@router.post("/tokens", status_code=201, response_model=NewTokenOut)
def add_token(body: TokenIn, _: Admin, db: DatabaseDep) -> dict[str, Any]:
    """A new token; the response is the only time the token itself is shown."""
    view, token = create_token(db, body.role, body.machines, body.name, body.expires_days)
    return {**view, "token": token}


@router.delete("/tokens/{token_id}", response_model=TokenOut)
def revoke_token(token_id: RowId, _: Admin, db: DatabaseDep) -> dict[str, Any]:
    with db.write() as session:
        row = session.get(ApiToken, token_id)
        if row is None:
            raise HTTPException(404, f"token {token_id} not found")
        if row.revoked_at is None:
            row.revoked_at = utcnow()
        session.flush()
        return token_view(row)
