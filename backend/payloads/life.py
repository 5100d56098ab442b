"""The life of a ballscrew axis: the stored ``duty`` of a replayed trace and the two lives
of ``GET .../health`` (:mod:`backend.services.life` computes them): fatigue life (ISO
3408-5) and the wear forecast, side by side and never merged (issue 15)."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Literal

from pydantic import BaseModel, Field

HISTORY = 20  # newest duty records listed in the payload, each with its own f_w


class DutyPayload(BaseModel):
    """Stored ``duty`` result: the load spectrum of one replayed trace (ISO 3408-5 inputs)."""

    F_m_N: float = Field(description="cubic-mean axial nut force, N")
    n_m_rpm: float = Field(description="time-mean nut speed, rpm")
    revolutions: float = Field(description="nut revolutions")
    duration_s: float = Field(description="replayed time, s")


class FatigueStatus(StrEnum):
    OK = "ok"
    NO_DUTY = "no_duty"  # no replayed trace of this axis yet
    NOT_APPLICABLE = "not_applicable"  # a rotary axis: no ballscrew nut


class ForecastStatus(StrEnum):
    AHEAD = "ahead"  # the forecast crossing lies after now
    OVERDUE = "overdue"  # the forecast crossing is already past
    NO_UPWARD_TREND = "no_upward_trend"  # the load factor does not rise: no crossing
    TOO_FEW_CAPTURES = "too_few_captures"  # fewer than 3 assessed captures at distinct times


class DutyRecordOut(BaseModel):
    """One duty record (a replayed trace) and what it spent, at the f_w of its own time."""

    upload_id: int
    start: datetime = Field(description="when the trace was recorded (else received)")
    duration_s: float = Field(description="traced time, s")
    F_m_N: float = Field(description="cubic-mean axial nut force, N")
    n_m_rpm: float = Field(description="time-mean nut speed, rpm")
    revolutions: float = Field(description="nut revolutions")
    f_w: float = Field(description="life load factor valid at the record's end (Table 8-3)")
    f_w_band: tuple[float, float] = Field(description="f_w at the 95 % ends of the load factor")
    f_w_from: datetime | None = Field(
        description="time of the AE capture whose class gave f_w; null: none yet, f_w = 1.0"
    )
    consumed_fraction: float = Field(description="share of the rating life this record used")


class FatigueLifeOut(BaseModel):
    """Fatigue life (ISO 3408-5, eq. 8-2..8-4) spent over the recorded duty."""

    status: FatigueStatus
    basis: str = Field(description="what the numbers rest on, in words")
    standard: Literal["ISO 3408-5"] = "ISO 3408-5"
    nut: str | None = Field(description="the ballscrew nut; null on a rotary axis")
    C_a_N: float | None = Field(description="dynamic axial load rating, N")
    C_a_source: str | None = Field(description="where C_a comes from")
    a_1: float = Field(description="reliability factor (1.0: 90 % reliability, eq. 8-1)")
    records: int = Field(description="duty records (replayed traces)")
    records_before_first_class: int = Field(
        description="of them, recorded before any AE class: counted at f_w = 1.0"
    )
    recorded_hours: float | None = Field(description="traced time of all records, h")
    first_record: datetime | None
    last_record: datetime | None
    F_m_N: float | None = Field(description="cubic-mean axial load over all records, N")
    n_m_rpm: float | None = Field(description="time-mean nut speed over all records, rpm")
    f_w_m: float | None = Field(description="equivalent f_w of the records (each at its own)")
    f_w_now: float = Field(description="f_w of the newest AE class: what new duty is spent at")
    L_h: float | None = Field(
        description="basic life of the recorded duty, h (L / 60 n_m, eq. 8-3); null: no load"
    )
    L_h_band: tuple[float | None, float | None] | None = Field(
        description="L_h at the high and low ends of each record's f_w band, h"
    )
    consumed_fraction: float | None = Field(description="Miner sum of the records, 1 (1: used)")
    consumed_band: tuple[float, float] | None = Field(
        description="consumed_fraction at the low and high ends of each record's f_w band"
    )
    history: list[DutyRecordOut] = Field(description=f"the newest {HISTORY} records")


class WearForecastOut(BaseModel):
    """Wear forecast: the AE load-factor trend to the 5x class, counted from ``now``."""

    status: ForecastStatus
    basis: str = Field(description="what the numbers rest on, in words")
    threshold: float = Field(description="load factor whose crossing ends the useful life")
    captures: int = Field(description="assessed AE captures in the trend (spikes excluded)")
    first_capture: datetime | None
    last_capture: datetime | None
    model: Literal["linear", "exponential"] | None = Field(description="trend chosen by AIC")
    level: float = Field(description="two-sided probability of the band")
    interval: Literal["prediction", "confidence"]
    now: datetime = Field(description="the time the RUL is counted from (the request)")
    rul_h: float | None = Field(description="hours from now to the crossing; 0 when overdue")
    rul_band_h: tuple[float, float | None] | None = Field(
        description="band of rul_h, h; upper null: no upper end (the rise is not significant)"
    )
    crossing_date: datetime | None = Field(description="when the trend reaches the threshold")
    crossing_band: tuple[datetime | None, datetime | None] | None = Field(
        description="band of the crossing date; null: open on that side"
    )
    overdue: bool = Field(description="the forecast crossing is already past")
    overdue_h: float | None = Field(description="hours since the forecast crossing")


class LifeOut(BaseModel):
    """The two named lives of an axis (the ``life`` part of ``GET .../health``)."""

    fatigue: FatigueLifeOut
    wear_forecast: WearForecastOut
