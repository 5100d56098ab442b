"""SINUMERIK NC variables: which signal kind each traced variable is, and its units.

A trace file writes no unit strings: the unit follows from the NC variable
(:data:`VARIABLES`) or, for variables not in the table, from the ``unitsType`` attribute
(:data:`UNITS_TYPES`). Used by the trace parser, its writer and the CSV column reader.
"""

from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass

from backend.ingest.trace import SignalKind


class Quantity(enum.StrEnum):
    """Physical quantity of a variable, which decides its file unit and SI unit."""

    POSITION = "position"
    VELOCITY = "velocity"
    SPEED = "speed"
    CURRENT = "current"
    TORQUE = "torque"
    PERCENT = "percent"
    NONE = "none"


@dataclass(frozen=True)
class UnitRule:
    """File unit, SI unit and the factor SI = file * scale."""

    file_unit: str
    unit: str
    scale: float


_DEG = math.pi / 180.0
_LINEAR: dict[Quantity, UnitRule] = {
    Quantity.POSITION: UnitRule("mm", "m", 1e-3),
    Quantity.VELOCITY: UnitRule("mm/min", "m/s", 1e-3 / 60.0),
    Quantity.SPEED: UnitRule("rpm", "rad/s", 2.0 * math.pi / 60.0),
    Quantity.CURRENT: UnitRule("A", "A", 1.0),
    Quantity.TORQUE: UnitRule("Nm", "N*m", 1.0),
    Quantity.PERCENT: UnitRule("%", "%", 1.0),
    Quantity.NONE: UnitRule("", "", 1.0),
}
# Rotary axes: positions in degrees, axis velocities in deg/min; the rest as linear axes.
_ROTARY: dict[Quantity, UnitRule] = {
    **_LINEAR,
    Quantity.POSITION: UnitRule("deg", "rad", _DEG),
    Quantity.VELOCITY: UnitRule("deg/min", "rad/s", _DEG / 60.0),
}

VARIABLES: dict[str, tuple[SignalKind, Quantity]] = {
    # Servo trace data /Nck/!SD/..., written with a 32 or 64 suffix (float or double).
    "nckServoDataCmdPos1stEnc": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "nckServoDataCmdPos2ndEnc": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "nckServoDataActPos1stEnc": (SignalKind.POSITION_ACTUAL_1, Quantity.POSITION),
    "nckServoDataActPos2ndEnc": (SignalKind.POSITION_ACTUAL_2, Quantity.POSITION),
    "nckServoDataCtrlDev": (SignalKind.CONTROL_DEVIATION, Quantity.POSITION),
    "nckServoDataContDev": (SignalKind.CONTOUR_DEVIATION, Quantity.POSITION),
    "nckServoDataCmdVelCtrlIn": (SignalKind.VELOCITY_SETPOINT, Quantity.VELOCITY),
    "nckServoDataActVelMot": (SignalKind.MOTOR_SPEED, Quantity.SPEED),
    "nckServoDataActCurr": (SignalKind.IQ, Quantity.CURRENT),
    "nckServoDataCmdTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "nckServoDataDrvLoad": (SignalKind.LOAD, Quantity.PERCENT),
    # Axis data /Nck/!SEMA/... (OPI block SEMA) and the matching system variables.
    "cmdContrPos": (SignalKind.POSITION_SETPOINT, Quantity.POSITION),
    "measPos1": (SignalKind.POSITION_ACTUAL_1, Quantity.POSITION),
    "measPos2": (SignalKind.POSITION_ACTUAL_2, Quantity.POSITION),
    "lag": (SignalKind.FOLLOWING_ERROR, Quantity.POSITION),
    "vaLagError": (SignalKind.FOLLOWING_ERROR, Quantity.POSITION),
    "aaVactB": (SignalKind.VELOCITY_ACTUAL, Quantity.VELOCITY),
    "aaVactM": (SignalKind.VELOCITY_ACTUAL, Quantity.VELOCITY),
    "aaCurr": (SignalKind.IQ, Quantity.CURRENT),
    "vaCurr": (SignalKind.IQ, Quantity.CURRENT),
    "aaTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "vaTorque": (SignalKind.TORQUE_SETPOINT, Quantity.TORQUE),
    "aaLoad": (SignalKind.LOAD, Quantity.PERCENT),
    "vaLoad": (SignalKind.LOAD, Quantity.PERCENT),
}
"""NC variable (without path, axis index and the 32/64 suffix) -> (kind, quantity)."""

UNITS_TYPES: dict[str, Quantity] = {
    "posn": Quantity.POSITION,
    "velo": Quantity.VELOCITY,
    "current": Quantity.CURRENT,
    "none": Quantity.NONE,
}
"""``unitsType`` -> quantity, used for variables not in :data:`VARIABLES`."""

_NAME = re.compile(r"^(?P<path>.*/)?(?P<var>[^/\[\]\s]+)\s*(?:\[(?P<index>[^\]]*)\])?\s*$")
_INDEX = re.compile(r"\s*u(?P<unit>\d+)\s*[,;\s]\s*(?P<axis>\d+)\s*")
_BITS = re.compile(r"^(nckServoData\w+?)(?:32|64)$")


@dataclass(frozen=True)
class VariableInfo:
    """What the variable name says about a signal."""

    variable: str
    axis: int | None
    kind: SignalKind
    quantity: Quantity
    rule: UnitRule


def split_name(name: str) -> tuple[str, int | None]:
    """Variable and axis number of an NC variable name.

    ``"/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 2]"`` -> ``("nckServoDataActPos1stEnc64", 2)``;
    the CSV export's ``[u1; 2]`` is accepted too.
    """
    m = _NAME.match(name)
    if m is None:
        return name.strip(), None
    axis = None
    index = m.group("index")
    if index is not None:
        im = _INDEX.fullmatch(index)
        if im is not None:
            axis = int(im.group("axis"))
    return m.group("var"), axis


def base_variable(variable: str) -> str:
    """The variable without its 32/64-bit suffix (servo data only)."""
    m = _BITS.match(variable)
    return m.group(1) if m else variable


def variable_info(name: str, units_type: str = "", *, rotary: bool = False) -> VariableInfo:
    """Kind and unit rule of a signal from its NC variable name (and ``unitsType``).

    Parameters
    ----------
    name
        Full NC variable name, e.g. ``/Nck/!SD/nckServoDataActCurr32 [u1, 2]``.
    units_type
        The ``unitsType`` attribute; decides the quantity of variables not in the table.
    rotary
        True for a rotary axis: positions in degrees (-> rad), velocities in deg/min (-> rad/s).
    """
    variable, axis = split_name(name)
    entry = VARIABLES.get(base_variable(variable))
    if entry is None:
        kind, quantity = SignalKind.UNKNOWN, UNITS_TYPES.get(units_type, Quantity.NONE)
    else:
        kind, quantity = entry
    rule = (_ROTARY if rotary else _LINEAR)[quantity]
    return VariableInfo(variable, axis, kind, quantity, rule)
