"""Measured vs model: the stored ``comparison`` result of a trace
(:func:`backend.services.comparison.run_compare_job`) and ``GET /uploads/{id}/comparison``.

Residual metrics, moves and units come from :meth:`sim_core.residuals.Comparison.
to_payload` (SI, NaN as null). Optional fields a comparison does not have (no gantry
partner: no ``skew_partner``) are left out of the stored JSON and of the answer
(``exclude_unset``), as before the models.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from backend.payloads.alarms import ResidualLimitsOut


class ComparisonDone(BaseModel):
    """A trace replayed through the axis's reference model, with the residuals' metrics."""

    status: Literal["done"]
    axis: str
    model: str = Field(description="the reference model: full | reduced")
    parameter_set_id: int | None
    duration_s: float = Field(description="compared time, s")
    kind: str = Field(description="linear | rotary")
    signals: list[str] = Field(description="the compared signals (and skew)")
    units: dict[str, str] = Field(description="signal -> SI unit")
    position_signal: str | None = Field(description="the position the moves are judged on")
    e_derived: bool = Field(description="following error from setpoint - actual position")
    n_samples: int
    metrics: dict[str, dict[str, float | None]] = Field(
        description="signal -> rms, mean, std, max_abs, p50, p95, p99, measured_rms, explained"
    )
    moves_measured: dict[str, Any] = Field(description="moves, stops, reversals, summary")
    moves_model: dict[str, Any]
    warnings: list[str] = Field(default_factory=list, description="travel and gantry notes")
    skew_partner: str | None = Field(None, description="the other side of the gantry")
    skew_model: str | None = Field(None, description="how the skew was modelled")
    overrides: dict[str, float] | None = Field(
        None, description="parameters edited for this re-run (POST .../compare only)"
    )


class Action(BaseModel):
    """An API call that would make the missing thing."""

    label: str
    method: str
    path: str
    body: dict[str, Any]


class ComparisonNoReference(BaseModel):
    """A trace whose axis has no reference model yet: what to do instead."""

    status: Literal["no_reference"]
    axis: str
    message: str
    action: Action
    warnings: list[str]


ComparisonPayload = Annotated[ComparisonDone | ComparisonNoReference, Field(discriminator="status")]


class SeriesPair(BaseModel):
    t: list[float] = Field(description="s")
    v: list[float] = Field(description="SI unit of the signal")


class ComparisonOut(BaseModel):
    """``GET /uploads/{id}/comparison`` and ``POST .../compare`` (not stored)."""

    upload_id: int
    created_at: str | None = Field(description="when it was stored (ISO 8601); null: a re-run")
    metrics: ComparisonPayload
    signals: dict[str, dict[str, SeriesPair]] = Field(
        description="signal -> measured | model | residual | demand -> series"
    )
    limits: ResidualLimitsOut | None = Field(description="null: the upload names no axis")
