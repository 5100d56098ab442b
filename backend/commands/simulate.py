"""``axiswatch simulate``: run a named scenario of the drive model and write a CSV."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from backend import units
from sim_core.machines import axes_for

PROFILES = ("step", "ramp", "trapezoid", "sine", "triangle")
AXES = ("X", "Y1", "Y2", "Y", "Z", "B", "C")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate an axis of the GEISS machine and write the signals as CSV",
        description="Columns carry their unit in the header (t_s, x_ref_mm, x_mm, "
        "following_error_um, i_q_A, ...). --axis Y runs the coupled gantry Y1/Y2.",
    )
    p.add_argument("--axis", required=True, choices=AXES)
    p.add_argument("--profile", required=True, choices=PROFILES)
    to = p.add_mutually_exclusive_group()
    to.add_argument("--to-mm", type=float, help="end position / amplitude, mm (linear axes)")
    to.add_argument("--to-deg", type=float, help="end position / amplitude, deg (B, C)")
    p.add_argument(
        "--feed-mm-min", type=float, default=None, help="feed, mm/min (deg/min for B, C)"
    )
    p.add_argument("--duration-s", type=float, default=None, help="simulated time, s")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a model parameter by its documented name (SI), e.g. "
        "kv=40 or speed_feedforward=1; repeatable; --list-parameters shows them",
    )
    p.add_argument(
        "--list-parameters",
        action="store_true",
        help="print the parameter names of --axis with values and units, then exit",
    )
    p.add_argument(
        "--max-points", type=int, default=None, help="decimate the CSV to at most this many rows"
    )
    p.add_argument("--out", type=Path, help="CSV file to write")
    p.set_defaults(func=run)


def parse_overrides(items: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--set {item!r}: expected NAME=VALUE")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--set {item!r}: {value!r} is not a number") from None
    return out


def run(args: argparse.Namespace) -> int:
    import sim_core

    if args.list_parameters:
        for name, (value, unit, doc) in sim_core.parameter_names(args.axis).items():
            print(f"{name:28s} {value:14.6g} {unit:10s} {doc}")
        return 0
    if args.out is None:
        print("axiswatch simulate: --out FILE.csv is required", file=sys.stderr)
        return 2
    rotary = args.axis in ("B", "C")
    if rotary and args.to_mm is not None:
        print(f"axiswatch simulate: axis {args.axis} is rotary: use --to-deg", file=sys.stderr)
        return 2
    if not rotary and args.to_deg is not None:
        print(f"axiswatch simulate: axis {args.axis} is linear: use --to-mm", file=sys.stderr)
        return 2
    target = None
    if args.to_mm is not None:
        target = args.to_mm * 1e-3
    elif args.to_deg is not None:
        target = math.radians(args.to_deg)
    try:
        overrides = parse_overrides(args.set)
        print(f"simulating {args.axis} {args.profile} ...", file=sys.stderr, flush=True)
        started = time.perf_counter()
        result = sim_core.run_scenario(
            args.axis,
            args.profile,
            target=target,
            speed=units.feed_si(args.feed_mm_min, axes_for(args.axis)[0].kind),
            duration_s=args.duration_s,
            overrides=overrides,
        )
        wall = time.perf_counter() - started
        columns = result.columns(max_points=args.max_points)
    except (ValueError, sim_core.SimulationError) as exc:
        print(f"axiswatch simulate: {exc}", file=sys.stderr)
        return 2
    write_csv(args.out, columns)
    simulated = float(result.t[-1] - result.t[0])
    print(
        f"wrote {args.out} ({len(columns['t_s'])} rows, {len(columns)} columns); "
        f"{simulated:.3f} s simulated in {wall:.2f} s wall",
        file=sys.stderr,
    )
    return 0


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
