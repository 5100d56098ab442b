"""``axiswatch machine ...``: machines and axes on the data dir's database.

The same service functions as the API (:mod:`backend.services.machines`), each command one
write transaction. Beside a running server (it holds ``<data dir>/axiswatch.lock``) the
commands write as ``axiswatch user create`` does: a few rows, no checkpoints from this
process (:mod:`backend.storage.single_writer`); the server sees the change at once. With
no server running the command holds the lock itself while it writes, so none starts
half-way.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from backend.db import Database

PROG = "axiswatch machine"


def add_parser(sub: argparse._SubParsersAction) -> None:
    machine = sub.add_parser(
        "machine", help="machines and their axes (drive templates, machine data)"
    )
    msub = machine.add_subparsers(dest="machine_command", required=True)

    add = msub.add_parser(
        "add",
        help="create a machine with axes NAME:TEMPLATE (the kind follows the template)",
        description="Templates: ballscrew, belt-ballscrew, linear-motor, rotary-direct, "
        "rotary-geared (axiswatch machine templates lists them).",
    )
    add.add_argument("name", metavar="NAME")
    add.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="AXIS:TEMPLATE",
        help="an axis and its drive template, e.g. X:ballscrew (repeatable, in order)",
    )
    add.add_argument("--control", default="", help="e.g. 'SINUMERIK 840D sl'")
    add.add_argument("--description", default="")
    add.add_argument("--data-dir", type=Path, default=None)
    add.set_defaults(func=run_add)

    imp = msub.add_parser(
        "import",
        help="create a machine from a TOML file (name, description, control, [[axes]] "
        "tables: the API's POST /api/v1/machines document)",
    )
    imp.add_argument("file", type=Path, metavar="FILE.toml")
    imp.add_argument("--data-dir", type=Path, default=None)
    imp.set_defaults(func=run_import)

    show = msub.add_parser("show", help="a machine's axes, templates, travel and parameters")
    show.add_argument("name", metavar="NAME")
    show.add_argument("--data-dir", type=Path, default=None)
    show.set_defaults(func=run_show)

    md = msub.add_parser(
        "machine-data",
        help="apply a SINUMERIK machine-data file to an axis (values typed by a user stay)",
    )
    md.add_argument("name", metavar="NAME")
    md.add_argument("axis", metavar="AXIS")
    md.add_argument("file", type=Path, metavar="FILE")
    md.add_argument("--md-axis", default=None, help="the file's axis, e.g. AX7 (several axes)")
    md.add_argument("--data-dir", type=Path, default=None)
    md.set_defaults(func=run_machine_data)

    tpl = msub.add_parser("templates", help="the drive templates and their parameters")
    tpl.set_defaults(func=run_templates)


class CommandError(Exception):
    """A refusal to print as ``axiswatch machine <cmd>: <message>`` (exit code 2)."""


@contextmanager
def _database(data_dir: Path | None, out: IO[str]) -> Iterator[Database]:
    """The data dir's database, migrated; holds the writer lock unless a server does."""
    from backend import migrations
    from backend.db import Database
    from backend.settings import get_settings
    from backend.storage import single_writer

    try:
        settings = get_settings(data_dir=data_dir)
    except ValueError as exc:
        raise CommandError(f"invalid settings: {exc}") from None
    url = settings.resolved_database_url
    lock = None
    if url.startswith("sqlite"):
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        try:
            lock = single_writer.claim(settings.data_dir)
        except single_writer.DataDirBusyError:
            holder = _lock_holder(settings.data_dir)
            print(
                f"note: {holder} serves {settings.data_dir}; writing beside it without "
                "checkpoints, as 'axiswatch user create' does (it sees the change at once)",
                file=out,
            )
    db = Database(url, checkpoints=False)
    try:
        migrations.upgrade(db.engine)
        yield db
    finally:
        db.dispose()
        if lock is not None:
            lock.close()


def _lock_holder(data_dir: Path) -> str:
    try:
        text = (data_dir / "axiswatch.lock").read_text().strip()
    except OSError:
        text = ""
    return text or "another AxisWatch process"


def _run(command: str, data_dir: Path | None, action: Callable[[Database], str]) -> int:
    """Run ``action`` on the database; print its text, or the refusal (exit code 2)."""
    from sqlalchemy.exc import OperationalError

    from backend.services.axis_specs import MachineError

    try:
        with _database(data_dir, sys.stderr) as db:
            text = action(db)
    except MachineError as exc:
        where = f" ({exc.field})" if exc.field and exc.field not in exc.message else ""
        print(f"{PROG} {command}: {exc.message}{where}", file=sys.stderr)
        return 2
    except CommandError as exc:
        print(f"{PROG} {command}: {exc}", file=sys.stderr)
        return 2
    except OperationalError as exc:
        if "locked" not in str(exc.orig) and "busy" not in str(exc.orig):
            raise
        holder = _lock_holder(data_dir) if data_dir else "the server"
        print(
            f"{PROG} {command}: the database is busy ({holder} is writing to it); run the "
            "command again in a moment, or use the API of the running server",
            file=sys.stderr,
        )
        return 2
    print(text)
    return 0


def parse_axis_option(value: str) -> tuple[str, str]:
    """``X:ballscrew`` -> ``("X", "ballscrew")``."""
    name, sep, template = value.partition(":")
    if not sep or not name or not template:
        raise CommandError(
            f"--axis {value!r}: write AXIS:TEMPLATE, e.g. --axis X:ballscrew or "
            "--axis C:rotary-direct"
        )
    return name.strip(), template.strip()


def run_add(args: argparse.Namespace) -> int:
    from backend.services import machines as service

    try:
        axes = tuple(
            service.AxisSpec(name=name, drive=template)
            for name, template in map(parse_axis_option, args.axis)
        )
    except CommandError as exc:
        print(f"{PROG} add: {exc}", file=sys.stderr)
        return 2
    spec = service.MachineSpec(
        name=args.name, description=args.description, control=args.control, axes=axes
    )
    return _run("add", args.data_dir, lambda db: _create(db, spec))


def run_import(args: argparse.Namespace) -> int:
    try:
        spec = load_toml(args.file)
    except CommandError as exc:
        print(f"{PROG} import: {exc}", file=sys.stderr)
        return 2
    return _run("import", args.data_dir, lambda db: _create(db, spec))


def load_toml(path: Path) -> Any:
    """The machine document of a TOML file, checked as the API checks its JSON."""
    from pydantic import ValidationError

    from backend.api.schemas import MachineIn
    from backend.services import machines as service

    try:
        with path.open("rb") as f:
            doc = tomllib.load(f)
    except OSError as exc:
        raise CommandError(f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CommandError(f"{path} is not valid TOML: {exc}") from None
    try:
        body = MachineIn.model_validate(doc)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = "".join(
            f"[{p}]" if isinstance(p, int) else (f".{p}" if i else str(p))
            for i, p in enumerate(first["loc"])
        )
        raise CommandError(
            f"{path}: {where or 'document'}: {first['msg']} ({len(exc.errors())} problem(s); "
            "the document is the one POST /api/v1/machines takes: name, description, control, "
            "[[axes]] tables)"
        ) from None
    return service.MachineSpec(
        name=body.name,
        description=body.description,
        control=body.control,
        axes=tuple(service.AxisSpec(**a.model_dump()) for a in body.axes),
    )


def _create(db: Database, spec: Any) -> str:
    from backend.services import machines as service

    with db.write() as session:
        machine = service.create_machine(session, spec)
        axes = ", ".join(f"{a.name} ({a.template or a.kind})" for a in machine.axes) or "none"
        head = f"created machine {machine.name} with axes {axes}"
    return head + "\n\n" + _show(db, spec.name)


def run_show(args: argparse.Namespace) -> int:
    return _run("show", args.data_dir, lambda db: _show(db, args.name))


def run_machine_data(args: argparse.Namespace) -> int:
    from backend.services import machine_data

    def attach(db: Database) -> str:
        try:
            content = args.file.read_bytes()
        except OSError as exc:
            raise CommandError(f"cannot read {args.file}: {exc.strerror}") from None
        with db.write() as session:
            _, report = machine_data.attach_machine_data(
                session,
                args.name,
                args.axis,
                content,
                filename=args.file.name,
                md_axis=args.md_axis,
            )
        lines = [f"applied machine data of {report.md_axis or args.file.name} to {args.axis}:"]
        lines += [f"  {name} <- {source}" for name, source in report.applied.items()]
        if report.kept:
            lines.append(f"  kept (typed by a user): {', '.join(report.kept)}")
        if report.not_in_model:
            lines.append(
                f"  stored, not parameters of the full model: {', '.join(report.not_in_model)}"
            )
        lines.append(f"  travel {report.travel}")
        return "\n".join(lines) + "\n\n" + _show(db, args.name)

    return _run("machine-data", args.data_dir, attach)


def run_templates(args: argparse.Namespace) -> int:
    from sim_core import templates

    for t in templates.TEMPLATES.values():
        print(f"{t.name} ({t.kind}): {t.title}")
        for p in t.parameters:
            print(f"    {p.name:18s} {p.default:<12.6g} {p.unit:10s} {p.meaning}  [{p.source}]")
    return 0


def _show(db: Database, name: str) -> str:
    """A machine as a readable table: axes, then each axis's parameters with sources."""
    from backend.services import machines as service
    from backend.units import position_scale
    from sim_core import templates

    with db.read() as session:
        machine = service.find_machine(session, name)
        refs = service.reference_axis_ids(session, (a.id for a in machine.axes))
    title = f"{machine.name}" + (" (demo machine)" if machine.is_demo else "")
    lines = [title]
    if machine.control or machine.description:
        lines.append("  " + " - ".join(t for t in (machine.control, machine.description) if t))
    header = ("axis", "kind", "template / preset", "travel", "travel from", "reference", "role")
    rows = [header]
    for a in machine.axes:
        scale, unit = position_scale(a.kind)
        travel = (
            "unknown"
            if a.travel_min is None or a.travel_max is None
            else f"{a.travel_min * scale:.3f} .. {a.travel_max * scale:.3f} {unit}"
        )
        model = a.preset or a.template or "(none)"
        if a.preset and a.template:
            model = f"{a.template} / {a.preset}"
        role = a.role + (f" (master {a.master_axis})" if a.master_axis else "")
        rows.append(
            (
                a.name,
                a.kind,
                model,
                travel,
                a.travel_source,
                "yes" if a.id in refs else "no",
                role,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    for r in rows:
        lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    for a in machine.axes:
        if not a.parameters:
            continue
        known: dict[str, tuple[float, str, str]] = {}
        if a.template in templates.TEMPLATES:
            known = templates.TEMPLATES[a.template].parameter_names()
        lines.append(f"  {a.name} parameters (SI):")
        for pname, value in sorted(a.parameters.items()):
            unit = known[pname][1] if pname in known else ""
            source = (a.parameter_sources or {}).get(pname, "")
            lines.append(f"    {pname:18s} = {value:<12.6g} {unit:10s} {source}".rstrip())
        if a.machine_data:
            md = a.machine_data
            lines.append(
                f"    machine data: {md.get('filename') or '(file)'} axis {md.get('axis')}, "
                f"attached {md.get('attached_at')}, {md.get('n_unused', 0)} entries unused"
            )
    return "\n".join(lines)
