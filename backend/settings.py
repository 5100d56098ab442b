"""Runtime settings, read from ``AXISWATCH_*`` environment variables.

One pydantic-settings class; :func:`get_settings` builds it when asked, never at import.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

MiB = 1024 * 1024
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")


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
    # Slow senders (backend/api/admission.py BodyPace): a request body must bring at least
    # upload_min_rate_bytes_s on average over every upload_rate_window_s the server waits
    # for it, and be whole upload_deadline_s after its first byte was read, or it is cut off
    # (408) and its upload slot freed. Chosen: 8 KiB/s is 64 kbit/s, a tenth of a congested
    # plant Wi-Fi or VPN link (~1 Mbit/s), yet 16 slots held at that rate cost an attacker
    # 128 KiB/s where a trickle cost 16 B/s; a 10 s window outlasts TCP's retransmission
    # back-off after a lost packet (1 s, 2 s, 4 s), so a lossy link is not a cut-off; 30 min
    # lets the largest body (max_upload_bytes, 2 GiB) arrive at 1.2 MB/s (10 Mbit/s Ethernet).
    upload_min_rate_bytes_s: int = Field(8 * 1024, ge=0)
    upload_rate_window_s: float = Field(10.0, gt=0)
    upload_deadline_s: float = Field(1800.0, gt=0)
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
    # Reverse proxies whose X-Forwarded-For/-Proto are believed (comma-separated IPs or
    # CIDRs, e.g. "172.30.250.2"). Empty (chosen): no proxy headers at all, because anyone
    # who can reach the port could otherwise pick the client address the login rate limit
    # counts by (uvicorn's own default trusts 127.0.0.1, i.e. every local process).
    trusted_proxies: str = ""
    # Host header names accepted (comma-separated; "*.example.org" for subdomains, "*" for
    # any). Empty (chosen): the bind address only. localhost, 127.0.0.1 and ::1 are always
    # accepted: a DNS-rebinding page sends its own domain name, never a loopback name, and
    # container healthchecks and the 3D view's proxy use them (backend/api/hosts.py).
    allowed_hosts: str = ""

    # Plant deployments: a message queue (redis://host:6379/0 or amqp://user:pw@host/vhost)
    # and `axiswatch worker` processes instead of the in-process runner; needs PostgreSQL.
    queue_url: str | None = None
    queue_namespace: str = "axiswatch"
    # /metrics: open to loopback clients; others need "Authorization: Bearer <token>".
    metrics_token: str | None = None
    # "json": one JSON object per log line, with the request id (the plant profile sets it).
    log_format: Literal["text", "json"] = "text"

    @field_validator("trusted_proxies")
    @classmethod
    def _addresses_only(cls, value: str) -> str:
        # uvicorn would take a misspelt entry as a literal that never matches: say so here.
        for item in _split(value):
            try:
                ipaddress.ip_network(item, strict=False)
            except ValueError:
                raise ValueError(
                    f"AXISWATCH_TRUSTED_PROXIES: {item!r} is not an IP address or CIDR network "
                    "(host names are not resolved)"
                ) from None
        return value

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
    def trusted_proxy_list(self) -> list[str]:
        return _split(self.trusted_proxies)

    @property
    def allowed_host_list(self) -> list[str]:
        """Host names requests may carry: the configured ones (default: the bind address)
        and the loopback names."""
        configured = _split(self.allowed_hosts) or [self.host]
        return list(dict.fromkeys([*(h.lower() for h in configured), *LOOPBACK_HOSTS]))

    @property
    def spool_dir(self) -> Path:
        return self.data_dir / "spool"


def _split(value: str) -> list[str]:
    return [item.strip() for item in value.split(",") if item.strip()]


def get_settings(**overrides: object) -> Settings:
    """Build settings from the environment, with explicit overrides taking precedence."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})  # type: ignore[arg-type]
