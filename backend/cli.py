"""The ``axiswatch`` command."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app
    from backend.settings import get_settings

    try:
        settings = get_settings(
            host=args.host, port=args.port, data_dir=args.data_dir, demo=args.demo or None
        )
    except ValueError as exc:
        print(f"axiswatch serve: invalid settings: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s")
    app = create_app(settings)
    print(
        f"AxisWatch dashboard: http://{settings.host}:{settings.port}/  "
        f"(data in {settings.data_dir.resolve()})",
        flush=True,
    )
    # One process, one worker: the embedded SQLite default has a single writer, and the
    # 3D viewer keeps its scene in this process.
    uvicorn.run(app, host=settings.host, port=settings.port, workers=1, log_level="info")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="axiswatch", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run the dashboard and API")
    serve.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=None, help="TCP port (default 8000)")
    serve.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        help="where the database lives (default ./axiswatch-data)",
    )
    serve.add_argument(
        "--demo", action="store_true", help="create the GEISS demo machine with labelled demo data"
    )
    serve.set_defaults(func=_serve)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
