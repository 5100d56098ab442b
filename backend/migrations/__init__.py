"""Alembic migrations; :func:`upgrade` runs them on an engine."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, text

HERE = Path(__file__).resolve().parent

# Advisory lock on PostgreSQL: the job locks' namespace "AW" (backend/queue/leases.py) with
# key 0, which is no job id.
_LOCK = text("SELECT pg_advisory_lock(16727, 0)")
_UNLOCK = text("SELECT pg_advisory_unlock(16727, 0)")


def alembic_config() -> Config:
    config = Config()
    config.set_main_option("script_location", str(HERE))
    return config


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Bring the database schema to ``revision`` (default: the newest)."""
    config = alembic_config()
    with engine.connect() as connection:
        # Several app replicas start at once: one migrates, the others wait, then find head.
        locked = connection.dialect.name == "postgresql"
        if locked:
            connection.execute(_LOCK)
            connection.commit()
        try:
            config.attributes["connection"] = connection
            command.upgrade(config, revision)
            connection.commit()
        finally:
            if locked:
                connection.rollback()
                connection.execute(_UNLOCK)
                connection.commit()
