"""A SINUMERIK machine-data file attached to an axis: its values become the axis's
parameters (except what a person typed), its MD36100/36110 the travel unless given."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy.orm import Session

from backend.ingest.machine_data import MachineDataError, parse_machine_data
from backend.models import Axis
from backend.services.axis_specs import (
    MAX_MACHINE_DATA_BYTES,
    USER,
    MachineDataReport,
    MachineError,
    accepted_names,
    display_scale,
    resolve,
)
from backend.services.machines import find_axis


def attach_machine_data(
    session: Session,
    machine_name: str,
    axis_name: str,
    content: bytes,
    *,
    filename: str = "",
    md_axis: str | None = None,
) -> tuple[Axis, MachineDataReport]:
    """Apply a SINUMERIK machine-data file to an axis: its values (with the line each came
    from) become the axis's parameters, except values a person typed (source ``user``);
    the travel comes from MD36100/36110 unless the axis's travel was given."""
    _, row = find_axis(session, machine_name, axis_name)
    if len(content) > MAX_MACHINE_DATA_BYTES:
        raise MachineError(
            f"the file has {len(content)} bytes; machine-data files up to "
            f"{MAX_MACHINE_DATA_BYTES} bytes are accepted (export only this axis's data)",
            "file",
            413,
        )
    try:
        data = parse_machine_data(content)
    except MachineDataError as exc:
        raise MachineError(f"machine data: {exc.message}", "file", exc.status_code) from None
    found = list(data.axes())
    if md_axis is not None:
        match = [a for a in found if a.upper() == md_axis.upper()]
        if not match:
            raise MachineError(
                f"the file has no axis {md_axis!r}; it has {', '.join(found) or 'none'}",
                "md_axis",
            )
        md_axis = match[0]
    elif len(found) > 1:
        raise MachineError(
            f"the file holds several axes ({', '.join(found)}): say which one is "
            f"{axis_name} with md_axis (e.g. md_axis={found[0]})",
            "md_axis",
        )
    elif found:
        md_axis = found[0]
    try:
        applied = data.applied(md_axis)
    except ValueError as exc:  # MachineDataError: a used value out of range, naming its line
        raise MachineError(f"machine data: {exc}", "file") from None
    if applied.kind is not None and applied.kind != row.kind:
        raise MachineError(
            f"the machine data of {md_axis or 'the file'} describe a {applied.kind} axis "
            f"(MD30300 IS_ROT_AX) but {axis_name} is {row.kind}: pick the right md_axis, or "
            f"change the axis's kind first",
            "md_axis" if md_axis else "file",
        )
    if row.template is None and row.preset is None:
        raise MachineError(
            f"axis {axis_name} has no drive template: choose one (drive) before attaching "
            "machine data, so the values can be checked against its model",
            "drive",
        )
    accepted = accepted_names(row.template, row.preset)
    params = dict(row.parameters or {})
    sources = dict(row.parameter_sources or {})
    report_applied: dict[str, str] = {}
    kept: list[str] = []
    for name, value in applied.values.items():
        if sources.get(name) == USER:
            kept.append(name)
            continue
        params[name] = float(value)
        sources[name] = applied.sources.get(name, f"machine data {filename}".strip())
        report_applied[name] = sources[name]
    travel_si: tuple[float | None, float | None] = (row.travel_min, row.travel_max)
    travel_note = f"kept: {row.travel_source}"
    new_travel = applied.travel
    if new_travel is None and applied.modulo is not None and row.kind == "rotary":
        new_travel = (0.0, float(applied.modulo))
    if row.travel_source != "given" and new_travel is not None:
        travel_si = (float(new_travel[0]), float(new_travel[1]))
        travel_note = "from the machine data"
    elif row.travel_source == "given":
        travel_note = "kept: given"
    scale = display_scale(row.kind)
    lo, hi = travel_si
    resolve(
        name=row.name,
        kind=row.kind,
        drive=row.template,
        preset_name=row.preset,
        travel=(None if lo is None else lo * scale, None if hi is None else hi * scale),
        user_values={},
        stored_values=params,
        role=row.role,
        description=row.drive,
        where=None,
        what=f"with the machine data of {md_axis or filename or 'the file'}",
    )
    row.parameters = params
    row.parameter_sources = sources
    if travel_note == "from the machine data":
        row.travel_min, row.travel_max = travel_si
        row.travel_source = "machine data"
    row.machine_data = {
        "filename": filename,
        "axis": md_axis,
        "applied": applied.to_dict(),
        "n_unused": len(applied.unused),
        "attached_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    session.flush()
    report = MachineDataReport(
        md_axis=md_axis,
        applied=report_applied,
        kept=sorted(kept),
        not_in_model=sorted(n for n in report_applied if n not in accepted),
        travel=travel_note,
    )
    return row, report
