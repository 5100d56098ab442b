"""Display units at the edge: SI inside, mm / deg / arcsec / rpm on screen and in messages."""

from __future__ import annotations

import math
from collections.abc import Callable

MM_PER_M = 1e3
DEG_PER_RAD = 180.0 / math.pi
ARCSEC_PER_RAD = 3600.0 * DEG_PER_RAD
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
MM_MIN_PER_M_S = 60e3  # a feed of 1 m/s is 60000 mm/min


def mm_min(speed_m_s: float | None) -> float | None:
    """A feed in m/s as mm/min (the unit of CNC programs and of the thesis), ``None`` kept."""
    return None if speed_m_s is None else speed_m_s * MM_MIN_PER_M_S


def m_s(feed_mm_min: float | None) -> float | None:
    """A feed in mm/min as m/s, ``None`` kept."""
    return None if feed_mm_min is None else feed_mm_min / MM_MIN_PER_M_S


def feed_si(feed_per_min: float | None, kind: str) -> float | None:
    """A feed as a CNC program gives it (mm/min; deg/min on a rotary axis) in m/s | rad/s,
    ``None`` kept."""
    if feed_per_min is None:
        return None
    return math.radians(feed_per_min / 60.0) if kind == "rotary" else feed_per_min / MM_MIN_PER_M_S


def position_text(kind: str) -> Callable[[float], str]:
    """A formatter of SI positions of an axis kind: ``-300.000 mm`` or ``12.500 deg``."""
    if kind == "rotary":
        return lambda x: f"{x * DEG_PER_RAD:.3f} deg"
    return lambda x: f"{x * MM_PER_M:.3f} mm"


def position_scale(kind: str) -> tuple[float, str]:
    """Factor and unit that turn an SI position (m | rad) into the screen's (mm | deg)."""
    return (DEG_PER_RAD, "deg") if kind == "rotary" else (MM_PER_M, "mm")
