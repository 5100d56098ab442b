"""Field helpers for the parameter records: unit and description travel with each field.

``parameter_names`` reads this metadata to list every parameter by its flat name.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any


def param(unit: str, doc: str, default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying its unit and a one-line description."""
    meta = {"unit": unit, "doc": doc}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def require(cond: bool, record: object, name: str, rule: str) -> None:
    """Raise ``ValueError`` naming the record, the field, its value and the rule broken."""
    if not cond:
        value = getattr(record, name)
        raise ValueError(f"{type(record).__name__}.{name} = {value!r}: must be {rule}")


def positive(record: object, *names: str) -> None:
    for name in names:
        v = getattr(record, name)
        require(isinstance(v, int | float) and math.isfinite(v) and v > 0, record, name, "> 0")


def non_negative(record: object, *names: str) -> None:
    for name in names:
        v = getattr(record, name)
        require(isinstance(v, int | float) and math.isfinite(v) and v >= 0, record, name, ">= 0")
