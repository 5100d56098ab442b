"""Run the drive model on a named scenario and return decimated signals for charts."""

from __future__ import annotations

import math
from typing import Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field, model_validator

import sim_core

router = APIRouter(tags=["simulation"])


class SimulateIn(BaseModel):
    axis: Literal["X", "Y1", "Y2", "Y", "Z", "B", "C"]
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
def simulate(body: SimulateIn) -> SimulateOut:
    """Simulate a GEISS axis (``Y``: the coupled gantry) with the full cascade."""
    try:
        result = sim_core.run_scenario(
            body.axis,
            body.profile,
            target=body.target_si(),
            feed_mm_min=body.feed_mm_min,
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
