"""What the columns of a generic CSV trace are: units, the ``columns`` spec, names that say it.

Three sources decide a column's kind, axis and unit, the first that speaks wins:

1. the caller: the upload's ``columns`` field (:func:`parse_columns`,
   ``KIND[@AXIS]=COLUMN[:UNIT],...``), ``units`` and ``kinds``;
2. the file: a unit in the header (``x [mm]``, ``x (mm)``, a units row) and column names
   that say what they are: SINUMERIK NC variables (``/Nck/!SD/nckServoDataActCurr32 [u1; 2]``,
   kind and unit from :data:`backend.ingest.sinumerik.VARIABLES`) and the
   ``<axis>_CommandPosition`` style of other controls' exports (:data:`NAMED_KINDS`);
3. the kind: a position, velocity or current whose unit nobody gave is taken in the usual
   machine-tool unit (:data:`ASSUMED_UNITS`: mm or deg, mm/min or deg/min, A); each such
   assumption is reported, so the upload summary can show it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Mapping
from dataclasses import dataclass

from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import VARIABLES, base_variable, split_name, variable_info
from backend.ingest.trace import SignalKind

_DEG = math.pi / 180.0
UNITS: dict[str, tuple[str, float]] = {
    # time
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "µs": ("s", 1e-6),
    "min": ("s", 60.0),
    # length
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "um": ("m", 1e-6),
    "µm": ("m", 1e-6),
    "nm": ("m", 1e-9),
    "in": ("m", 0.0254),
    # angle
    "rad": ("rad", 1.0),
    "deg": ("rad", _DEG),
    "°": ("rad", _DEG),
    "rev": ("rad", 2.0 * math.pi),
    # velocity, linear
    "m/s": ("m/s", 1.0),
    "mm/s": ("m/s", 1e-3),
    "m/min": ("m/s", 1.0 / 60.0),
    "mm/min": ("m/s", 1e-3 / 60.0),
    # speed, angular
    "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", _DEG),
    "deg/min": ("rad/s", _DEG / 60.0),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "1/min": ("rad/s", 2.0 * math.pi / 60.0),
    "rev/min": ("rad/s", 2.0 * math.pi / 60.0),
    # acceleration
    "m/s^2": ("m/s^2", 1.0),
    "m/s2": ("m/s^2", 1.0),
    "mm/s^2": ("m/s^2", 1e-3),
    "mm/s2": ("m/s^2", 1e-3),
    # electrical
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "W": ("W", 1.0),
    "kW": ("W", 1e3),
    # force and torque
    "N": ("N", 1.0),
    "kN": ("N", 1e3),
    "Nm": ("N*m", 1.0),
    "N*m": ("N*m", 1.0),
    "N·m": ("N*m", 1.0),
    "N.m": ("N*m", 1.0),
    # other
    "%": ("%", 1.0),
    "": ("", 1.0),
    "-": ("", 1.0),
    "1": ("", 1.0),
}
"""Unit string (case-sensitive: ``mm`` vs ``Mm`` matter) -> (SI unit, SI per unit)."""

TIME_NAMES = ("time", "t", "zeit", "timestamp", "time_s", "sec", "seconds", "relative time")
"""Header names (case-insensitive, unit stripped) taken as the time column by default."""

_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\[\]()]*)[\])]\s*$")

KIND_ALIASES: dict[str, SignalKind] = {
    "position_actual": SignalKind.POSITION_ACTUAL_1,
    "current": SignalKind.IQ,
    "torque": SignalKind.TORQUE_SETPOINT,
}
"""Kind names users type besides the :class:`SignalKind` values themselves."""

_POSITIONS = frozenset(
    {
        SignalKind.POSITION_SETPOINT,
        SignalKind.POSITION_ACTUAL_1,
        SignalKind.POSITION_ACTUAL_2,
        SignalKind.FOLLOWING_ERROR,
        SignalKind.CONTROL_DEVIATION,
        SignalKind.CONTOUR_DEVIATION,
    }
)
_VELOCITIES = frozenset({SignalKind.VELOCITY_SETPOINT, SignalKind.VELOCITY_ACTUAL})
ASSUMED_UNITS: dict[SignalKind, tuple[str, str]] = {
    **{k: ("mm", "deg") for k in _POSITIONS},
    **{k: ("mm/min", "deg/min") for k in _VELOCITIES},
    SignalKind.MOTOR_SPEED: ("rpm", "rpm"),
    SignalKind.IQ: ("A", "A"),
    SignalKind.TORQUE_SETPOINT: ("Nm", "Nm"),
    SignalKind.LOAD: ("%", "%"),
}
"""Kind -> (unit on a linear axis, unit on a rotary axis) taken when no unit is given:
the units SINUMERIK traces use (``backend.ingest.sinumerik``), the usual machine-tool ones."""

# <axis><separator><what>: "X1_ActualPosition", "X1 CommandPosition", "X1.CurrentFeedback".
_NAMED = re.compile(
    r"^(?P<axis>[A-Za-z][A-Za-z0-9]*)[\s_.\-]+(?P<what>(?:command|actual)[\s_.\-]?"
    r"(?:position|velocity)|current[\s_.\-]?feedback|output[\s_.\-]?current)$",
    re.IGNORECASE,
)
_PREFIX = re.compile(r"^(?P<axis>[A-Za-z][A-Za-z0-9]*)[\s_.\-]+\S")
NAMED_KINDS: dict[str, SignalKind] = {
    "commandposition": SignalKind.POSITION_SETPOINT,
    "actualposition": SignalKind.POSITION_ACTUAL_1,
    "currentfeedback": SignalKind.IQ,
    "outputcurrent": SignalKind.IQ,  # only where the axis has no CurrentFeedback
    "actualvelocity": SignalKind.VELOCITY_ACTUAL,
    "commandvelocity": SignalKind.VELOCITY_SETPOINT,
}
"""``<axis>_<what>`` column names (case and separators free) -> kind."""


@dataclass(frozen=True)
class ColumnSpec:
    """One item of the ``columns`` field: ``KIND[@AXIS]=COLUMN[:UNIT]``.

    Attributes
    ----------
    kind
        What the column measures.
    column
        The column name as the file's header writes it (unit in brackets stripped).
    unit
        The column's unit (a key of :data:`UNITS`), or None to take it from the file.
    axis_name
        The file's name of the axis (``@X1``), or None.
    item
        The item as written, for messages.
    """

    kind: SignalKind
    column: str
    unit: str | None = None
    axis_name: str | None = None
    item: str = ""


@dataclass(frozen=True)
class ColumnPlan:
    """What a signal column is: kind, axis, its unit in the file and whether it was assumed."""

    kind: SignalKind
    axis: int | None
    axis_name: str | None
    file_unit: str
    assumed: bool = False


def known_kinds() -> str:
    """The kind names :func:`parse_kind` accepts, for messages."""
    return ", ".join([k.value for k in SignalKind] + list(KIND_ALIASES))


def parse_kind(text: str | SignalKind) -> SignalKind | None:
    """A :class:`SignalKind` from its value or an alias (case-insensitive), else None."""
    if isinstance(text, SignalKind):
        return text
    key = text.strip().lower()
    if key in KIND_ALIASES:
        return KIND_ALIASES[key]
    try:
        return SignalKind(key)
    except ValueError:
        return None


def parse_columns(text: str) -> dict[str, ColumnSpec]:
    """The upload's ``columns`` field, ``KIND[@AXIS]=COLUMN[:UNIT],...``, by column name.

    KIND is a :class:`SignalKind` value or an alias of :data:`KIND_ALIASES`; ``:UNIT`` is
    split off only when it is a key of :data:`UNITS` (column names may contain ``:``);
    commas inside brackets (``[u1, 2]``) do not split items. Whether the columns exist is
    checked against the file by :func:`~backend.ingest.csv_trace.parse_csv_trace`.

    Raises
    ------
    IngestError
        422 naming the item for bad syntax, an unknown kind or a column named twice.

    Examples
    --------
    >>> spec = parse_columns("position_actual@X1=X1_ActualPosition:mm, current=I_q")
    >>> spec["X1_ActualPosition"].kind.value, spec["X1_ActualPosition"].unit
    ('position_actual_1', 'mm')
    >>> spec["I_q"].kind.value, spec["I_q"].axis_name
    ('iq', None)
    """
    specs: dict[str, ColumnSpec] = {}
    for item in filter(None, (part.strip() for part in _split_items(text))):
        left, sep, right = item.partition("=")
        kind_text, at, axis = (s.strip() for s in left.partition("@"))
        column, unit = right.strip(), None
        if not sep or not kind_text or not column or (at and not axis):
            raise IngestError(
                f"columns: item {item!r} is not KIND=COLUMN[:UNIT] or KIND@AXIS=COLUMN[:UNIT] "
                f"(known kinds: {known_kinds()})",
                422,
            )
        kind = parse_kind(kind_text)
        if kind is None:
            raise IngestError(
                f"columns: item {item!r}: unknown kind {kind_text!r} "
                f"(known kinds: {known_kinds()})",
                422,
            )
        head, colon, tail = column.rpartition(":")
        if colon and head.strip() and tail.strip() and tail.strip() in UNITS:
            column, unit = head.strip(), tail.strip()
        if column in specs:
            raise IngestError(
                f"columns: column {column!r} is named twice ({specs[column].item!r}, {item!r}; "
                f"known kinds: {known_kinds()})",
                422,
            )
        specs[column] = ColumnSpec(kind, column, unit, axis or None, item)
    return specs


def _split_items(text: str) -> list[str]:
    """``text`` split at the commas outside brackets."""
    items, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth = max(0, depth - 1)
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return items


def header_names(
    rows: list[tuple[int, list[str]]], header_at: int | None, width: int
) -> tuple[list[str], dict[str, str], int | None]:
    """Column names, the units the header itself gives, and the index of the names row."""
    if header_at is None:
        return [f"col{i + 1}" for i in range(width)], {}, None
    fields = rows[header_at][1]
    units_row: list[str] | None = None
    # A units row under the names ("s;mm;A" or "[s];[mm];[A]")?
    if header_at > 0 and all(strip_brackets(f) in UNITS for f in fields):
        above = rows[header_at - 1][1]
        if len(above) == len(fields):
            units_row, fields = fields, above
            header_at -= 1
    names: list[str] = []
    units: dict[str, str] = {}
    for i in range(width):
        raw = fields[i] if i < len(fields) else ""
        name = raw or f"col{i + 1}"
        m = _HEADER_UNIT.match(raw)
        if m and m.group("unit").strip() in UNITS and not looks_nc(raw):
            name = m.group("name") or name
            units[name] = m.group("unit").strip()
        if units_row is not None and i < len(units_row) and strip_brackets(units_row[i]):
            units[name] = strip_brackets(units_row[i])
        names.append(name)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise IngestError(
            f"line {rows[header_at][0]}: duplicate column name(s) {', '.join(map(repr, dup))}", 422
        )
    return names, units, header_at


def strip_brackets(text: str) -> str:
    """``"[mm]"`` -> ``"mm"``."""
    return text.strip().strip("[]()").strip()


def parse_kinds(kinds: Mapping[str, SignalKind | str]) -> dict[str, SignalKind]:
    """The ``kinds`` argument checked: column -> :class:`SignalKind` (values or aliases)."""
    out: dict[str, SignalKind] = {}
    for name, value in kinds.items():
        kind = parse_kind(value)
        if kind is None:
            raise IngestError(
                f"column {name!r}: unknown kind {value!r} (known: {known_kinds()})", 422
            )
        out[name] = kind
    return out


def find_time(names: list[str], time_column: str | None) -> int | None:
    """Index of the time column: ``time_column`` (which must exist), else the first named
    like :data:`TIME_NAMES` or starting with time/zeit, else None."""
    if time_column is not None:
        if time_column not in names:
            raise IngestError(
                f"time column {time_column!r} not in the file (columns: {', '.join(names)})", 422
            )
        return names.index(time_column)
    for i, name in enumerate(names):
        if strip_brackets(name).lower() in TIME_NAMES:
            return i
    for i, name in enumerate(names):
        if name.lower().startswith(("time", "zeit")):
            return i
    return None


def si_unit(column: str, unit: str) -> tuple[str, float]:
    """(SI unit, SI per unit) of a unit of :data:`UNITS`; 422 naming the column if unknown."""
    key = unit.strip()
    if key in UNITS:
        return UNITS[key]
    raise IngestError(
        f"column {column!r}: unknown unit {unit!r} (known: {', '.join(u for u in UNITS if u)})",
        422,
    )


def resolve_spec(specs: Mapping[str, ColumnSpec], names: list[str]) -> dict[str, ColumnSpec]:
    """``specs`` keyed by the file's column names, each name checked against the file.

    An item whose unit suffix was split off but whose whole text is the column
    (``Ch:1``) takes the whole text; one whose unsplit suffix is no unit but whose rest is
    a column (``x:furlong``) is an unknown unit.
    """
    out: dict[str, ColumnSpec] = {}
    for key, spec in specs.items():
        if spec.column not in names and spec.unit is not None:
            whole = f"{spec.column}:{spec.unit}"
            if whole in names:
                spec = ColumnSpec(spec.kind, whole, None, spec.axis_name, spec.item)
        if spec.column not in names:
            head, colon, tail = spec.column.rpartition(":")
            if colon and head.strip() in names:
                raise IngestError(
                    f"columns: item {spec.item or key!r}: unknown unit {tail.strip()!r} "
                    f"(known units: {', '.join(u for u in UNITS if u)}; "
                    f"known kinds: {known_kinds()})",
                    422,
                )
            raise IngestError(
                f"columns: item {spec.item or key!r}: the file has no column {spec.column!r} "
                f"(columns: {', '.join(names)}; known kinds: {known_kinds()})",
                422,
            )
        out[spec.column] = spec
    return out


def is_nc(name: str) -> bool:
    """True for a column named by a known SINUMERIK NC variable (Operate's CSV export)."""
    bare = name.lstrip("+")
    return bare.startswith(("/Nck/", "/Channel/", "/DriveVsa/", "/Plc/")) and (
        base_variable(split_name(bare)[0]) in VARIABLES
    )


def looks_nc(name: str) -> bool:
    """True for a column named like an NC variable path, known or not."""
    return name.lstrip("+").startswith(("/Nck/", "/Channel/", "/DriveVsa/", "/Plc/"))


def plan_columns(
    names: list[str],
    *,
    units: Mapping[str, str],
    header_units: Mapping[str, str],
    kinds: Mapping[str, SignalKind],
    specs: Mapping[str, ColumnSpec],
    axis: int | None,
    axis_name: str | None,
    rotary_axes: Collection[str],
) -> dict[str, ColumnPlan]:
    """Kind, axis and file unit of each signal column (``names``, time column excluded).

    The axis name of a column, the first that applies:

    1. ``@AXIS`` of its ``columns`` item;
    2. for a NC variable column, ``AX<N>`` from ``[u1; N]`` (``axis`` = N), or ``axis_name``
       when the file's NC columns are all of one axis and the upload names one;
    3. the ``<axis>_`` prefix, as written, of a column named like :data:`NAMED_KINDS`, and of
       every other column with that prefix (``X1_DCBusVoltage``); ``axis`` None;
    4. ``axis_name`` and ``axis`` (the upload's axis), when the file names no axes by
       prefix, or when the column is in the ``columns`` spec; else None.

    Kind: the ``columns`` spec, else ``kinds``, else the NC variable table, else the name
    (``<axis>_OutputCurrent`` only where the axis has no ``CurrentFeedback``). A kind the
    caller gives for an axis is no longer also taken from another column's name on it.
    Unit: the spec or ``units``, else the header, else the NC variable table or
    :data:`ASSUMED_UNITS` (``assumed=True``), else none.
    """
    named = {n: m for n in names if (m := _NAMED.match(n)) is not None}
    prefixes = {m.group("axis") for m in named.values()}
    with_feedback = {
        m.group("axis") for m in named.values() if _norm(m.group("what")) == "currentfeedback"
    }
    nc_axes = {split_name(n.lstrip("+"))[1] for n in names if is_nc(n)} - {None}
    plans: dict[str, ColumnPlan] = {}
    for name in names:
        spec = specs.get(name)
        # the axis
        prefix = p.group("axis") if (p := _PREFIX.match(name)) is not None else None
        the_axis, the_name = (None, prefix) if prefix in prefixes else (axis, axis_name)
        if prefixes and prefix not in prefixes:
            the_axis, the_name = None, None  # the file names its axes; this is of none
        nc = is_nc(name)
        if nc:
            nc_axis = split_name(name.lstrip("+"))[1]
            the_axis = nc_axis if nc_axis is not None else axis
            one_axis = axis_name is not None and len(nc_axes) <= 1
            the_name = f"AX{nc_axis}" if nc_axis is not None and not one_axis else axis_name
        if spec is not None and spec.axis_name is not None:
            the_name = spec.axis_name
        elif spec is not None and the_name is None:
            the_axis, the_name = axis, axis_name
        rotary = the_name in rotary_axes
        # the kind
        kind = SignalKind.UNKNOWN
        nc_unit = ""
        m = named.get(name)
        if m is not None:
            what = _norm(m.group("what"))
            if not (what == "outputcurrent" and m.group("axis") in with_feedback):
                kind = NAMED_KINDS[what]
        if nc:
            info = variable_info(name.lstrip("+"), rotary=rotary)
            kind, nc_unit = info.kind, info.rule.file_unit
        if name in kinds:
            kind = kinds[name]
        if spec is not None:
            kind = spec.kind
        # the unit
        given = spec.unit if spec is not None and spec.unit is not None else units.get(name)
        if given is not None:
            plans[name] = ColumnPlan(kind, the_axis, the_name, given)
        elif name in header_units:
            plans[name] = ColumnPlan(kind, the_axis, the_name, header_units[name])
        elif nc_unit:
            plans[name] = ColumnPlan(kind, the_axis, the_name, nc_unit, assumed=True)
        elif kind in ASSUMED_UNITS:
            unit = ASSUMED_UNITS[kind][rotary]
            plans[name] = ColumnPlan(kind, the_axis, the_name, unit, assumed=True)
        else:
            plans[name] = ColumnPlan(kind, the_axis, the_name, "")
    _demote_named(plans, named, specs, kinds)
    return plans


def _demote_named(
    plans: dict[str, ColumnPlan],
    named: Mapping[str, re.Match[str]],
    specs: Mapping[str, ColumnSpec],
    kinds: Mapping[str, SignalKind],
) -> None:
    """A kind the caller gave for an axis is no longer also taken from a name on that axis."""
    chosen = {
        (p.kind, p.axis_name)
        for n, p in plans.items()
        if (n in specs or n in kinds) and p.kind is not SignalKind.UNKNOWN
    }
    for name in named:
        plan = plans[name]
        if name not in specs and name not in kinds and (plan.kind, plan.axis_name) in chosen:
            unit, assumed = plan.file_unit, plan.assumed
            if assumed:
                unit, assumed = "", False  # no longer a known quantity
            plans[name] = ColumnPlan(SignalKind.UNKNOWN, plan.axis, plan.axis_name, unit, assumed)


def _norm(what: str) -> str:
    return re.sub(r"[\s_.\-]", "", what).lower()
