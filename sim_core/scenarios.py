"""Named scenarios on the GEISS axes (what the CLI and the API run), and the JIT warm-up."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from .control import SolverConfig
from .machines import AXIS_CHOICES, GANTRY_AXES, GEISS_AXES, GEISS_GANTRY, Axis, axes_for
from .parameters import with_overrides
from .profiles import LoadTable, Profile, Ramp, Sine, Step, Trapezoid, Triangle
from .results import SimulationResult
from .simulation import MAX_DURATION_S, simulate

__all__ = ["AXIS_CHOICES", "PROFILES", "run_scenario", "warm_up"]

PROFILES = ("step", "ramp", "trapezoid", "sine", "triangle")
"""Profile names a scenario accepts."""

MAX_RECORDS = 20_000
"""Most recorded samples per signal of a named scenario (the recording period grows)."""


def _scenario_profile(
    kind: str, profile: str, x0: float, target: float | None, v: float, a_max: float
) -> Profile:
    lin = kind == "linear"
    t0 = 0.01
    defaults = {  # end/peak position relative to the start, m | rad
        "step": 0.01 if lin else math.radians(5.0),
        "ramp": 0.1 if lin else math.radians(45.0),
        "trapezoid": 0.5 if lin else math.radians(90.0),
        "sine": 0.01 if lin else math.radians(10.0),
        "triangle": 0.05 if lin else math.radians(30.0),
    }
    x1 = x0 + defaults[profile] if target is None else target
    if x1 == x0:
        raise ValueError(f"target = {target!r}: must differ from the start position {x0:g}")
    if profile == "step":
        return Step(x1, x0, t0)
    if profile == "ramp":
        return Ramp(x1, v, x0, t0)
    if profile == "trapezoid":
        return Trapezoid(x1, v, a_max, x0, t0)
    if profile == "sine":
        # one period from x0 up to the target and back: x0 + A (1 - cos) / 2, peak speed v
        half = 0.5 * (x1 - x0)
        f = min(v / (2.0 * math.pi * abs(half)), 5.0)
        return Sine(half, f, x0 + half, t0, -0.5 * math.pi, cycles=1)
    return Triangle(x1 - x0, v, x0, 1, t0)


def run_scenario(
    axis: str | Axis,
    profile: str,
    *,
    target: float | None = None,
    speed: float | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, float] | None = None,
) -> SimulationResult:
    """One named scenario on a GEISS axis, starting at rest at the bottom of its travel.

    Parameters
    ----------
    axis : {"X", "Y1", "Y2", "Y", "Z", "B", "C"} or Axis
        A GEISS axis by name (``Y`` is the coupled gantry: Y1 master + Y2 slave on one
        setpoint), or any axis model, e.g. one built from a drive template.
    profile : {"step", "ramp", "trapezoid", "sine", "triangle"}
    target : float, optional
        End position (step, ramp, trapezoid) or peak (sine, triangle) in m | rad; default a
        short move from the start. Linear axes start at ``x_min``, rotary axes at 0.
    speed : float, optional
        Feed, m/s (rotary axes: rad/s); default 1/6 m/s (10000 mm/min), pi/3 rad/s
        (3600 deg/min).
    duration_s : float, optional
        Default: the move plus 0.5 s settling.
    overrides : mapping, optional
        Parameters by flat name (see :func:`parameter_names`), e.g. ``{"kv": 40,
        "speed_feedforward": 1}``; for ``Y`` also ``Y2.<name>`` for one side.

    Examples
    --------
    >>> from sim_core import run_scenario
    >>> r = run_scenario("Y", "trapezoid", target=0.5, speed=0.5)  # 30000 mm/min
    >>> cols = r.columns(max_points=1000)
    >>> "skew_um" in cols and "Y2_following_error_um" in cols and len(cols["t_s"]) <= 1000
    True
    """
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; profiles are {', '.join(PROFILES)}")
    axes = [axis] if isinstance(axis, Axis) else axes_for(axis)
    overrides = dict(overrides or {})
    gantry = GEISS_GANTRY if axis == "Y" else None
    if gantry is not None:
        g_over = {k: overrides.pop(k) for k in list(overrides) if k in ("k_beam", "D_beam")}
        if g_over:
            gantry = dataclasses.replace(gantry, **{k: float(v) for k, v in g_over.items()})
        side = {g: {} for g in GANTRY_AXES}  # type: dict[str, dict[str, float]]
        for k in list(overrides):
            head, _, rest = k.partition(".")
            if rest and head in side:
                side[head][rest] = overrides.pop(k)
        axes = [with_overrides(with_overrides(a, overrides), side[a.name]) for a in axes]
    else:
        axes = [with_overrides(a, overrides) for a in axes]
    kind = axes[0].kind
    if speed is None:  # chosen: 10000 mm/min, the thesis's baseline feed; 3600 deg/min
        speed = 10000.0 / 60e3 if kind == "linear" else math.radians(3600.0 / 60.0)
    if not (isinstance(speed, int | float) and speed > 0):
        raise ValueError(f"speed = {speed!r}: must be > 0")
    v = float(speed)
    a_max = 2.0 if kind == "linear" else 20.0  # m/s^2 | rad/s^2, chosen
    x0 = axes[0].x_min if kind == "linear" else 0.0
    prof = _scenario_profile(kind, profile, x0, target, v, a_max)
    if duration_s is None:
        duration_s = min(prof.t_end + 0.5, MAX_DURATION_S)
    # record every 1 ms, coarser for long windows: at most MAX_RECORDS samples per signal
    T_c = SolverConfig().T_c
    n_dec = max(round(1e-3 / T_c), math.ceil(duration_s / MAX_RECORDS / T_c))
    solver = SolverConfig(T_rec=n_dec * T_c)
    return simulate(axes, prof, duration_s, gantry=gantry, solver=solver)


def warm_up() -> None:
    """Compile (or load from cache) the kernel and every path through it: call once at start."""
    ax = GEISS_AXES["Y1"]
    simulate(ax, Step(0.001), 0.002)
    simulate(ax, Step(0.001), 0.002, rigid=True, py_func=False)
    simulate(
        [GEISS_AXES["Y1"], GEISS_AXES["Y2"]],
        Step(0.001),
        0.002,
        gantry=GEISS_GANTRY,
        loads=[LoadTable((0.0, 0.001), (0.0, 1.0), "motor")],
        excitation=np.zeros(20),
        solver=SolverConfig(pwm=True),
    )
