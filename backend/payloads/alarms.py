"""Alarms, their rules, the AE sensor's state and the residual limits, as the API gives them
(:mod:`backend.services.alarms`); the failure-mode table (thesis Table 8-2)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field


class AlarmOut(BaseModel):
    """An alarm of an axis."""

    id: int
    source: str = Field(description="the rule that raised it, e.g. ae_high_wear, drift:F_c")
    severity: str = Field(description="alarm | warning")
    status: str = Field(description="active | acknowledged | cleared")
    message: str
    explanation: dict[str, Any] = Field(
        description="what triggered it (records, uploads, values) and its likely_causes"
    )
    sensor_doubtful: bool = Field(description="the AE sensor's checks put it in doubt")
    raised_at: datetime
    acknowledged_at: datetime | None
    acknowledged_by: str | None
    cleared_at: datetime | None


class AlarmWithAxisOut(AlarmOut):
    """An alarm with the machine and axis it belongs to (``GET /alarms``)."""

    machine: str
    axis: str


class SensorStateOut(BaseModel):
    """Bayesian AE sensor / coupling health from the current mounting's pencil-lead checks."""

    p_faulty: float = Field(description="probability the sensor or its coupling is faulty")
    doubtful: bool
    mounting: int
    checks: int = Field(description="checks of the current mounting")


class AERule(BaseModel):
    """``ae_high_wear`` / ``ae_elevated``: load factor confidently above ``limit``."""

    enabled: bool
    limit: float = Field(description="load factor, 1")
    confidence: float
    severity: str
    n: int = Field(description="debounce: n of the last m records")
    m: int
    k: int = Field(description="clear after k records below")


class ResidualRule(BaseModel):
    """``residual``: a signal's residual rms above ``factor`` x its reference rms."""

    enabled: bool
    signal: str
    factor: float
    severity: str
    n: int
    m: int
    k: int


class DriftRule(BaseModel):
    """``drift``: fitted parameters that moved more than ``relative`` from the reference."""

    enabled: bool
    parameters: list[str]
    relative: float
    severity: str


class AlarmRulesOut(BaseModel):
    """An axis's alarm rules (defaults merged with its own settings)."""

    ae_high_wear: AERule
    ae_elevated: AERule
    residual: ResidualRule
    drift: DriftRule


class ResidualRuleSummary(BaseModel):
    enabled: bool
    signal: str
    factor: float
    severity: str


class SignalLimit(BaseModel):
    rms_limit: float = Field(description="SI unit of the signal")
    reference_rms: float
    factor: float
    unit: str


class ResidualLimitsOut(BaseModel):
    """The limits the residual rule holds residuals to (:func:`backend.services.alarms.
    residual_limits`); ``signals`` empty and ``why`` said while there is none."""

    rule: ResidualRuleSummary
    reference_set_id: int | None
    signals: dict[str, SignalLimit]
    why: str | None


class FailureModeOut(BaseModel):
    """One row of thesis Table 8-2."""

    key: str
    component: str
    function: str
    mode: str
    root_causes: list[str]
    effect: str
    detection: list[str]
    source: str
