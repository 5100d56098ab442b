"""``axiswatch agent``: watch a folder and upload every new complete file once."""

from __future__ import annotations

import argparse
import logging
import re
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

from backend.commands.upload import add_metadata_arguments, metadata_fields


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "agent",
        help="watch a folder and upload each new complete file once",
        description="Watch a folder (polling), wait until each new file stops changing, "
        "queue it durably and upload it once; retry with backoff while the server is "
        "unreachable; a file the server rejects (4xx) is logged and not retried.",
    )
    add_metadata_arguments(p)
    p.add_argument("--watch", type=Path, required=True, help="the folder to watch")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--axis", default=None, help="axis name for every file, e.g. Y1")
    which.add_argument(
        "--axis-from-name",
        default=None,
        metavar="PATTERN",
        help="regex searched in each file name, with a named group 'axis' and optionally "
        "'direction' (+/-/pos/neg) and 'feed' (mm/min), e.g. '(?P<axis>Y1|Y2|X|Z|B|C)_'",
    )
    p.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="where the durable queue lives (default WATCH/.axiswatch-agent)",
    )
    p.add_argument(
        "--settle-s",
        type=float,
        default=5.0,
        help="a file is complete when unchanged this long (s, default 5)",
    )
    p.add_argument("--poll-s", type=float, default=1.0, help="scan interval (s, default 1)")
    p.add_argument("--recursive", action="store_true", help="watch sub-folders too")
    p.add_argument(
        "--backoff-max-s", type=float, default=60.0, help="longest retry wait (s, default 60)"
    )
    p.add_argument("--timeout-s", type=float, default=300.0, help="per-request timeout (s)")
    p.add_argument(
        "--once",
        action="store_true",
        help="exit when every file present is uploaded or rejected (for cron and tests)",
    )
    p.add_argument("--status", action="store_true", help="print the queue and exit")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from backend.agent.agent import Agent, AgentConfig, Backoff
    from backend.agent.queue import Queue, QueueLockedError

    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s %(message)s",
        stream=sys.stderr,
    )
    state_dir = args.state_dir or args.watch / ".axiswatch-agent"
    try:
        pattern = _name_pattern(args.axis_from_name)
        fields = metadata_fields(args)
        if not args.watch.is_dir():
            raise ValueError(f"--watch {args.watch} is not a folder")
        if not args.token_file.is_file():
            raise ValueError(f"--token-file {args.token_file} does not exist")
        queue = Queue(state_dir)
    except (ValueError, OSError, QueueLockedError) as exc:
        print(f"axiswatch agent: {exc}", file=sys.stderr)
        return 2
    with queue:
        if args.status:
            for e in queue.entries():
                status = e.status if e.status is not None else "-"
                print(f"{e.state:8} {status!s:4} {e.attempts:3} {e.path}  {e.message}")
            print(", ".join(f"{k} {v}" for k, v in sorted(queue.counts().items())) or "empty")
            return 0
        config = AgentConfig(
            url=args.url,
            token_file=args.token_file,
            watch=args.watch.resolve(),
            machine=args.machine,
            state_dir=state_dir,
            axis=args.axis,
            axis_from_name=pattern,
            extra_fields={k: v for k, v in fields.items() if k != "machine"},
            settle_s=args.settle_s,
            poll_s=args.poll_s,
            recursive=args.recursive,
            backoff=Backoff(max_s=args.backoff_max_s),
            timeout_s=args.timeout_s,
        )
        stop = threading.Event()

        def _stop(signum: int, _frame: FrameType | None) -> None:
            logging.getLogger("axiswatch.agent").info("signal %d: stopping", signum)
            stop.set()

        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
        agent = Agent(config, queue)
        try:
            agent.run(stop, once=args.once)
        finally:
            agent.close()
        counts = queue.counts()
        logging.getLogger("axiswatch.agent").info(
            "queue: %s", ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "empty"
        )
        return 0


def _name_pattern(text: str | None) -> re.Pattern[str] | None:
    if text is None:
        return None
    try:
        pattern = re.compile(text)
    except re.error as exc:
        raise ValueError(f"--axis-from-name is not a valid regex: {exc}") from None
    if "axis" not in pattern.groupindex:
        raise ValueError("--axis-from-name needs a named group 'axis', e.g. (?P<axis>Y1|Y2)_")
    return pattern
