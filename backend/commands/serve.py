"""``axiswatch serve``: the dashboard and API in one process."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from backend.settings import Settings


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the dashboard and API")
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="TCP port (default 8000)")
    p.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        help="where the database lives (default ./axiswatch-data)",
    )
    p.add_argument(
        "--demo", action="store_true", help="create the GEISS demo machine with labelled demo data"
    )
    p.add_argument(
        "--local-viewer",
        action="store_true",
        help="let requests from 127.0.0.1 read without a login (a read-only viewer, for a "
        "first look; refused in production)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app
    from backend.settings import get_settings

    try:
        settings = get_settings(
            host=args.host,
            port=args.port,
            data_dir=args.data_dir,
            demo=args.demo or None,
            local_viewer=args.local_viewer or None,
        )
    except ValueError as exc:
        print(f"axiswatch serve: invalid settings: {exc}", file=sys.stderr)
        return 2
    if settings.resolved_database_url.startswith("sqlite"):
        from backend.storage import single_writer

        try:  # the app holds this lock while it runs; refuse a second server up front
            single_writer.claim(settings.data_dir).close()
        except single_writer.DataDirBusyError as exc:
            print(f"axiswatch serve: {exc}", file=sys.stderr)
            return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s")
    from backend.observability.memory import return_freed_memory

    return_freed_memory()  # before any worker thread exists
    app = create_app(settings)
    print(
        f"AxisWatch dashboard: http://{settings.host}:{settings.port}/  "
        f"(data in {settings.data_dir.resolve()})",
        flush=True,
    )
    # One process, one worker: the embedded SQLite default has a single writer, and the
    # 3D viewer keeps its scene in this process.
    # On SIGTERM: stop accepting, let requests finish (30 s), then the job runner finishes its
    # job or leaves it 'processing', which the next start re-queues.
    if "FORWARDED_ALLOW_IPS" in os.environ:
        logging.getLogger("axiswatch").warning(
            "FORWARDED_ALLOW_IPS is ignored; name the reverse proxies in AXISWATCH_TRUSTED_PROXIES"
        )
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        workers=1,
        log_level="info",
        timeout_graceful_shutdown=30,
        timeout_keep_alive=15,
        **proxy_options(settings),
    )
    return 0


def proxy_options(settings: Settings) -> dict[str, Any]:
    """uvicorn's proxy-header options: believe X-Forwarded-For/-Proto only from
    ``AXISWATCH_TRUSTED_PROXIES``, and not at all when it is empty.

    uvicorn would otherwise trust 127.0.0.1 (or ``FORWARDED_ALLOW_IPS``): any local
    process, or a proxy that passes a client's own header on, could then name the client
    address the login rate limit counts by.
    """
    trusted = settings.trusted_proxy_list
    return {"proxy_headers": bool(trusted), "forwarded_allow_ips": trusted or []}
