"""``axiswatch worker``: run queued jobs from the message queue (plant deployments)."""

from __future__ import annotations

import argparse
import logging
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "worker",
        help="run processing jobs from the queue (needs AXISWATCH_QUEUE_URL and "
        "AXISWATCH_DATABASE_URL on PostgreSQL); any number, on any host",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="jobs run at once in this process (default 1: the work is CPU-bound, run one "
        "worker process per core instead)",
    )
    p.add_argument("--name", default=None, help="worker name in job messages (default host:pid)")
    p.add_argument(
        "--metrics-port",
        type=int,
        default=None,
        help="serve this worker's Prometheus metrics (job durations) on this port",
    )
    p.add_argument("--metrics-host", default="127.0.0.1", help="bind address of --metrics-port")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from backend.queue import worker
    from backend.settings import get_settings

    try:
        settings = get_settings()
    except ValueError as exc:
        print(f"axiswatch worker: invalid settings: {exc}", file=sys.stderr)
        return 2
    if settings.log_format == "json":
        from backend.observability.logs import use_json

        logging.basicConfig(level=logging.INFO)
        use_json()
    else:
        logging.basicConfig(
            level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s"
        )
    if args.threads < 1:
        print("axiswatch worker: --threads must be at least 1", file=sys.stderr)
        return 2
    if args.metrics_port is not None:
        from prometheus_client import start_http_server

        start_http_server(args.metrics_port, addr=args.metrics_host)
    try:
        return worker.run(settings, threads=args.threads, name=args.name)
    except ValueError as exc:
        print(f"axiswatch worker: {exc}", file=sys.stderr)
        return 2
