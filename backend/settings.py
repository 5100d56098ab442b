"""Runtime settings, read from ``AXISWATCH_*`` environment variables.

One pydantic-settings class; :func:`get_settings` builds it when asked, never at import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

MiB = 1024 * 1024


class Settings(BaseSettings):
    """Everything an operator can configure.

    Each field maps to an environment variable with the ``AXISWATCH_`` prefix, e.g.
    ``AXISWATCH_DATA_DIR=/srv/axiswatch``.
    """

    model_config = SettingsConfigDict(env_prefix="AXISWATCH_", extra="ignore")

    environment: Literal["development", "production"] = "development"
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    data_dir: Path = Path("axiswatch-data")
    database_url: str | None = Field(
        None, description="SQLAlchemy URL; default: SQLite file axiswatch.db in data_dir"
    )
    demo: bool = False
    # With demo: also the generated demo uploads (off: only the GEISS machine, e.g. for tests).
    demo_uploads: bool = True
    # 2 GiB: a 10-million-sample float64 AE capture is 80 MB, an hour-long 2 ms trace
    # with ten signals ~100 MB of XML; the limit is a guard, not a size target.
    max_upload_bytes: int = Field(2048 * MiB, ge=1)
    # Chunk size of upload content rows: big enough that a 1 GB file is 1000 rows,
    # small enough that one row never weighs on memory.
    blob_chunk_bytes: int = Field(1 * MiB, ge=4096)
    sqlite_busy_timeout_ms: int = Field(10_000, ge=0)
    # Back-pressure: uploads being received at once, and jobs waiting, before new uploads
    # get 503 + Retry-After (chosen: 16 covers a plant's PCs; 5000 jobs ~ an hour of work).
    max_concurrent_uploads: int = Field(16, ge=1)
    # Of those, files over large_upload_bytes (chosen: 16 MiB, above a SINUMERIK trace or a
    # 10 MB capture) share max_large_uploads slots (chosen: 6, a third of the 20-uploader
    # load test, so small files always find a slot); a request waits its turn up to
    # upload_slot_wait_s (in arrival order) before its 503 (backend/api/admission.py).
    max_large_uploads: int = Field(6, ge=1)
    large_upload_bytes: int = Field(16 * MiB, ge=0)
    upload_slot_wait_s: float = Field(30.0, ge=0)
    max_queued_jobs: int = Field(5000, ge=1)
    # A client that sends nothing for this long is cut off (408): slow-client protection.
    upload_idle_timeout_s: float = Field(60.0, gt=0)
    # The 3D view: viser binds 127.0.0.1 on this port (0: the OS picks a free one; the port it
    # really got is logged) and the app proxies its websocket at /viser.
    viewer_enabled: bool = True
    viser_port: int = Field(0, ge=0, le=65535)

    # Sessions: idle timeout, absolute lifetime (chosen: a shift's length).
    session_idle_minutes: float = Field(30.0, gt=0)
    session_absolute_hours: float = Field(12.0, gt=0)
    # Login: attempts per client per minute, failures before a lockout, its length.
    login_rate_per_minute: int = Field(10, ge=1)
    login_max_failures: int = Field(5, ge=1)
    lockout_minutes: float = Field(15.0, gt=0)
    # Read-only viewer for requests from 127.0.0.1 without a login (the README's first look).
    local_viewer: bool = False

    # Plant deployments: a message queue (redis://host:6379/0 or amqp://user:pw@host/vhost)
    # and `axiswatch worker` processes instead of the in-process runner; needs PostgreSQL.
    queue_url: str | None = None
    queue_namespace: str = "axiswatch"
    # /metrics: open to loopback clients; others need "Authorization: Bearer <token>".
    metrics_token: str | None = None
    # "json": one JSON object per log line, with the request id (the plant profile sets it).
    log_format: Literal["text", "json"] = "text"

    @model_validator(mode="after")
    def _refuse_unsafe_outside_development(self) -> Settings:
        if self.environment == "production" and self.local_viewer:
            # Behind a reverse proxy every request comes from 127.0.0.1.
            raise ValueError("AXISWATCH_LOCAL_VIEWER is refused in production")
        url = self.resolved_database_url
        if self.queue_url and url.startswith("sqlite"):
            raise ValueError(
                "AXISWATCH_QUEUE_URL needs AXISWATCH_DATABASE_URL on PostgreSQL: workers on "
                "other hosts share the database (SQLite is one file on one host)"
            )
        if self.environment == "production" and (":memory:" in url or url == "sqlite://"):
            raise ValueError(
                "AXISWATCH_DATABASE_URL points at an in-memory database: acknowledged "
                "uploads would be lost on restart; refused in production"
            )
        return self

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'axiswatch.db').resolve()}"

    @property
    def spool_dir(self) -> Path:
        return self.data_dir / "spool"


def get_settings(**overrides: object) -> Settings:
    """Build settings from the environment, with explicit overrides taking precedence."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})  # type: ignore[arg-type]
