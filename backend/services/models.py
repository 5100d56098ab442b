"""Which drive model an axis is compared against: its preset plus its reference parameters."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Axis, ParameterSet
from sim_core import machines, with_overrides


def preset(axis: Axis) -> machines.Axis:
    """The sim_core preset of an axis (by name; the GEISS presets are the ones we have)."""
    found = machines.GEISS_AXES.get(axis.name)
    if found is None:
        known = ", ".join(machines.GEISS_AXES)
        raise ValueError(f"no drive model for axis {axis.name!r} (models exist for {known})")
    return found


def reference_set(session: Session, axis_id: int) -> ParameterSet | None:
    """The newest reference parameter set of an axis, if one was calibrated or saved."""
    return session.scalar(
        select(ParameterSet)
        .where(ParameterSet.axis_id == axis_id, ParameterSet.is_reference.is_(True))
        .order_by(ParameterSet.created_at.desc(), ParameterSet.id.desc())
        .limit(1)
    )


def model_for(session: Session, axis: Axis) -> tuple[machines.Axis, ParameterSet | None]:
    """The model to compare ``axis`` against and the parameter set it came from."""
    pset = reference_set(session, axis.id)
    model = preset(axis)
    if pset is not None:
        model = with_overrides(model, _floats(pset.values))
    return model, pset


def _floats(values: dict[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in values.items()}
