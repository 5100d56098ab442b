"""What a machine's axes are made of, checked: the input types of the machine service, its
error, and the validation of an axis (names, kind against its template, parameters, travel,
gantry master; the model itself is built, so a value it refuses is refused here)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from backend.models import Axis
from backend.units import position_scale
from sim_core import templates, with_overrides

KINDS = ("linear", "rotary")
TRAVEL_SOURCES = ("given", "machine data", "learned", "unknown")
USER = "user"
"""``parameter_sources`` value of a value a person typed (never overwritten by machine data)."""

AXIS_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,15}")
MACHINE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}")
MAX_ROLE = 64
MAX_CONTROL = 128
MAX_TEXT = 4000
MAX_AXES = 64
MAX_MACHINE_DATA_BYTES = 1024 * 1024
PATCHABLE = frozenset(
    {
        "kind",
        "drive",
        "preset",
        "travel_min",
        "travel_max",
        "parameters",
        "role",
        "description",
        "master_axis",
    }
)


class MachineError(ValueError):
    """Input the machine service refuses: the message names the problem and the remedy,
    ``field`` the input at fault (``axes[1].drive``), ``status_code`` the HTTP answer."""

    def __init__(self, message: str, field: str | None = None, status_code: int = 422) -> None:
        super().__init__(message)
        self.message = message
        self.field = field
        self.status_code = status_code


@dataclass(frozen=True)
class AxisSpec:
    """A new axis. ``drive`` is a template name; ``travel_min``/``travel_max`` in mm
    (linear) or deg (rotary), both or neither; ``parameters`` flat name -> SI value."""

    name: str
    kind: str | None = None
    drive: str | None = None
    preset: str | None = None
    travel_min: float | None = None
    travel_max: float | None = None
    parameters: Mapping[str, float] = field(default_factory=dict)
    role: str = ""
    description: str = ""
    master_axis: str | None = None


@dataclass(frozen=True)
class MachineSpec:
    name: str
    description: str = ""
    control: str = ""
    axes: tuple[AxisSpec, ...] = ()


@dataclass(frozen=True)
class MachineDataReport:
    """What attaching a machine-data file did to an axis's parameters."""

    md_axis: str | None
    applied: dict[str, str]  # name -> source text (the machine-data line)
    kept: list[str]  # values the user typed: not overwritten
    not_in_model: list[str]  # stored, but not a parameter of the axis's full model
    travel: str  # what happened to the travel


def display_scale(kind: str) -> float:
    """mm per m (linear) or deg per rad (rotary)."""
    return position_scale(kind)[0]


# ---- reading --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Resolved:
    kind: str
    template: str | None
    preset: str | None
    travel_si: tuple[float | None, float | None]
    values: dict[str, float]  # the user's values, as floats


def new_axis(spec: AxisSpec, where: str | None, *, position: int) -> Axis:
    values = spec.parameters or {}
    if not isinstance(values, Mapping):
        raise MachineError("parameters: give an object {name: SI value}", _f(where, "parameters"))
    resolved = resolve(
        name=spec.name,
        kind=spec.kind,
        drive=spec.drive,
        preset_name=spec.preset,
        travel=(spec.travel_min, spec.travel_max),
        user_values=dict(values),
        stored_values={},
        role=spec.role,
        description=spec.description,
        where=where,
    )
    return Axis(
        name=spec.name,
        position=position,
        kind=resolved.kind,
        role=spec.role or "",
        travel_min=resolved.travel_si[0],
        travel_max=resolved.travel_si[1],
        travel_source="unknown" if resolved.travel_si[0] is None else "given",
        drive=spec.description or "",
        master_axis=spec.master_axis,
        template=resolved.template,
        preset=resolved.preset,
        parameters=resolved.values,
        parameter_sources={k: USER for k in resolved.values},
        machine_data=None,
    )


def resolve(
    *,
    name: str,
    kind: str | None,
    drive: str | None,
    preset_name: str | None,
    travel: tuple[float | None, float | None],
    user_values: Mapping[str, Any],
    stored_values: Mapping[str, float],
    role: str | None,
    description: str | None,
    where: str | None,
    what: str = "",
) -> _Resolved:
    """Check one axis in full and build its model; the normalised values, or MachineError."""
    check_name(
        name, AXIS_NAME, _f(where, "name"), "axis name", "1-16 letters, digits or _, first a letter"
    )
    check_text(role, MAX_ROLE, _f(where, "role"))
    check_text(description, MAX_TEXT, _f(where, "description"))
    if preset_name is not None:
        if not isinstance(preset_name, str) or preset_name not in templates.PRESETS:
            raise MachineError(
                f"unknown preset {preset_name!r}; presets: {', '.join(templates.PRESETS)}",
                _f(where, "preset"),
            )
        preset_template = templates.PRESETS[preset_name][0]
        if drive is not None and drive != preset_template:
            raise MachineError(
                f"preset {preset_name} is a {preset_template} drive, not {drive!r}: leave "
                f"drive out or give {preset_template}",
                _f(where, "drive"),
            )
        drive = preset_template
    tpl = None if drive is None else template_or_error(drive, _f(where, "drive"))
    if kind is not None and kind not in KINDS:
        raise MachineError(f"kind {kind!r}: use 'linear' or 'rotary'", _f(where, "kind"))
    if tpl is not None:
        if kind is not None and kind != tpl.kind:
            others = ", ".join(t.name for t in templates.TEMPLATES.values() if t.kind == kind)
            raise MachineError(
                f"drive template {tpl.name} is for {tpl.kind} axes but axis {name} is {kind}: "
                f"choose a {kind} template ({others}) or kind {tpl.kind}",
                _f(where, "drive"),
            )
        kind = tpl.kind
    if kind is None:
        raise MachineError(
            f"axis {name}: give its kind ('linear' or 'rotary') or a drive template "
            f"({', '.join(templates.TEMPLATES)})",
            _f(where, "kind"),
        )
    travel_si = _travel_si(name, kind, travel, where)
    values: dict[str, float] = {}
    accepted = accepted_names(drive, preset_name)
    for pname, value in user_values.items():
        pfield = _f(where, f"parameters.{pname}")
        if tpl is None:
            raise MachineError(
                f"axis {name} has no drive template, so parameter {pname!r} has no model to "
                "go into: choose a drive template first",
                _f(where, "drive"),
            )
        if pname not in accepted:
            raise MachineError(
                f"unknown parameter {pname!r} for drive template {tpl.name}; valid names: "
                + ", ".join(sorted(accepted)),
                pfield,
            )
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MachineError(f"parameter {pname} = {value!r}: give a number (SI)", pfield)
        if not math.isfinite(value):
            raise MachineError(f"parameter {pname} = {value!r}: give a finite number", pfield)
        values[pname] = float(value)
    if tpl is not None:
        model_values = {
            k: float(v) for k, v in {**stored_values, **values}.items() if k in accepted
        }
        _build(name, tpl, preset_name, model_values, travel_si, role or "", where, what)
    return _Resolved(kind, drive, preset_name, travel_si, values)


def _build(
    name: str,
    tpl: templates.DriveTemplate,
    preset_name: str | None,
    values: dict[str, float],
    travel_si: tuple[float | None, float | None],
    role: str,
    where: str | None,
    what: str,
) -> None:
    """Build the axis's model once: what the model refuses is refused here."""
    try:
        if preset_name is not None:
            model = templates.preset(preset_name)
            with_overrides(model, values)
        else:
            tpl.build(name, values, x_min=travel_si[0], x_max=travel_si[1], role=role)
    except (ValueError, ArithmeticError) as exc:
        message = str(exc)
        hit = [n for n in values if re.search(rf"\b{re.escape(n)}\b", message)]
        at = _f(where, f"parameters.{hit[0]}") if len(hit) == 1 else _f(where, "parameters")
        if not hit and values:  # a derived value failed: say what it came from
            given = ", ".join(f"{k} = {v:g}" for k, v in sorted(values.items())[:8])
            message = f"{message} (derived from {given})"
        context = f" {what}" if what else ""
        raise MachineError(
            f"the drive model of axis {name}{context} is invalid: {message}; change that value",
            at,
        ) from None


def accepted_names(drive: str | None, preset_name: str | None) -> set[str]:
    if preset_name is not None and preset_name in templates.PRESETS:
        drive = templates.PRESETS[preset_name][0]
    if drive is None or drive not in templates.TEMPLATES:
        return set()
    return set(templates.TEMPLATES[drive].parameter_names())


def template_or_error(name: Any, at: str) -> templates.DriveTemplate:
    if not isinstance(name, str) or name not in templates.TEMPLATES:
        raise MachineError(
            f"unknown drive template {name!r}; templates: {', '.join(templates.TEMPLATES)} "
            "(GET /api/v1/drive-templates describes them)",
            at,
        )
    return templates.TEMPLATES[name]


def _travel_si(
    name: str, kind: str, travel: tuple[float | None, float | None], where: str | None
) -> tuple[float | None, float | None]:
    lo, hi = travel
    unit = position_scale(kind)[1]
    for value, key in ((lo, "travel_min"), (hi, "travel_max")):
        if value is not None and (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise MachineError(f"{key} = {value!r}: give a finite number in {unit}", _f(where, key))
    if (lo is None) != (hi is None):
        missing = "travel_max" if hi is None else "travel_min"
        raise MachineError(
            f"axis {name}: give travel_min and travel_max together ({unit}), or neither when "
            "the travel is not known",
            _f(where, missing),
        )
    if lo is None or hi is None:
        return None, None
    if not lo < hi:
        raise MachineError(
            f"axis {name}: travel_min {lo:g} {unit} must be below travel_max {hi:g} {unit}",
            _f(where, "travel_max"),
        )
    scale = display_scale(kind)
    return float(lo) / scale, float(hi) / scale


def check_master(axis: str, master: str | None, names: set[str], at: str = "master_axis") -> None:
    if master is None:
        return
    if master == axis:
        raise MachineError(
            f"axis {axis} cannot be its own gantry master: name the other axis of the pair",
            at,
        )
    if master not in names:
        raise MachineError(
            f"master_axis {master!r} of axis {axis} is not an axis of this machine (its axes: "
            f"{', '.join(sorted(names - {axis})) or 'none'})",
            at,
        )


def check_name(value: Any, pattern: re.Pattern[str], at: str, what: str, rule: str) -> None:
    if not isinstance(value, str) or pattern.fullmatch(value) is None:
        raise MachineError(f"{what} {value!r}: use {rule}", at)


def check_text(value: Any, limit: int, at: str) -> None:
    if value is not None and (not isinstance(value, str) or len(value) > limit):
        raise MachineError(f"{at}: give text of at most {limit} characters", at)


def _f(where: str | None, name: str) -> str:
    return f"{where}.{name}" if where else name
