"""API tokens and browser sessions: random secrets whose SHA-256 alone is stored."""

from __future__ import annotations

import hashlib
import secrets
from datetime import datetime, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import ApiToken, User, UserSession, utcnow

TOKEN_PREFIX = "aw_"
TOKEN_BYTES = 32  # 256 random bits (the issue asks >= 128)


def digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def new_token(
    session: Session, *, role: str, machines: list[str], name: str, expires_at: datetime | None
) -> tuple[ApiToken, str]:
    """A new API token row and the token itself (shown once, never stored)."""
    token = TOKEN_PREFIX + secrets.token_urlsafe(TOKEN_BYTES)
    row = ApiToken(
        name=name,
        token_hash=digest(token),
        prefix=token[:10],
        role=role,
        machines=machines,
        expires_at=expires_at,
    )
    session.add(row)
    session.flush()
    return row, token


def token_row(session: Session, token: str) -> ApiToken | None:
    """The live (not revoked, not expired) token row for a presented token."""
    row = session.scalar(select(ApiToken).where(ApiToken.token_hash == digest(token)))
    if row is None or row.revoked_at is not None:
        return None
    if row.expires_at is not None and row.expires_at <= utcnow():
        return None
    return row


def new_session(session: Session, user: User, *, absolute: timedelta) -> tuple[str, str]:
    """A browser session for ``user``: (cookie value, CSRF token)."""
    cookie = secrets.token_urlsafe(32)
    csrf = secrets.token_urlsafe(32)
    session.add(
        UserSession(
            token_hash=digest(cookie),
            user_id=user.id,
            csrf_token=csrf,
            expires_at=utcnow() + absolute,
        )
    )
    return cookie, csrf


def session_row(session: Session, cookie: str, *, idle: timedelta) -> UserSession | None:
    """The live session for a cookie: within its absolute expiry and idle timeout."""
    row = session.scalar(select(UserSession).where(UserSession.token_hash == digest(cookie)))
    now = utcnow()
    if row is None or row.expires_at <= now or row.last_seen_at + idle <= now:
        return None
    if row.user.disabled:
        return None
    return row
