"""Run the drive model on a named scenario and return decimated signals for charts."""

from __future__ import annotations

import math
from typing import Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field, ValidationInfo, field_validator, model_validator
from sqlalchemy import select

import sim_core
from backend import units
from backend.api.deps import ReadSessionDep
from backend.models import Axis, Machine
from backend.services import references
from sim_core.machines import AXIS_CHOICES, axes_for

router = APIRouter(tags=["simulation"])


class SimulateIn(BaseModel):
    machine: str | None = Field(
        None, description="simulate this machine's axis (its preset or drive template)"
    )
    axis: str = Field(
        pattern=r"^[A-Za-z][A-Za-z0-9_]{0,15}$",
        description="an axis of `machine`; without a machine a GEISS preset: X, Y1, Y2, Y "
        "(the coupled gantry), Z, B, C",
    )
    profile: Literal["step", "ramp", "trapezoid", "sine", "triangle"]
    target: float | None = Field(None, description="end position / amplitude, m | rad")
    to_mm: float | None = Field(None, description="the same in mm (linear axes)")
    to_deg: float | None = Field(None, description="the same in deg (B, C)")
    feed_mm_min: float | None = Field(None, gt=0, description="mm/min (deg/min for B, C)")
    duration_s: float | None = Field(None, gt=0)
    overrides: dict[str, float] = Field(
        default_factory=dict, description="parameters by documented name, SI"
    )
    max_points: int = Field(4000, ge=2, le=100_000)

    @field_validator("axis")
    @classmethod
    def _preset_without_machine(cls, axis: str, info: ValidationInfo) -> str:
        if info.data.get("machine") is None and axis not in AXIS_CHOICES:
            raise ValueError(
                f"{axis!r} without a machine: one of the GEISS presets "
                f"{', '.join(AXIS_CHOICES)}; give 'machine' to simulate another machine's axis"
            )
        return axis

    @model_validator(mode="after")
    def _one_target(self) -> SimulateIn:
        given = [n for n in ("target", "to_mm", "to_deg") if getattr(self, n) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of target, to_mm, to_deg (got {', '.join(given)})")
        return self

    def target_si(self) -> float | None:
        if self.to_mm is not None:
            return self.to_mm * 1e-3
        if self.to_deg is not None:
            return math.radians(self.to_deg)
        return self.target


class SimulateOut(BaseModel):
    axis: str
    profile: str
    duration_s: float
    columns: dict[str, list[float]]


@router.post("/simulate", response_model=SimulateOut)
def simulate(body: SimulateIn, session: ReadSessionDep) -> SimulateOut:
    """Simulate an axis with the full cascade: a machine's axis from its preset or drive
    template, or a GEISS preset by name (``Y``: the coupled gantry)."""
    target: str | sim_core.Axis = body.axis
    if body.machine is not None:
        row = session.scalar(
            select(Axis).join(Machine).where(Machine.name == body.machine, Axis.name == body.axis)
        )
        if row is None:
            raise HTTPException(404, f"axis {body.axis!r} of machine {body.machine!r} not found")
        try:
            target = references.preset(row)
        except ValueError as exc:
            raise HTTPException(422, str(exc)) from exc
    try:
        kind = target.kind if isinstance(target, sim_core.Axis) else axes_for(target)[0].kind
        result = sim_core.run_scenario(
            target,
            body.profile,
            target=body.target_si(),
            speed=units.feed_si(body.feed_mm_min, kind),
            duration_s=body.duration_s,
            overrides=body.overrides,
        )
    except (ValueError, sim_core.SimulationError) as exc:
        raise HTTPException(422, str(exc)) from exc
    columns = result.columns(max_points=body.max_points)
    return SimulateOut(
        axis=body.axis,
        profile=body.profile,
        duration_s=float(result.t[-1]),
        columns={k: v.tolist() for k, v in columns.items()},
    )
