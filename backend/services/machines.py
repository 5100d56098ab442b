"""Machines and their axes as data: create, edit, remove (machine data:
:mod:`backend.services.machine_data`; the checks: :mod:`backend.services.axis_specs`).

An axis's drive model is a :mod:`sim_core.templates` template built with the axis's
``parameters`` (flat names, SI), or a preset (``GEISS:X``) with them as overrides. Every
change is validated in full before anything is written: names, kind against the template,
parameter names against the template, travel order, the gantry master, and finally the
model itself is built (``template.build``), so a value the model refuses is refused here
with the builder's message. The callers (API routes, ``axiswatch machine``) run each
function inside one write transaction: an error leaves nothing half-stored.

Travel in :class:`AxisSpec` and in patches is in display units, mm (linear) or deg
(rotary): the numbers the API returns with ``travel_unit``. Stored travel is SI.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session, selectinload

from backend.models import Axis, Machine, ParameterSet, Upload
from backend.services.axis_specs import (
    MACHINE_NAME,
    MAX_AXES,
    MAX_CONTROL,
    MAX_TEXT,
    PATCHABLE,
    USER,
    AxisSpec,
    MachineError,
    MachineSpec,
    check_master,
    check_name,
    check_text,
    display_scale,
    new_axis,
    resolve,
    template_or_error,
)
from backend.units import position_scale


def find_machine(session: Session, name: str) -> Machine:
    machine = session.scalar(
        select(Machine).options(selectinload(Machine.axes)).where(Machine.name == name)
    )
    if machine is None:
        raise MachineError(f"machine {name!r} not found", "machine", 404)
    return machine


def find_axis(session: Session, machine: str, axis: str) -> tuple[Machine, Axis]:
    found = find_machine(session, machine)
    for row in found.axes:
        if row.name == axis:
            return found, row
    names = ", ".join(a.name for a in found.axes) or "none"
    raise MachineError(
        f"axis {axis!r} of machine {machine!r} not found (its axes: {names})", "axis", 404
    )


def reference_axis_ids(session: Session, axis_ids: Iterable[int]) -> set[int]:
    """The axes among ``axis_ids`` that have a reference parameter set."""
    ids = list(axis_ids)
    if not ids:
        return set()
    rows = session.scalars(
        select(ParameterSet.axis_id)
        .where(ParameterSet.axis_id.in_(ids), ParameterSet.is_reference.is_(True))
        .distinct()
    )
    return set(rows)


# ---- writing --------------------------------------------------------------------------


def create_machine(session: Session, spec: MachineSpec) -> Machine:
    """A new machine with its axes (409 when the name exists)."""
    check_name(
        spec.name,
        MACHINE_NAME,
        "name",
        "machine name",
        "1-64 letters, digits, _ . - (first not . - _)",
    )
    check_text(spec.description, MAX_TEXT, "description")
    check_text(spec.control, MAX_CONTROL, "control")
    if len(spec.axes) > MAX_AXES:
        raise MachineError(f"{len(spec.axes)} axes: at most {MAX_AXES} per machine", "axes")
    if session.scalar(select(Machine.id).where(Machine.name == spec.name)) is not None:
        raise MachineError(
            f"machine {spec.name!r} exists already: choose another name, or add axes to it "
            f"(POST /api/v1/machines/{spec.name}/axes)",
            "name",
            409,
        )
    rows: list[Axis] = []
    seen: dict[str, int] = {}
    for i, a in enumerate(spec.axes):
        where = f"axes[{i}]"
        if a.name in seen:
            raise MachineError(
                f"axis name {a.name!r} appears twice (axes[{seen[a.name]}] and {where}); "
                "axis names are unique per machine",
                f"{where}.name",
            )
        seen[a.name] = i
        rows.append(new_axis(a, where, position=i))
    names = set(seen)
    for i, a in enumerate(spec.axes):
        check_master(a.name, a.master_axis, names, f"axes[{i}].master_axis")
    machine = Machine(name=spec.name, description=spec.description, control=spec.control)
    machine.axes = rows
    session.add(machine)
    session.flush()
    return machine


def add_axis(session: Session, machine_name: str, spec: AxisSpec) -> Axis:
    """A new axis at the end of the machine's axes (409 when the name exists)."""
    machine = find_machine(session, machine_name)
    if any(a.name == spec.name for a in machine.axes):
        raise MachineError(
            f"machine {machine_name!r} has an axis {spec.name!r} already: choose another "
            "name, or change it with PATCH",
            "name",
            409,
        )
    if len(machine.axes) >= MAX_AXES:
        raise MachineError(f"machine {machine_name!r} has {MAX_AXES} axes, the most allowed")
    row = new_axis(spec, None, position=max((a.position for a in machine.axes), default=-1) + 1)
    check_master(spec.name, spec.master_axis, {a.name for a in machine.axes} | {spec.name})
    machine.axes.append(row)
    session.flush()
    return row


def edit_axis(
    session: Session, machine_name: str, axis_name: str, changes: Mapping[str, Any]
) -> Axis:
    """Change an axis: only the keys in ``changes`` (``PATCHABLE``); ``parameters`` are
    merged into the stored ones, a ``None`` value removes one."""
    machine, row = find_axis(session, machine_name, axis_name)
    if unknown := sorted(set(changes) - PATCHABLE):
        raise MachineError(
            f"cannot change {', '.join(unknown)}; changeable: {', '.join(sorted(PATCHABLE))}",
            unknown[0],
        )
    kind = changes.get("kind", row.kind)
    template = row.template
    preset = row.preset
    if "drive" in changes:
        template = changes["drive"]
        if "preset" not in changes and template != row.template:
            preset = None  # another drive train: the preset no longer describes the axis
    if "preset" in changes:
        preset = changes["preset"]
        if preset is not None and "drive" not in changes:
            template = None  # follows the preset
    if "kind" not in changes and template is not None and template != row.template:
        kind = template_or_error(template, "drive").kind  # kind follows a new template

    scale_old = display_scale(row.kind)
    travel_min = None if row.travel_min is None else row.travel_min * scale_old
    travel_max = None if row.travel_max is None else row.travel_max * scale_old
    travel_changed = "travel_min" in changes or "travel_max" in changes
    if travel_changed:
        travel_min = changes.get("travel_min", travel_min)
        travel_max = changes.get("travel_max", travel_max)
    elif (
        kind != row.kind
        and row.travel_min is not None
        # a template of the other kind: resolve names that mismatch first
        and (template is None or template_or_error(template, "drive").kind == kind)
    ):
        raise MachineError(
            f"axis {axis_name} changes from {row.kind} to {kind}: give travel_min and "
            f"travel_max again in {position_scale(str(kind))[1]} (or null for unknown)",
            "travel_min",
        )

    params = dict(row.parameters or {})
    sources = dict(row.parameter_sources or {})
    new_values = changes.get("parameters") or {}
    if not isinstance(new_values, Mapping):
        raise MachineError("parameters: give an object {name: SI value}", "parameters")
    typed: dict[str, float] = {}
    for name, value in new_values.items():
        if value is None:
            params.pop(name, None)
            sources.pop(name, None)
        else:
            typed[name] = value
    role = changes.get("role", row.role)
    role = "" if role is None else role
    description = changes.get("description", row.drive)
    description = "" if description is None else description
    resolved = resolve(
        name=row.name,
        kind=kind,
        drive=template,
        preset_name=preset,
        travel=(travel_min, travel_max),
        user_values=typed,
        stored_values=params,
        role=role,
        description=description,
        where=None,
    )
    master = changes.get("master_axis", row.master_axis)
    check_master(row.name, master, {a.name for a in machine.axes})
    if "kind" in changes or kind != row.kind:
        others = [a.name for a in machine.axes if a.master_axis == row.name and a.kind != kind]
        if others:
            raise MachineError(
                f"axis {', '.join(others)} follow(s) {row.name} as gantry master with kind "
                f"{row.kind}: change them first",
                "kind",
                409,
            )
    for name in typed:
        sources[name] = USER
    params.update(resolved.values)
    if travel_changed or resolved.kind != row.kind:
        row.travel_source = "unknown" if resolved.travel_si[0] is None else "given"
    row.kind = resolved.kind
    row.template = resolved.template
    row.preset = resolved.preset
    row.travel_min, row.travel_max = resolved.travel_si
    row.parameters = params
    row.parameter_sources = {k: v for k, v in sources.items() if k in params}
    row.role = role
    row.drive = description
    row.master_axis = master
    session.flush()
    return row


def remove_axis(session: Session, machine_name: str, axis_name: str) -> None:
    """Delete an axis and what hangs on it (parameter sets, baselines, alarms); refused
    for the demo machine and while uploads name the axis."""
    machine, row = find_axis(session, machine_name, axis_name)
    if machine.is_demo:
        raise MachineError(
            f"{machine_name} is the demo machine: its axes stay (create a machine of your own "
            "to edit freely)",
            "axis",
            409,
        )
    n = session.scalar(select(func.count()).select_from(Upload).where(Upload.axis_id == row.id))
    if n:
        ids = session.scalars(
            select(Upload.id).where(Upload.axis_id == row.id).order_by(Upload.id).limit(10)
        ).all()
        shown = ", ".join(map(str, ids)) + (", ..." if n > len(ids) else "")
        raise MachineError(
            f"{n} upload(s) belong to axis {axis_name} of {machine_name} (ids {shown}): "
            "delete them first, or move them to another axis (PATCH /api/v1/uploads/{id} "
            "with 'axis'), then remove the axis",
            "axis",
            409,
        )
    followers = [a.name for a in machine.axes if a.master_axis == axis_name]
    if followers:
        raise MachineError(
            f"axis {', '.join(followers)} name(s) {axis_name} as gantry master: change their "
            "master_axis first",
            "axis",
            409,
        )
    machine.axes.remove(row)
    session.flush()
