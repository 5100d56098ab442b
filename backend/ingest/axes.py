"""Which machine axis each signal of a trace file belongs to, decided before anything is stored.

A trace names its axes its own way: SINUMERIK by number (``[u1, 7]``), a CSV export by a
column prefix (``X1_ActualPosition``). The upload says which machine axes they are: the
form field ``axis`` (the file's one axis is that axis) and ``axis_map`` (``7=C``,
``X1=X, Y1=Y``); without either, a file axis named like a machine axis is that axis.

Every mapped machine axis must be one the drive model can be driven for (a position
setpoint and a measured signal): otherwise the upload is refused, with the axes the file
holds and the form field that fixes it in the message, so nothing is stored that can only
fail later.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

from backend.ingest.errors import IngestError
from backend.ingest.trace import SignalKind, Trace, TraceSignal

MEASURED: Mapping[str, tuple[SignalKind, ...]] = {
    "x_L": (SignalKind.POSITION_ACTUAL_2,),
    "x_M": (SignalKind.POSITION_ACTUAL_1,),
    "e": (SignalKind.FOLLOWING_ERROR, SignalKind.CONTROL_DEVIATION),
    "v_L": (SignalKind.VELOCITY_ACTUAL,),
    "w_M": (SignalKind.MOTOR_SPEED,),
    "i_q": (SignalKind.IQ,),
    "tau_ref": (SignalKind.TORQUE_SETPOINT,),
}
"""The measured signals a comparison uses, by model output: the first kind found wins."""


@dataclass(frozen=True)
class AxisInfo:
    """What parsing needs to know of the machine: axis names and which are rotary."""

    upload_axis: str | None
    rotary: frozenset[str]
    known: frozenset[str]
    machine: str = ""


@dataclass(frozen=True)
class MappedTrace:
    """A trace with machine-axis names on its signals.

    ``axes`` are the machine axes it is a trace of, the upload's own first; ``file_axes``
    the axes as the file names them; ``notes`` what the user should know (unmapped axes).
    """

    trace: Trace
    axes: tuple[str, ...]
    file_axes: tuple[str, ...]
    notes: tuple[str, ...] = ()


def file_axis(signal: TraceSignal) -> str | None:
    """The axis as the file names it: SINUMERIK's number, else the column prefix."""
    if signal.axis is not None:
        return str(signal.axis)
    return signal.axis_name


def parse_axis_map(text: str, axes: AxisInfo) -> dict[str, str]:
    """``"7=C"``, ``"2=Y1, 3=Y2"``, ``"X1=X"`` -> file axis -> machine axis."""
    result: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, name = (p.strip() for p in item.partition("="))
        if not sep or not key or not name:
            raise IngestError(
                f"axis_map entry {item!r} is not '<file axis>=<machine axis>' (e.g. 7=C)", 422
            )
        if key.upper().startswith("AX") and key[2:].isdigit():
            key = key[2:]  # "AX7" as the parser shows it is axis 7
        if name not in axes.known:
            known = ", ".join(sorted(axes.known))
            raise IngestError(
                f"axis_map names {name!r}, which is not an axis of machine "
                f"{axes.machine!r} (its axes: {known})",
                422,
            )
        if key in result and result[key] != name:
            raise IngestError(f"axis_map maps file axis {key} twice", 422)
        result[key] = name
    return result


def map_axes(trace: Trace, axis_map: Mapping[str, str], axes: AxisInfo) -> MappedTrace:
    """Name every signal's machine axis; refuse a file that cannot be processed as sent."""
    labels = list(dict.fromkeys(label for s in trace if (label := file_axis(s)) is not None))
    shown = ", ".join(labels) or "none"
    if unknown := [k for k in axis_map if k not in labels]:
        raise IngestError(
            f"axis_map names file axis {', '.join(unknown)}, which the file does not have "
            f"(axes in the file: {shown})",
            422,
        )
    mapping = _mapping(labels, axis_map, axes)
    targets = list(dict.fromkeys(mapping.values()))
    if len(targets) < len(mapping):
        raise IngestError(f"axis_map maps two file axes to one machine axis: {mapping}", 422)
    form = axes.upload_axis
    if not labels:  # no axis in the file at all: the form's axis, or nothing to go on
        if form is None:
            raise IngestError(_name_the_axis(axes), 422, field="axis")
        targets = [form]
    elif form is not None and form not in targets:
        raise IngestError(_form_axis_not_in_file(labels, form, axes), 422, field="axis_map")
    elif not targets:
        raise IngestError(_nothing_mapped(labels, axes), 422, field="axis_map")
    primary = form or targets[0]
    order = (primary, *(t for t in targets if t != primary))
    renamed = tuple(
        dataclasses.replace(s, axis_name=mapping[label])
        if (label := file_axis(s)) in mapping
        else s
        for s in trace
    )
    mapped = dataclasses.replace(trace, signals=renamed)
    notes = tuple(
        f"file axis {label} is not mapped to a machine axis: its signals are kept, not compared"
        for label in labels
        if label not in mapping
    )
    for axis in order:
        check_drivable(mapped, axis)
    return MappedTrace(mapped, order, tuple(labels), notes)


def _mapping(labels: list[str], axis_map: Mapping[str, str], axes: AxisInfo) -> dict[str, str]:
    if axis_map:
        return {label: axis_map[label] for label in labels if label in axis_map}
    mapping = {label: label for label in labels if label in axes.known}
    if not mapping and axes.upload_axis is not None and len(labels) == 1:
        mapping = {labels[0]: axes.upload_axis}  # the file's one axis is the form's axis
    return mapping


def check_drivable(trace: Trace, axis: str) -> None:
    """Refuse a trace without a position setpoint or a measured signal of ``axis``."""
    mine = [s for s in trace if s.axis_name in (axis, None)]
    kinds = {s.kind for s in mine}
    found = ", ".join(sorted(str(k) for k in kinds)) or "none"
    if SignalKind.POSITION_SETPOINT not in kinds:
        raise IngestError(
            f"no position setpoint of axis {axis} in the file (signals of {axis}: {found}); "
            f"the drive model is driven by the recorded set position. {_remedy(trace, axis)}",
            422,
            field="columns" if trace.format == "csv" else "file",
        )
    if not any(k in kinds for group in MEASURED.values() for k in group):
        raise IngestError(
            f"no measured signal of axis {axis} to compare (signals of {axis}: {found}): "
            f"record an actual position, following error, speed or current. "
            f"{_remedy(trace, axis)}",
            422,
            field="columns" if trace.format == "csv" else "file",
        )


def _remedy(trace: Trace, axis: str) -> str:
    if trace.format != "csv":
        return (
            "Record it in the trace (e.g. nckServoDataCmdPos1stEnc), or map the axis that "
            "holds it with axis_map."
        )
    columns = ", ".join(s.id for s in trace)
    return (
        f"Columns of the file: {columns}. Name them with the form field columns, "
        f"KIND=COLUMN[:UNIT],... e.g. columns=position_setpoint@{axis}=<column>:mm,"
        f"position_actual@{axis}=<column>:mm (kinds: position_setpoint, position_actual, "
        "following_error, velocity_setpoint, velocity_actual, current, torque)."
    )


def _known(axes: AxisInfo) -> str:
    return ", ".join(sorted(axes.known)) or "none"


def _name_the_axis(axes: AxisInfo) -> str:
    return (
        f"the file names no axis: give the form field axis (axes of machine "
        f"{axes.machine!r}: {_known(axes)})"
    )


def _form_axis_not_in_file(labels: list[str], form: str, axes: AxisInfo) -> str:
    example = f"{labels[0]}={form}"
    held = "axis" if len(labels) == 1 else "axes"
    return (
        f"the file holds {held} {', '.join(labels)}, not {form}: say which of them is "
        f"{form} with axis_map, e.g. axis_map={example}"
    )


def _nothing_mapped(labels: list[str], axes: AxisInfo) -> str:
    example = ", ".join(f"{label}=<axis>" for label in labels)
    return (
        f"the file holds axes {', '.join(labels)}, none of them an axis of machine "
        f"{axes.machine!r} ({_known(axes)}): map them with axis_map, e.g. axis_map={example}"
    )
