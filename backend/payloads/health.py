"""Health of an axis: the stored ``health`` result (load factor per AE record against its
baseline, :func:`backend.services.health.assess`) and the views built from it
(``GET .../health``, ``GET .../trends``, baselines).

A record assessed without a baseline has no load factor: its ``a`` ... ``f_w_band`` are
left out of the stored JSON (``model_dump(exclude_unset=True)``), not stored as null.
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.payloads.alarms import AlarmOut, SensorStateOut
from backend.payloads.life import LifeOut

AEClass = Literal["smooth", "normal", "elevated", "high_wear"]  # sim_core.health.AEClass
WorkStateName = Literal["normal", "flagged", "unknown"]  # sim_core.health.WorkState


class BaselineRef(BaseModel):
    """The baseline a capture was held against: its mean RMS with ``s / sqrt(n)``, V."""

    id: int
    value: float = Field(description="V")
    u: float = Field(description="standard uncertainty of the mean, V")
    n: int = Field(description="baseline records")


class BudgetInputs(BaseModel):
    """What the GUM budget of every record of one upload shares."""

    baseline: BaselineRef
    feed_mm_min: float | None = Field(description="the upload's feed; null with the next")
    baseline_feed_mm_min: float | None = Field(description="the baseline's feed")
    terms: list[str] = Field(description="Table 6-5 terms in the budget")


class RepeatabilityOut(BaseModel):
    """A record's repeatability (:class:`sim_core.health.Repeatability`)."""

    u_rel: float = Field(description="relative standard uncertainty of one record's RMS, 1")
    dof: float | None = Field(description="degrees of freedom; null: taken as known")
    n: int
    source: str


class NormalWork(BaseModel):
    """The thesis's "normal work" rule for one record (sec. 8.1.4)."""

    state: WorkStateName
    reasons: list[str]


class HealthRecord(BaseModel):
    """One assessed AE record."""

    index: int = Field(description="record index in the upload")
    time: str = Field(description="when it was taken (ISO 8601)")
    rms: float | None = Field(description="V")
    spike: bool = Field(description="an electromagnetic spike: kept, never decided on")
    a: float | None = Field(None, description="load factor RMS / baseline, 1")
    u: float | None = Field(None, description="combined standard uncertainty of a, 1")
    u_rel: float | None = None
    dof: float | None = Field(None, description="effective degrees of freedom; null: infinite")
    coverage_factor: float | None = None
    interval_95: list[float] | None = Field(None, description="95 % interval of a")
    repeatability: RepeatabilityOut | None = None
    cls: AEClass | None = Field(None, description="Table 8-3 class of a")
    confident_cls: AEClass | None = Field(None, description="highest class exceeded at 95 %")
    p_exceed: dict[str, float] | None = Field(None, description="P(a > 2x, 3x, 5x)")
    f_w: float | None = Field(None, description="life load factor of the class (Table 8-3)")
    f_w_band: list[float] | None = Field(None, description="f_w at the ends of the interval")
    normal_work: NormalWork


class HealthPayload(BaseModel):
    """Stored ``health`` result of one AE upload."""

    baseline_id: int | None
    direction: str | None
    feed_mm_min: float | None
    budget_inputs: BudgetInputs | None
    records: list[HealthRecord]


# --- views -------------------------------------------------------------------------------


class BudgetRow(BaseModel):
    name: str
    symbol: str
    value: float
    u: float
    unit: str
    sensitivity: float = Field(description="c_i = da/dx_i")
    contribution: float = Field(description="|c_i| u, unit of a")
    share: float = Field(description="share of u_c^2")
    dof: float | None = Field(description="null: exactly known")
    kind: str = Field(description="A | B")
    source: str


class BudgetOut(BaseModel):
    """The GUM budget of one assessed record (:func:`backend.services.health.budget_view`)."""

    a: float
    u: float
    u_rel: float
    dof: float | None
    confidence: float
    coverage_factor: float
    interval: list[float]
    law: str
    rows: list[BudgetRow]


class LoadFactorOut(BaseModel):
    """The load factor of the newest assessed record."""

    value: float
    u: float
    u_rel: float | None
    dof: float | None
    coverage_factor: float | None
    interval_95: list[float] | None
    p_exceed: dict[str, float] | None
    upload_id: int
    record: int
    time: str
    budget: BudgetOut | None


class NormalWorkLimits(BaseModel):
    feed_mm_min: float
    load_factor: float


class NormalWorkSummary(BaseModel):
    """The "normal work" rule over an axis's records (spikes left out)."""

    state: WorkStateName
    reasons: list[str]
    upload_id: int | None
    record: int | None
    feed_mm_min: float | None
    load_factor: float | None
    counts: dict[str, int] = Field(description="records per state")
    limits: NormalWorkLimits
    source: str


class AxisHealthOut(BaseModel):
    """``GET /machines/{machine}/axes/{axis}/health``."""

    model_config = ConfigDict(populate_by_name=True)

    machine: str
    axis: str
    class_: AEClass | Literal["unknown"] = Field(alias="class")
    confident_class: AEClass | Literal["unknown"]
    load_factor: LoadFactorOut | None
    normal_work: NormalWorkSummary
    records_assessed: int
    spikes_excluded: int
    alarms: list[AlarmOut]
    sensor: SensorStateOut | None
    life: LifeOut


class BaselineOut(BaseModel):
    id: int
    feature: str
    direction: str | None
    feed_mm_min: float | None
    value: float
    u: float
    n: int
    upload_ids: list[int]
    active: bool
    created_at: datetime


class TrendPoint(BaseModel):
    time: str
    value: float | None = Field(description="the feature asked for")
    feed_mm_min: float | None
    upload_id: int
    record: int
    a: float | None
    cls: AEClass | None
    p_exceed: dict[str, float] | None
    spike: bool


class TrendsOut(BaseModel):
    """``GET .../trends``: a feature of every AE record over time, with the baseline."""

    feature: Literal["rms", "energy", "kurtosis", "a"]
    direction: Literal["+", "-"] | None
    points: list[TrendPoint]
    baseline: BaselineOut | None
    thresholds: dict[str, float] | None = Field(description="'2x' ... -> value of the feature")
    feed_exponent: float = Field(description="k of RMS ~ feed^k (Table 7-3)")
