"""``axiswatch upload FILE ...``: one-off uploads with progress and the server's verdict."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def add_metadata_arguments(p: argparse.ArgumentParser) -> None:
    """Server, credentials and upload metadata, shared by ``upload`` and ``agent``."""
    p.add_argument("--url", required=True, help="AxisWatch server, e.g. http://axiswatch:8000")
    p.add_argument(
        "--token-file",
        type=Path,
        required=True,
        help="file holding the Bearer token (from `axiswatch token create --role uploader`)",
    )
    p.add_argument("--machine", required=True, help="machine name on the server, e.g. GEISS")
    p.add_argument("--sample-rate-hz", type=float, default=None, help="AE sample rate (Hz)")
    p.add_argument("--label", default=None, help="free-text label stored with each upload")
    p.add_argument(
        "--axis-map", default=None, help="file axis to machine axis, e.g. '7=C' or 'X1=X,Y1=Y'"
    )
    p.add_argument(
        "--columns",
        default=None,
        help="CSV traces: KIND[@AXIS]=COLUMN[:UNIT],... e.g. "
        "'position_setpoint=X1_CommandPosition:mm,position_actual=X1_ActualPosition:mm'",
    )
    p.add_argument("--units", default=None, help="CSV traces: COLUMN=UNIT,... e.g. 'pos=mm'")
    p.add_argument(
        "--sample-period-s", type=float, default=None, help="CSV traces without a time column"
    )
    p.add_argument(
        "--field",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an extra form field (e.g. units=..., threshold_v=0.01); repeatable",
    )


def metadata_fields(args: argparse.Namespace) -> dict[str, str]:
    """The form fields common to every file of this run (``machine`` included)."""
    fields = {"machine": args.machine}
    for item in args.field:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--field wants NAME=VALUE, got {item!r}")
        fields[name.strip()] = value
    if args.sample_rate_hz is not None:
        fields["sample_rate_hz"] = f"{args.sample_rate_hz:g}"
    if args.sample_period_s is not None:
        fields["sample_period_s"] = f"{args.sample_period_s:g}"
    for name in ("axis_map", "columns", "units"):
        if value := getattr(args, name):
            fields[name] = value
    if args.label:
        fields["label"] = args.label
    return fields


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upload",
        help="upload files once (with progress); exit 1 if any was rejected",
        description="Upload files to an AxisWatch server. Each file is sent with a stable "
        "Idempotency-Key, so retrying (by hand or after a network error) stores it once.",
    )
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    add_metadata_arguments(p)
    p.add_argument("--axis", default=None, help="axis name, e.g. Y1")
    p.add_argument("--direction", choices=["+", "-"], default=None, help="travel direction")
    p.add_argument("--feed-mm-min", type=float, default=None, help="feed rate (mm/min)")
    p.add_argument(
        "--retries",
        type=int,
        default=5,
        help="attempts per file while the server is unreachable or busy (default 5)",
    )
    p.add_argument("--timeout-s", type=float, default=300.0, help="per-request timeout (s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import httpx

    from backend.agent.agent import Backoff
    from backend.agent.client import file_sha256, idempotency_key, read_token, send_file
    from backend.agent.progress import ProgressLine

    try:
        fields = metadata_fields(args)
        token = read_token(args.token_file)
    except (OSError, ValueError) as exc:
        print(f"axiswatch upload: {exc}", file=sys.stderr)
        return 2
    if args.axis:
        fields["axis"] = args.axis
    if args.direction:
        fields["direction"] = args.direction
    if args.feed_mm_min is not None:
        fields["feed_mm_min"] = f"{args.feed_mm_min:g}"
    backoff = Backoff(base_s=1.0, max_s=30.0)
    failed = 0
    with httpx.Client(timeout=httpx.Timeout(args.timeout_s, connect=10.0)) as client:
        for path in args.files:
            if not path.is_file():
                print(f"{path}: not a file", file=sys.stderr)
                failed += 1
                continue
            key = idempotency_key(file_sha256(path), fields)
            for attempt in range(1, max(args.retries, 1) + 1):
                outcome = send_file(
                    client,
                    args.url,
                    path,
                    fields,
                    token=token,
                    key=key,
                    progress=ProgressLine(path.name),
                )
                if (
                    outcome.kind != "retry"
                    or attempt == args.retries
                    or outcome.status in (401, 403)
                ):
                    break  # a refused token is not fixed by waiting: say so at once
                delay = backoff.delay(attempt, outcome.retry_after_s)
                print(
                    f"{path}: {outcome.status or 'no answer'}: {outcome.message}; "
                    f"retry {attempt}/{args.retries - 1} in {delay:.1f} s",
                    file=sys.stderr,
                )
                time.sleep(delay)
            if outcome.kind == "stored":
                what = "stored" if outcome.created else "already stored"
                print(
                    f"{path}: {what} as upload {outcome.upload_id} "
                    f"({outcome.body.get('kind')}, {outcome.body.get('status')}, "
                    f"sha256 {outcome.sha256})"
                )
            else:
                failed += 1
                verdict = "rejected" if outcome.kind == "rejected" else "not stored"
                status = outcome.status if outcome.status is not None else "no answer"
                print(f"{path}: {verdict} ({status}): {outcome.message}", file=sys.stderr)
    return 1 if failed else 0
