"""Calibration: fit the parameters that wear changes to a healthy trace (ch. 9, SPEC sec. 3).

The model of an axis is driven by the trace's setpoint (:func:`~sim_core.residuals.replay`)
and chosen parameters are moved until the residuals ``measured - model``, each divided by its
signal's noise level, are least. A signal the model cannot explain down to its noise is
weighted by the misfit left instead (re-weighted as the fit goes, up to ``PASSES`` times).
How the fit is made to converge -- ideal encoders in the fitted model, parameters in units of
their standard error, Levenberg-Marquardt with Broyden updates, a stopping rule on the cost
checked with a fresh Jacobian, restarts where it did not converge -- is in
:mod:`sim_core._calibration_fit`.

What the result claims
----------------------
* Intervals (:mod:`sim_core._calibration_stats`): the covariance from the Jacobian at the
  converged point and the residual left there (batch means: heteroscedastic, correlated
  residuals; :func:`~sim_core.identifiability.batch_means_covariance`) plus what the
  encoder quantisation, left out of the fitted model, does to the estimate (a linearised
  bootstrap over the unknown phase of the grating). Where an interval spans more than
  ``PROFILE_REL`` of its value the real cost is checked at its ends; where it is not
  quadratic there the interval is the profile one (``intervals``).
* Motor and load inertia that the trace cannot tell apart (one refused by the selection,
  or after the fit a variance inflation above ``VIF_MAX`` or a standard error above
  ``POST_REL_SE_MAX``) are fitted as one, their total at the motor ``J_total``, with their
  split kept as in the start model; ``combined`` says so and gives ``J_total`` with its
  interval (also when both are fitted separately).
* Candidates the trace cannot inform are not fitted but kept at their start values, with
  the reason (``fixed``): at the start by the a priori selection
  (:func:`~sim_core.identifiability.select_identifiable`), after the fit when their
  standard error exceeds ``POST_REL_SE_MAX``.
* Convergence: ``converged``, ``cost_initial`` / ``cost`` and ``convergence`` (status,
  model runs, rounds, the decrease still promised, whether the cap was hit, restarts).

Parameters are addressed by the flat names of :func:`~sim_core.simulation.parameter_names`
(``J_total`` for the inertia pair fitted as one). A drift between two calibrations is a
change beyond both their uncertainties (:func:`significant_change` on :func:`estimates`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._calibration_fit import MAX_NFEV, Problem, Reweight, at_bound, converge
from ._calibration_params import TOTAL, ParameterMap
from ._calibration_params import tied as _overrides  # noqa: F401  (tests, old callers)
from ._calibration_select import (
    POST_REL_SE_MAX,
    RESTARTS,
    State,
    check_params,
    fixed_why,
    merge_columns,
    restart,
    revise,
    select,
)
from ._calibration_stats import PROFILE_REL, summarise
from ._calibration_trace import FIT_SIGNALS, Meter, Progress, real_rms
from ._calibration_trace import detect_feedforward as _detect_feedforward
from ._calibration_trace import fit_signals as _fit_signals
from .identifiability import RESOLUTION, noise_level
from .machines import Axis
from .residuals import json_safe
from .simulation import with_overrides

__all__ = [
    "CANDIDATES",
    "FIT_SIGNALS",
    "MODEL_VERSION",
    "POST_REL_SE_MAX",
    "PROFILE_REL",
    "CalibrationResult",
    "calibrate",
    "estimates",
    "model_fingerprint",
    "parameter_values",
    "significant_change",
]

MODEL_VERSION = "axiswatch-drive-1"
"""Version of the reference model a calibration was made with; bump it whenever the kernel,
the reduction to the two-mass model or a preset changes what a parameter set means."""

CANDIDATES = {
    "linear": ("F_c", "sigma", "F_s", "J_M", "m_L", "k_S", "D", "kv"),
    "rotary": ("T_f", "B_M", "F_c", "sigma", "F_s", "J_M", "J_L", "k_g", "D", "kv"),
}
"""Parameters that wear or setup changes, by axis kind, from which the default set is picked:
Coulomb (``F_c``, at the motor ``T_f``), viscous (``sigma``, ``B_M``) and Stribeck (``F_s``)
friction, inertia (``J_M``, load ``m_L`` | ``J_L``), the weakest stiffness (``k_S`` screw |
``k_g`` gear) and its damping ratio ``D``, the position-loop gain ``kv``. The speed-loop
gains are left out (pass them in ``params`` to fit them): on a positioning trace ``K_p_w``
acts like the inertia (variance inflation ~50 against ``J_M``), so they are taken as set on
the drive."""

PASSES = 8
"""The signals' weights are set at most this many times: at the start (by the misfit of the
start model where it is above the noise) and again during the fit whenever the misfit left
has moved by more than 25 % (no extra model runs: the cost is re-weighted in place)."""


def model_fingerprint() -> str:
    """SHA-256 (first 16 hex digits) of the model's source files, for provenance next to
    ``MODEL_VERSION`` (shows a model edited without a version bump)."""
    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in _MODEL_SOURCES:
        path = here / name
        if path.exists():  # modules come and go as the model is refactored
            h.update(name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


_MODEL_SOURCES = (
    "_arrays.py",
    "_kernel.py",
    "_pack.py",
    "_plant.py",
    "control.py",
    "friction.py",
    "machines.py",
    "mechanics.py",
    "parameters.py",
    "pmsm.py",
    "profiles.py",
    "simulation.py",
    "transforms.py",
    "residuals.py",  # replay: how a trace drives the model
)


def parameter_values(axis: Axis) -> dict[str, float]:
    """Current value of every flat-named parameter of ``axis`` (SI)."""

    def walk(obj: Any) -> dict[str, float]:
        out: dict[str, float] = {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v) and not isinstance(v, type):
                out.update(walk(v))
            elif "unit" in f.metadata:
                out[f.name] = float(v)
        return out

    return {**walk(axis.params), **walk(axis.config)}


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted parameters of one axis on one trace, SI, by flat name.

    ``values`` fitted (``J_total``: motor and load inertia fitted as one, the whole inertia
    at the motor, kg m^2), ``initial`` the start, ``stderr`` standard errors, ``ci95`` 95 %
    intervals ``(lo, hi)`` (``intervals`` says per parameter whether the linearised (Wald)
    interval held against the real cost or the profile one is given); ``combined`` the total
    inertia with its interval, which members it stands for and why; ``fixed`` the candidates
    kept at their start values and why; ``cost = 0.5 sum(r^2)`` of the noise-weighted
    residuals at the solution (``cost_initial`` at the start, same weights); ``converged``
    and ``convergence`` how the fit stopped; ``residual_rms`` per signal in its SI unit of
    the calibrated axis with its encoders (rms over the quantisation phases replayed),
    ``residual_rms_initial`` of the start model (ideal encoders); ``noise`` each signal's
    noise level and ``weights`` the level it was finally weighted by (its noise, or the
    misfit the model could not remove if larger); ``selection`` why each candidate was or
    was not fitted (empty when ``params`` were given); ``overrides`` what to pass to
    ``with_overrides`` for the calibrated model (``axis``), with a tied ``F_s``, the inertia
    members and the ``detected`` speed-feedforward setting if it was changed; ``at_bound``
    the parameters the fit pushed to a bound (``[1/10, 10]`` x start): a sign that the model
    cannot explain the trace, or that the start was far off. ``success`` is ``converged``.
    """

    axis: Axis = field(repr=False)
    params: tuple[str, ...]
    values: dict[str, float]
    initial: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray = field(repr=False)
    cost: float
    residual_rms: dict[str, float]
    residual_rms_initial: dict[str, float]
    noise: dict[str, float]
    weights: dict[str, float]
    detected: dict[str, float]
    at_bound: tuple[str, ...]
    signals: tuple[str, ...]
    n_samples: int
    n_evaluations: int
    success: bool
    message: str
    selection: dict[str, dict[str, Any]]
    overrides: dict[str, float]
    converged: bool = False
    cost_initial: float = math.nan
    convergence: dict[str, Any] = field(default_factory=dict)
    combined: dict[str, dict[str, Any]] = field(default_factory=dict)
    fixed: dict[str, dict[str, Any]] = field(default_factory=dict)
    intervals: dict[str, dict[str, Any]] = field(default_factory=dict)
    model_version: str = MODEL_VERSION
    model_fingerprint: str = field(default_factory=model_fingerprint)

    def to_payload(self) -> dict[str, Any]:
        """A JSON-safe dict (NaN/inf as None) of everything but the Axis object."""
        return dict(
            json_safe(
                {
                    "axis": self.axis.name,
                    "params": list(self.params),
                    "values": self.values,
                    "initial": self.initial,
                    "stderr": self.stderr,
                    "ci95": {k: list(v) for k, v in self.ci95.items()},
                    "correlation": self.correlation,
                    "overrides": self.overrides,
                    "cost": self.cost,
                    "cost_initial": self.cost_initial,
                    "converged": self.converged,
                    "convergence": self.convergence,
                    "combined": self.combined,
                    "fixed": self.fixed,
                    "intervals": self.intervals,
                    "residual_rms": self.residual_rms,
                    "residual_rms_initial": self.residual_rms_initial,
                    "noise": self.noise,
                    "weights": self.weights,
                    "detected": self.detected,
                    "at_bound": list(self.at_bound),
                    "signals": list(self.signals),
                    "n_samples": self.n_samples,
                    "n_evaluations": self.n_evaluations,
                    "success": self.success,
                    "message": self.message,
                    "selection": self.selection,
                    "model_version": self.model_version,
                    "model_fingerprint": self.model_fingerprint,
                }
            )
        )


Z_DRIFT = 1.959963984540054
"""Two-sided 95 % normal quantile: a drift is reported beyond it (:func:`significant_change`)."""


def significant_change(
    before: float, u_before: float, after: float, u_after: float, *, z: float = Z_DRIFT
) -> bool:
    """Whether a fitted value moved by more than two calibrations' uncertainties explain.

    ``|after - before| > z sqrt(u_before^2 + u_after^2)`` (the two fits are of independent
    traces, so their errors add in quadrature; GUM eq. 10). A value without a finite
    standard uncertainty never counts as changed: what cannot be told is not reported.

    Examples
    --------
    >>> significant_change(40.0, 0.5, 52.0, 0.6)  # friction +30 %, known to ~1.5 %
    True
    >>> significant_change(1.70e8, 0.2e8, 1.45e8, 0.1e8)  # -15 % inside 2 x 22 %
    False
    """
    vals = (before, u_before, after, u_after)
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals):
        return False
    return abs(after - before) > z * math.hypot(u_before, u_after)


def estimates(fit: CalibrationResult | Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """``name -> (value, standard uncertainty)`` of what a calibration reports with an
    uncertainty: its fitted values and its ``combined`` ones (``J_total``). Takes a
    :class:`CalibrationResult` or its payload (the stored form; also the reduced
    identification's, which has ``values`` and ``stderr``). Members of an inertia pair fitted
    as one are not among them: the trace did not tell them apart."""
    p = fit.to_payload() if isinstance(fit, CalibrationResult) else fit
    values, stderr = p.get("values") or {}, p.get("stderr") or {}
    out = {
        n: (float(values[n]), float(stderr[n]))
        for n in stderr
        if isinstance(values.get(n), int | float) and isinstance(stderr[n], int | float)
    }
    for n, c in (p.get("combined") or {}).items():
        if isinstance(c.get("value"), int | float) and isinstance(c.get("stderr"), int | float):
            out[n] = (float(c["value"]), float(c["stderr"]))
    return out


def calibrate(
    axis: Axis,
    t: np.ndarray,
    x_ref: np.ndarray,
    measured: Mapping[str, np.ndarray],
    *,
    params: Sequence[str] | None = None,
    x_start: float | None = None,
    progress: Progress | None = None,
    noise: Mapping[str, float] | None = None,
    max_nfev: int = MAX_NFEV,
    detect_feedforward: bool = True,
    restarts: int = RESTARTS,
) -> CalibrationResult:
    """Fit parameters of ``axis`` so that the model replays ``measured`` best.

    Parameters
    ----------
    axis : Axis
        Start model (a preset or an earlier calibration), also fixes everything not fitted.
    t, x_ref : ndarray
        Trace time stamps (s) and set position (m | rad); see :func:`replay`.
    measured : mapping
        Signal name -> array on ``t`` (SI), names of ``FIT_SIGNALS``; others are ignored.
    params : sequence of str, optional
        Flat parameter names to fit (``J_total``: motor and load inertia as one). Default:
        the identifiable ``CANDIDATES`` of the axis kind on this trace -- a forward
        selection, most sensitive first, keeping a candidate when the a priori relative
        standard error of every chosen parameter stays <= ``REL_SE_MAX`` and every
        variance inflation factor <= ``VIF_MAX`` (costs one simulation per candidate);
        after the fit, those with a standard error above ``POST_REL_SE_MAX`` are fixed.
        Either way an inertia pair the trace cannot separate is fitted as ``J_total``.
    x_start : float, optional
        Start position, m | rad; default the first measured position (``x_L``, ``x_M`` or
        ``x_ref - e``), else ``x_ref[0]``.
    progress : callable, optional
        ``progress(fraction, message)``, fraction in [0, 1], called per simulation.
    noise : mapping, optional
        Noise standard deviation per signal (SI); default :func:`noise_level` of each.
    max_nfev : int
        Safety cap on the trial runs of one fit, Jacobians not counted (a fit stops by its
        tolerances long before; hitting the cap is reported as not converged).
    detect_feedforward : bool
        Replay the trace with the speed feedforward of ``axis`` on and off and keep the
        setting that explains it better (``sum_k n_k log(max(rms_k, noise_k))`` over the
        signals): it changes the following error by the whole ``v / kv`` lag, which no
        fitted parameter can make up. The choice is in ``overrides`` and ``detected``.
    restarts : int
        Restarts from points 3 standard errors off when the fit did not converge or ended at
        a bound; the best (converged first, then lowest cost) is kept.

    Raises
    ------
    ValueError
        Unknown parameter, no fitted signal, bad trace.
    """
    t = np.asarray(t, dtype=float)
    x_ref = np.asarray(x_ref, dtype=float)
    sig = _fit_signals(axis, measured)
    meas = {s: np.asarray(measured[s], dtype=float) for s in sig}
    for s, v in meas.items():
        if v.shape != t.shape or not np.all(np.isfinite(v)):
            raise ValueError(f"measured[{s!r}]: must be finite with the shape of t {t.shape}")
    col = 0 if axis.kind == "linear" else 1
    sigma = {
        s: float(noise[s]) if noise and s in noise else noise_level(v, RESOLUTION[s][col])
        for s, v in meas.items()
    }
    if x_start is None:
        if "x_L" in measured or "x_M" in measured:
            x_start = float(np.asarray(measured["x_L" if "x_L" in measured else "x_M"])[0])
        elif "e" in measured:
            x_start = float(x_ref[0] - np.asarray(measured["e"])[0])
    x0 = float(x_ref[0]) if x_start is None else float(x_start)
    detected: dict[str, float] = {}
    r_start = None
    if detect_feedforward and not (params and "speed_feedforward" in params):
        axis, detected, r_start = _detect_feedforward(axis, t, x_ref, meas, sigma, x0)
    kind = axis.kind
    initial = parameter_values(axis)
    if params is not None:
        cands = check_params(params, initial, axis)
        zero: list[str] = []
    else:
        zero = [p for p in CANDIDATES[kind] if initial[p] == 0.0]
        cands = [p for p in CANDIDATES[kind] if p not in zero]

    meter = Meter(progress, len(cands) + 1)
    prob = Problem(axis, t, x_ref, meas, sigma, x0, meter.tick)
    pm_c = ParameterMap(tuple(cands), initial, kind)
    u_c = np.ones(len(cands))
    if r_start is not None:
        prob.remember(pm_c, u_c, r_start)
    r0 = prob.raw(pm_c, u_c)
    if r0 is None:
        raise ValueError(f"calibrate: the start model of axis {axis.name} fails on this trace")
    J_c = prob.jacobian(pm_c, u_c, r0)
    selection: dict[str, dict[str, Any]] = {}
    merged = ""
    fixed: dict[str, dict[str, Any]] = {}
    if params is None:
        names, selection, merged = select(J_c / prob.w[:, None], cands, kind, initial)
        for p in zero:
            selection[p] = {"decision": "zero in the start model"}
        if not names:
            raise ValueError("calibrate: no candidate parameter is identifiable from this trace")
        fixed = {
            p: {"value": initial[p], "why": fixed_why(d)}
            for p, d in selection.items()
            if d["decision"] not in ("fitted", f"combined into {TOTAL}")
        }
        cols, Jm = merge_columns(J_c, cands, kind) if TOTAL in names else (cands, J_c)
        J0 = Jm[:, [cols.index(n) for n in names]]
    else:
        names, J0 = list(cands), J_c
    meter.fit(len(names))
    pmap = ParameterMap(tuple(names), initial, kind)
    u = np.ones(len(names))
    rms_start = prob.rms(r0)

    prob.set_weights({s: max(sigma[s], rms_start[s]) for s in meas})
    reweight = Reweight(prob, sigma, PASSES - 1)
    first = converge(prob, pmap, u, r0, J0, reweight=reweight, max_nfev=max_nfev)
    st = State(pmap, first, axis, merged, fixed)
    # what the trace cannot inform is settled first: a fit that did not converge because a
    # parameter is free to wander is not restarted, it loses the parameter
    revise(prob, st, params is None, max_nfev)
    restart(prob, st, restarts, max_nfev)
    fit, pmap = st.fit, st.pmap
    cov_r, cov_q = st.covariances(prob)
    stats_ = summarise(prob, pmap, fit, cov_r, cov_q, st.merged)
    over = {**detected, **pmap.overrides(fit.u)}
    real = with_overrides(axis, over)
    rms_end = st.rms_real or real_rms(prob, real)
    meter.done(fit)
    convergence = {
        "converged": fit.converged,
        "status": fit.status,
        "message": fit.message,
        "rounds": fit.rounds,
        "hit_cap": fit.capped,
        "predicted_decrease": fit.predicted,
        # the model's own roughness at the Jacobian's steps (noise units): where the cost is
        # only known to ~roughness^2 / 2, convergence is judged against that
        "roughness": fit.roughness,
        "cost_start": fit.cost_start,
        "cost": fit.cost,
        "restarts": st.restarts,
        "n_evaluations": prob.n_eval,
    }
    return CalibrationResult(
        axis=real,
        overrides=over,
        params=pmap.names,
        values=stats_["values"],
        initial={p: pmap.start(p) for p in pmap.names},
        stderr=stats_["stderr"],
        ci95=stats_["ci95"],
        correlation=stats_["correlation"],
        cost=fit.cost,
        cost_initial=fit.cost_start,
        residual_rms=rms_end,
        residual_rms_initial=rms_start,
        noise=dict(sigma),
        weights=dict(prob.weights),
        detected=dict(detected),
        at_bound=at_bound(pmap, fit.u),
        signals=tuple(sig),
        n_samples=int(t.size),
        n_evaluations=prob.n_eval,
        success=fit.converged,
        converged=fit.converged,
        message=fit.message if fit.converged else f"not converged: {fit.message}",
        convergence=convergence,
        combined=stats_["combined"],
        fixed=st.fixed,
        intervals=stats_["intervals"],
        selection=selection,
    )
