"""Run the drive model: validate, pack, call the jitted kernel, wrap the result.

:func:`simulate` is the general entry (any axes, any profile, sampled setpoints, loads,
gantry coupling). Named scenarios are in :mod:`sim_core.scenarios`, flat parameter names in
:mod:`sim_core.parameters` (re-exported here).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from . import _kernel
from ._pack import pack_axes
from .control import SolverConfig
from .machines import GANTRY_AXES, Axis, GantryParams
from .parameters import parameter_names, with_overrides
from .profiles import LoadTable, Profile
from .results import SimulationError, SimulationResult

__all__ = ["MAX_DURATION_S", "parameter_names", "simulate", "with_overrides"]

MAX_DURATION_S = 120.0
"""Longest simulated window accepted, s (keeps a request bounded)."""


def _pack_loads(
    axes: Sequence[Axis], loads: Mapping[str, Sequence[LoadTable]] | Sequence[LoadTable] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = len(axes)
    per_axis: list[dict[str, LoadTable]] = [{} for _ in range(n)]
    for i, ax in enumerate(axes):
        tables: Sequence[LoadTable]
        if loads is None:
            tables = ()
        elif isinstance(loads, Mapping):
            tables = loads.get(ax.name, ())
        else:
            tables = loads
        for tab in tables:
            if tab.at in per_axis[i]:
                raise ValueError(f"axis {ax.name}: more than one LoadTable at {tab.at!r}")
            per_axis[i][tab.at] = tab
    if isinstance(loads, Mapping):
        unknown = set(loads) - {a.name for a in axes}
        if unknown:
            raise ValueError(f"loads given for axes not simulated: {sorted(unknown)}")
    out = []
    for at in ("motor", "load"):
        tabs = [p.get(at, LoadTable((0.0,), (0.0,), at)) for p in per_axis]
        m = max(len(t.t) for t in tabs)
        tt = np.zeros((n, m))
        vv = np.zeros((n, m))
        for i, tab in enumerate(tabs):
            k = len(tab.t)
            tt[i, :k], vv[i, :k] = tab.t, tab.value
            tt[i, k:], vv[i, k:] = tab.t[-1], tab.value[-1]
        out += [tt, vv]
    return out[0], out[1], out[2], out[3]


def simulate(
    axes: Axis | Sequence[Axis],
    setpoint: Profile | Sequence[Profile] | Mapping[str, Profile],
    duration_s: float,
    *,
    x_start: float | Sequence[float] | None = None,
    loads: Mapping[str, Sequence[LoadTable]] | Sequence[LoadTable] | None = None,
    gantry: GantryParams | None = None,
    gantry_pair: tuple[str, str] = GANTRY_AXES,
    solver: SolverConfig | None = None,
    excitation: np.ndarray | None = None,
    rigid: bool = False,
    check_travel: bool = True,
    py_func: bool = False,
) -> SimulationResult:
    """Simulate one or more axes (SI in and out).

    Parameters
    ----------
    axes : Axis or sequence of Axis
        E.g. ``GEISS_AXES["X"]`` or ``[GEISS_AXES["Y1"], GEISS_AXES["Y2"]]``.
    setpoint : profile, one per axis, or mapping axis name -> profile
        Any :mod:`sim_core.profiles` profile; a single profile drives every axis. A
        :class:`~sim_core.profiles.Sampled` profile replays a recorded set position.
    duration_s : float
        Simulated time in s (at most ``MAX_DURATION_S``).
    x_start : float or sequence, optional
        Start position(s) of the load, m | rad, at rest with relaxed springs; default the
        profile's ``x0`` (first sample for a sampled setpoint).
    loads : sequence of LoadTable or mapping axis name -> sequence, optional
        External loads; at most one table per axis at the motor and one at the load.
    gantry : GantryParams, optional
        Couple the two axes named in ``gantry_pair`` (master, slave) through the beam; the
        master's measured position closes both position loops.
    gantry_pair : (str, str)
        Names of the gantry's master and slave axes, default ``("Y1", "Y2")``.
    solver : SolverConfig, optional
        Rates, sub-steps, PWM, recording period.
    excitation : ndarray, optional
        Extra torque setpoint (N m) per speed-control period, shape ``(n_w,)`` or
        ``(n_w, n_axes)``, added at the speed-controller output (frequency sweeps).
    rigid : bool
        Treat every drive train as rigid (one mass; for the simplified-loop checks).
    check_travel : bool
        Refuse a start or setpoint outside the axes' travel (``x_min``/``x_max``). A replay of
        a recorded trace passes False: what the machine did is not refused, the travel is
        a check that warns (the backend's comparison says so).
    py_func : bool
        Run the plain-Python version of the kernel (slow; for equivalence tests).

    Returns
    -------
    SimulationResult
        Records at ``t = T_rec, 2 T_rec, ...``; every signal at its ``t``: the states, the
        setpoint ``x_ref`` (between position-control periods interpolated linearly) and the
        following error ``e = x_ref - x_meas`` of the position loop's measurement.

    Raises
    ------
    ValueError
        Bad input, naming the field.
    SimulationError
        A state diverged; the message names the axis, the state and the time.

    Examples
    --------
    >>> from sim_core import GEISS_AXES, Ramp, simulate
    >>> r = simulate(GEISS_AXES["Y1"], Ramp(target=0.2, v=0.25), 1.0)
    >>> round(float(r.e.max()) * 1e3, 2)  # following error v / kv in mm: 0.25 m/s / 25 1/s
    10.0
    """
    solver = solver or SolverConfig()
    axes_t: tuple[Axis, ...] = (axes,) if isinstance(axes, Axis) else tuple(axes)
    if not axes_t:
        raise ValueError("axes: at least one axis is required")
    names = [a.name for a in axes_t]
    if len(set(names)) != len(names):
        raise ValueError(f"axes: names must be unique, got {names}")
    n = len(axes_t)
    if not (isinstance(duration_s, int | float) and 0.0 < duration_s <= MAX_DURATION_S):
        raise ValueError(f"duration_s = {duration_s!r}: must be in (0, {MAX_DURATION_S}] s")
    if isinstance(setpoint, Mapping):
        missing = [nm for nm in names if nm not in setpoint]
        if missing:
            raise ValueError(f"setpoint: no profile for axes {missing}")
        profiles = [setpoint[nm] for nm in names]
    elif isinstance(setpoint, Sequence) and not isinstance(setpoint, str):
        profiles = list(setpoint)
        if len(profiles) != n:
            raise ValueError(f"setpoint: {len(profiles)} profiles for {n} axes")
    else:
        profiles = [setpoint] * n
    for i, prof in enumerate(profiles):
        if not callable(getattr(prof, "sample", None)):
            raise ValueError(
                f"setpoint of axis {names[i]}: {type(prof).__name__} is not a profile "
                "(use sim_core.profiles: Step, Ramp, Trapezoid, ..., Sampled)"
            )
    if gantry is not None and not all(g in names for g in gantry_pair):
        raise ValueError(f"gantry: axes {gantry_pair} must both be simulated, got {names}")

    n_steps = round(duration_s / solver.T_c)
    n_pos = n_steps // solver.n_position + 2
    t_pos = np.arange(n_pos) * solver.T_x
    x_ref = np.empty((n_pos, n))
    v_ref = np.empty((n_pos, n))
    a_ref = np.empty((n_pos, n))
    for i, prof in enumerate(profiles):
        x_ref[:, i], v_ref[:, i], a_ref[:, i] = prof.sample(t_pos)
    if x_start is None:
        x0 = x_ref[0].copy()
        for i, prof in enumerate(profiles):
            x0[i] = getattr(prof, "x0", x_ref[0, i])
    else:
        x0 = np.broadcast_to(np.asarray(x_start, dtype=float), (n,)).copy()
    for i, ax in enumerate(axes_t if check_travel else ()):
        lo, hi = ax.x_min, ax.x_max
        span = (hi - lo) * 1e-9
        if not (lo - span <= x0[i] <= hi + span):
            raise ValueError(
                f"x_start of axis {ax.name} = {x0[i]:g} {ax.unit}: outside [{lo:g}, {hi:g}]"
            )
        xr_min, xr_max = float(x_ref[:, i].min()), float(x_ref[:, i].max())
        if xr_min < lo - span or xr_max > hi + span:
            raise ValueError(
                f"setpoint of axis {ax.name} spans [{xr_min:g}, {xr_max:g}] {ax.unit}: "
                f"outside the travel [{lo:g}, {hi:g}]"
            )
    P = pack_axes(axes_t, solver, gantry, gantry_pair, rigid)
    theta0 = x0 / P.train.r
    tabs = _pack_loads(axes_t, loads)
    n_w = n_steps // solver.n_speed + 2
    if excitation is None:
        exc = np.zeros((1, n))
    else:
        exc_in = np.asarray(excitation, dtype=float)
        exc_in = exc_in[:, None] if exc_in.ndim == 1 else exc_in
        if exc_in.ndim != 2 or exc_in.shape[1] not in (1, n) or exc_in.shape[0] < 2:
            raise ValueError(f"excitation: shape {exc_in.shape}, expected (n_w,) or (n_w, {n})")
        if not np.all(np.isfinite(exc_in)):
            raise ValueError("excitation: must be finite")
        exc = np.zeros((n_w, n))
        k = min(n_w, exc_in.shape[0])
        exc[:k] = exc_in[:k]
    n_dec = round(solver.T_rec / solver.T_c)
    n_rec = n_steps // n_dec
    out = np.zeros((n_rec, n, _kernel.N_SIG))
    S = _kernel.SolverArrays(
        T_c=float(solver.T_c),
        n_speed=int(solver.n_speed),
        n_position=int(solver.n_position),
        n_sub=int(solver.n_sub_pwm if solver.pwm else solver.n_sub),
        n_steps=int(n_steps),
        n_dec=int(n_dec),
        pwm=int(solver.pwm),
        f_pwm=float(solver.f_pwm),
    )
    fn = _kernel.run_python if py_func else _kernel.run
    status = fn(P, S, x_ref, v_ref, a_ref, *tabs, exc, theta0, x0, out)
    if status[0] != 0:
        t_fail = (int(status[1]) + 1) * solver.T_c
        state = _kernel.DIVERGED_STATES[int(status[3])]
        raise SimulationError(
            f"axis {names[int(status[2])]}: state {state} diverged at t = {t_fail:.6f} s "
            "(unstable gains or parameters?)"
        )
    t = (np.arange(n_rec) + 1) * solver.T_rec
    return SimulationResult(
        t=t,
        data=out,
        axes=tuple(names),
        kinds=tuple(a.kind for a in axes_t),
        gantry=tuple(gantry_pair) if gantry is not None else None,  # type: ignore[arg-type]
    )
