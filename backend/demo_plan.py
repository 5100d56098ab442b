"""The demo machine's year, as data: which file is recorded when, on which axis, and what
the engineer does after it (calibrate, make a baseline).

Every story runs through the product's own pipeline when :mod:`backend.demo` stores the
files: upload -> comparison / AE features -> calibration / baseline -> health -> alarms.

- X (carriage on the beam): the wear story. Its friction (Coulomb, static, viscous)
  rises over 2026; every trace is calibrated, so the parameter history shows the rise, the
  comparison's i_q residual grows, and the drift rule raises ``drift:F_c`` once the fit
  is more than 20 % (and significantly) above the January reference. Its AE rises mildly.
- Y1 + Y2 (the gantry): a reference trace of Y1 alone, then traces of both sides,
  replayed through the coupled gantry model (skew residual). AE on both nuts monthly
  after a January baseline: Y1's nut wears (load factor towards 4.6x: the ``ae_elevated``
  warning and a forecast of when 5x comes), Y2 stays healthy.
- Z, B, C: healthy; a reference calibration in January, later traces compared against
  it, a short AE history. B and C are rotary: their traces are in degrees, as the
  control writes them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import partial
from typing import Any

from backend.demo_ae import ae_capture_csv
from backend.demo_traces import AXIS_NUMBERS, gantry_trace_xml, simulated_trace_xml
from sim_core.machines import GANTRY_AXES, GEISS_AXES
from sim_core.parameters import model_parameters

YEAR = 2026
FEED_MM_MIN = 10000.0  # every linear demo move and AE capture (Table 7-3's middle feed)
# Rotary demo moves: 0.5 rad out and back at 0.5 rad/s (1719 deg/min), chosen well inside
# B's +-100 deg and the FHA's rated speed (motor 24 rad/s through ratio 50).
ROTARY_DISTANCE = 0.5  # rad
ROTARY_SPEED = 0.5  # rad/s

# X's friction factor by month of its quarterly trace (1.0: the preset, sim_core.machines):
# chosen to cross the drift rule's 20 % between April and July, as a worn guide or screw
# would. Quarterly, not monthly: each calibration is seconds of job time at start-up.
X_FRICTION = {1: 1.0, 4: 1.12, 7: 1.25, 10: 1.4}
X_FRICTION_PARAMS = ("F_c", "F_s", "sigma")
# AE load factors (x baseline noise) of the monthly gantry captures, Feb..Nov (13 points
# a side with the baseline's three): Y1 accelerates towards 4.6x (3x "elevated" in late
# summer, 5x not yet reached: the wear forecast has something to forecast); Y2 stays
# within normal scatter. Monthly, not more often: each capture is a job at start-up.
AE_DAYS = (15,)
AE_MONTHS = range(2, 12)
Y1_WEAR_END = 4.6
Y2_WEAR_END = 1.15
# The other axes' AE: January baseline, then April, July and October.
AE_QUARTERS = (4, 7, 10)
OTHER_WEAR = {
    "X": (1.3, 1.7, 2.3),
    "Z": (1.0, 1.02, 0.98),
    "B": (1.0, 1.05, 1.0),
    "C": (1.0, 0.97, 1.03),
}

Job = tuple[str, str, dict[str, Any]]  # (axis the job runs on, kind, args)


@dataclass(frozen=True)
class DemoItem:
    """One generated file: name, recording time, the upload form's fields, how to make
    its bytes, and the jobs to queue once it is stored."""

    filename: str
    when: datetime
    axis: str
    make: Callable[[], bytes] = field(repr=False)
    direction: str | None = "+"
    feed_mm_min: float | None = FEED_MM_MIN
    options: Mapping[str, str] = field(default_factory=dict)
    jobs: tuple[Job, ...] = ()
    partners: tuple[str, ...] = ()
    """Further axes the file holds (each stored as one more upload)."""


def _at(month: int, day: int, hour: int = 9) -> datetime:
    return datetime(YEAR, month, day, hour, 30, tzinfo=UTC)


def _is_rotary(axis: str) -> bool:
    return GEISS_AXES[axis].kind == "rotary"


def _calibrate(axis: str, when: datetime, reference: bool, what: str) -> Job:
    kind = "reference" if reference else "fit"
    return (
        axis,
        "calibrate",
        {"reference": reference, "name": f"{axis} {kind} {when:%Y-%m} (demo data, {what})"},
    )


def trace_items() -> list[DemoItem]:
    items = []
    for month, factor in X_FRICTION.items():
        when = _at(month, 12 if month == 1 else 9)
        overrides = {p: factor * preset_value("X", p) for p in X_FRICTION_PARAMS}
        what = "healthy" if factor == 1.0 else f"friction +{100 * (factor - 1):.0f} %"
        items.append(
            DemoItem(
                f"DEMO-X_{when:%Y-%m-%d}_friction_x{factor:.2f}_trace.xml",
                when,
                "X",
                partial(
                    simulated_trace_xml,
                    "X",
                    overrides=overrides,
                    seed=100 + month,
                    start_time=when,
                    axis_number=AXIS_NUMBERS["X"],
                ),
                jobs=(_calibrate("X", when, month == 1, what),),
            )
        )
    master, slave = GANTRY_AXES
    # The year's first file (upload 1): a trace of the master's signals alone at
    # commissioning, its reference. Alike healthy sides hardly load the beam, so its own
    # model replays it (the coupled files below carry the skew).
    when = _at(1, 12, 8)
    items.append(
        DemoItem(
            f"DEMO-{master}_{when:%Y-%m-%d}_reference_trace.xml",
            when,
            master,
            partial(
                simulated_trace_xml,
                master,
                seed=1,
                start_time=when,
                axis_number=AXIS_NUMBERS[master],
            ),
            jobs=(_calibrate(master, when, True, "healthy"),),
        )
    )
    for month, day in ((1, 12), (6, 8), (10, 12)):
        when = _at(month, day, 10)
        ref = month == 1
        jobs = (_calibrate(slave, when, True, "healthy"),)
        items.append(
            DemoItem(
                f"DEMO-{master}_{slave}_gantry_{when:%Y-%m-%d}_trace.xml",
                when,
                master,
                partial(gantry_trace_xml, seed=200 + month, start_time=when),
                options={
                    "axis_map": f"{AXIS_NUMBERS[master]}={master},{AXIS_NUMBERS[slave]}={slave}"
                },
                jobs=jobs if ref else (),
                partners=(slave,),
            )
        )
    for axis, day in (("Z", 14), ("B", 15), ("C", 15)):
        rotary = _is_rotary(axis)
        for month in (1, 6, 11):
            when = _at(month, day + (month > 1), 11)
            shape: dict[str, Any] = (
                {"distance": ROTARY_DISTANCE, "speed": ROTARY_SPEED} if rotary else {}
            )
            items.append(
                DemoItem(
                    f"DEMO-{axis}_{when:%Y-%m-%d}_trace.xml",
                    when,
                    axis,
                    partial(
                        simulated_trace_xml,
                        axis,
                        seed=300 + 10 * month + len(items),
                        start_time=when,
                        axis_number=AXIS_NUMBERS[axis],
                        **shape,
                    ),
                    feed_mm_min=None if rotary else FEED_MM_MIN,
                    jobs=(_calibrate(axis, when, True, "healthy"),) if month == 1 else (),
                )
            )
    return items


def preset_value(axis: str, name: str) -> float:
    """A preset's parameter by its flat sim_core name (the value the demo scales)."""
    return float(model_parameters(GEISS_AXES[axis])[name][0])


def _capture(
    axis: str, when: datetime, wear: float, seed: int, jobs: tuple[Job, ...] = ()
) -> DemoItem:
    feed = None if _is_rotary(axis) else FEED_MM_MIN
    return DemoItem(
        f"DEMO-{axis}_plus_AE_{when:%Y-%m-%d}.csv",
        when,
        axis,
        partial(ae_capture_csv, feed, seed, wear=wear),
        feed_mm_min=feed,
        jobs=jobs,
    )


def ae_items() -> list[DemoItem]:
    """Per axis: three healthy January captures, the baseline from them, then the series."""
    items = []
    for k, axis in enumerate(GEISS_AXES):
        healthy = [_at(1, day, 8) for day in (13, 20, 27)]
        names = [f"DEMO-{axis}_plus_AE_{w:%Y-%m-%d}.csv" for w in healthy]
        for j, when in enumerate(healthy):
            last = j == len(healthy) - 1
            jobs: tuple[Job, ...] = ((axis, "baseline", {"upload_names": names}),) if last else ()
            items.append(_capture(axis, when, 1.0, 1000 * k + j, jobs))
        if axis in GANTRY_AXES:
            # Y2 an hour before Y1: the newest capture of all is the worn side's
            hour = 7 if axis == GANTRY_AXES[1] else 8
            times = [_at(m, d, hour) for m in AE_MONTHS for d in AE_DAYS]
            end = Y1_WEAR_END if axis == GANTRY_AXES[0] else Y2_WEAR_END
            for j, when in enumerate(times):
                s = (j + 1) / len(times)
                items.append(_capture(axis, when, 1.0 + (end - 1.0) * s**1.5, 1000 * k + 10 + j))
        else:
            for j, (month, wear) in enumerate(zip(AE_QUARTERS, OTHER_WEAR[axis], strict=True)):
                items.append(_capture(axis, _at(month, 20, 8), wear, 1000 * k + 10 + j))
    return items


def expected_uploads() -> int:
    """How many uploads the demo makes: one per file and per further axis a file holds."""
    return sum(1 + len(i.partners) for i in plan())


def plan() -> list[DemoItem]:
    """Every demo file, in recording order (so their jobs run in the order of the year)."""
    return sorted(trace_items() + ae_items(), key=lambda i: (i.when, i.filename))
