"""Uncertainty of a converged calibration (for :mod:`sim_core.calibration`): the covariance
of the fitted parameters, the model error the fit cannot see in its residual, intervals
checked against the real cost, and the total inertia.

Two parts, added (GUM eq. 10, independent sources):

* the residual's: :func:`~sim_core.identifiability.batch_means_covariance` of the Jacobian at
  the converged point with the residual left there (heteroscedastic, correlated);
* encoder quantisation's: the fit replays the model with ideal encoders
  (:func:`~sim_core._calibration_fit.fit_model`), the machine quantises inside its loop. How
  far that moves the estimate depends on where the moves sit on the grating, which nobody
  knows: the calibrated model (with its encoders) is replayed with the setpoint moved by
  ``K = QUANTISATION_PHASES`` stratified fractions of a count, and each replay's difference
  to the ideal-encoder model taken as data; one Gauss-Newton step gives the estimate's
  shift for each, and their second moment the covariance (a linearised parametric bootstrap
  over the unknown phase). On model-made traces it matched the errors actually found (damping
  ratio: 1.0 % against 1.1-1.2 %, where the residual's covariance said 0.3 %).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from ._calibration_fit import Fit, Problem, cost_of
from ._calibration_params import INERTIA, TOTAL, ParameterMap, inertia_gains, total_inertia
from .identifiability import batch_means_covariance
from .machines import Axis
from .results import SimulationError
from .simulation import with_overrides

QUANTISATION_PHASES = 8
"""Replays of the calibrated model at stratified phases of the encoder grating."""

PROFILE_REL = 0.01
"""Intervals wider than +-1 % of their value are checked against the real cost (a smooth
cost is quadratic over a small enough interval; over a wide one it need not be)."""


def _normalised(prob: Problem, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted Jacobian with columns of unit norm, and the norms (``kv`` and a damping
    ratio differ by 1e6 in how well a trace fixes them: invert the normalised one)."""
    Jw = J / prob.w[:, None]
    norm = np.maximum(np.linalg.norm(Jw, axis=0), 1e-300)
    return Jw / norm, norm


def residual_covariance(prob: Problem, fit: Fit) -> np.ndarray:
    """Covariance of ``u`` from the residual at the fit (batch means)."""
    Jn, norm = _normalised(prob, fit.J)
    return np.asarray(
        batch_means_covariance(Jn, fit.r / prob.w, len(prob.meas)) / np.outer(norm, norm)
    )


def dof(prob: Problem, n: int) -> float:
    """Degrees of freedom of the residual covariance: about one per batch."""
    T = prob.sizes[0]
    return max(T / math.ceil(math.sqrt(T)) - n, 1.0)


def grating_step(axis: Axis, values: Mapping[str, float]) -> float:
    """One count of the position loop's encoder in load units (m | rad), 0 if ideal."""
    enc = axis.params.encoder
    if enc.q_L > 0.0:
        return float(enc.q_L)
    if axis.kind == "linear":
        r = values["lead"] / (2.0 * math.pi * values["i_belt"])
    else:
        r = 1.0 / values["i_g"]
    return float(enc.q_M * r)


def quantisation_covariance(
    prob: Problem, pmap: ParameterMap, fit: Fit, axis: Axis, phases: int = QUANTISATION_PHASES
) -> tuple[np.ndarray, dict[str, float]]:
    """Covariance of ``u`` from the encoder quantisation left out of the fit (module
    docstring), ``phases`` replays; ``axis`` the start model with its encoders. Also the
    per-signal rms of ``measured - model`` of the calibrated axis with its encoders, over
    the phases (empty when the encoders are ideal)."""
    n = fit.u.size
    step = grating_step(axis, pmap.initial)
    if step == 0.0 or phases < 1:
        return np.zeros((n, n)), {}
    real = with_overrides(axis, pmap.overrides(fit.u))
    meas = np.concatenate([prob.meas[s] for s in prob.meas])
    smooth = meas - fit.r
    Jn, norm = _normalised(prob, fit.J)
    A_inv = np.linalg.pinv(Jn.T @ Jn)
    shifts, sq = [], np.zeros(len(prob.meas))
    for k in range(phases):
        try:
            mod = prob.shifted(real, (k + 0.5) / phases * step)
        except (SimulationError, ValueError):
            continue
        m = np.concatenate([mod[s] for s in prob.meas])
        shifts.append(-(A_inv @ (Jn.T @ ((m - smooth) / prob.w))) / norm)
        sq += [float(np.mean(p * p)) for p in np.split(meas - m, prob.splits)]
    if not shifts:
        return np.zeros((n, n)), {}
    D = np.array(shifts)
    rms = {s: math.sqrt(v / len(shifts)) for s, v in zip(prob.meas, sq, strict=True)}
    return np.asarray(D.T @ D / len(shifts)), rms


def linear_profile(
    prob: Problem,
    pmap: ParameterMap,
    fit: Fit,
    cov_u: np.ndarray,
    q: float,
    names: Sequence[str],
) -> dict[str, dict[str, Any]]:
    """Check the Wald interval ``u_i +- q sd_i`` of each of ``names`` against the real cost.

    Along the linearised profile path ``u + t c_i`` (``c_i = cov[:, i] / sd_i``: the others
    moved as the covariance says they go with ``u_i``) the cost of a quadratic model rises
    by ``0.5 t^2 c_i^T H c_i`` (``H = J^T J``); the real cost is taken at ``t = +-q`` (one run
    each side). Where the ratio of the two leaves [0.5, 2] the cost is not quadratic over
    the interval and its end is moved to where the profile cost (the others re-optimised by
    a Gauss-Newton step) rises by what a quadratic one would at the Wald end,
    ``0.5 (q sd_i)^2 / (H^-1)_ii`` (a few secant steps): the interval keeps its calibration
    to the covariance and follows the cost's real shape. Returns per name ``ratio`` (low,
    high side), ``t`` (ends, in standard errors), ``method`` (``wald`` | ``profile``) and the
    ``direction`` ``c_i``.
    """
    u, r = fit.u, fit.r
    F0 = cost_of(prob, r)
    Jn, norm = _normalised(prob, fit.J)
    Jw = Jn * norm
    H = Jw.T @ Jw
    H_inv = np.linalg.pinv(Jn.T @ Jn) / np.outer(norm, norm)
    lo_u, hi_u = pmap.bounds()
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        i = pmap.names.index(name)
        sd = float(np.sqrt(max(cov_u[i, i], 0.0)))
        if sd == 0.0 or H_inv[i, i] <= 0.0:
            continue
        c = cov_u[:, i] / sd
        quad = 0.5 * q * q * float(c @ H @ c)
        others = [j for j in range(u.size) if j != i]

        def rise(
            t: float, c: np.ndarray = c, others: list[int] = others, opt: bool = True
        ) -> float:
            ut = np.clip(u + t * c, lo_u, hi_u)
            rt = prob.raw(pmap, ut)
            if rt is None:
                return math.inf
            if opt and others:  # re-optimise the others: one Gauss-Newton step, J at the fit
                step, *_ = np.linalg.lstsq(Jw[:, others], -rt / prob.w, rcond=None)
                un = ut.copy()
                un[others] = np.clip(ut[others] + step, lo_u[others], hi_u[others])
                rn = prob.raw(pmap, un)
                if rn is not None and cost_of(prob, rn) < cost_of(prob, rt):
                    rt = rn
            return cost_of(prob, rt) - F0

        ratios = [rise(sign * q, opt=False) / quad for sign in (-1.0, 1.0)]
        ends = [q, q]
        method = "wald" if all(0.5 <= x <= 2.0 for x in ratios) else "profile"
        if method == "profile":
            target = 0.5 * (q * sd) ** 2 / float(H_inv[i, i])
            for k, sign in enumerate((-1.0, 1.0)):

                def side(tt: float, sg: float = sign) -> float:
                    return rise(sg * tt)

                d = side(q)
                if not 0.9 <= d / target <= 1.1:
                    ends[k] = _secant_end(side, q, d, target)
        out[name] = {
            "ratio": [float(x) for x in ratios],
            "t": [-ends[0], ends[1]],
            "method": method,
            "direction": c,
        }
    return out


def _secant_end(
    rise: Callable[[float], float], t0: float, d0: float, target: float, steps: int = 3
) -> float:
    """``t`` where ``rise(t) = target``, from ``rise(t0) = d0``: steps assuming ``rise ~ t^2``
    locally, kept inside the bracket found so far; at most ``steps`` more runs."""
    lo, hi = 0.0, math.inf
    t, d = t0, d0
    for _ in range(steps):
        if d > target:
            hi = t
        else:
            lo = t
        if not math.isfinite(d) or d <= 0.0:
            t_new = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * t
        else:
            t_new = t * math.sqrt(target / d)
            if math.isfinite(hi):
                t_new = min(max(t_new, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
        t_new = min(t_new, 20.0 * t0)
        t, d = t_new, rise(t_new)
        if math.isfinite(d) and abs(d - target) < 0.1 * target:
            break
    return t


def summarise(
    prob: Problem,
    pmap: ParameterMap,
    fit: Fit,
    cov_r: np.ndarray,
    cov_q: np.ndarray,
    merged: str,
) -> dict[str, Any]:
    """Values, standard errors, 95 % intervals (checked, :func:`linear_profile`; a profile
    interval widens the standard error to its half-width / ``q``), the correlation,
    per-parameter interval notes (method, coverage factor ``q`` = Student's t at about one
    degree of freedom per batch, the residual's and the quantisation's part of the standard
    error) and the total inertia of a converged fit."""
    names = pmap.names
    cov_u = cov_r + cov_q
    q = float(stats.t.ppf(0.975, dof(prob, len(names))))
    values = pmap.values(fit.u)
    G = pmap.jacobian(fit.u)
    cov = G @ cov_u @ G.T
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sd_r = np.sqrt(np.maximum(np.diag(G @ cov_r @ G.T), 0.0))
    sd_q = np.sqrt(np.maximum(np.diag(G @ cov_q @ G.T), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(np.outer(sd, sd) > 0.0, cov / np.outer(sd, sd), 0.0)
    se = dict(zip(names, sd.tolist(), strict=True))
    ci95 = {p: (values[p] - q * se[p], values[p] + q * se[p]) for p in names}
    wide = [p for p in names if values[p] != 0.0 and q * se[p] > PROFILE_REL * abs(values[p])]
    checks = linear_profile(prob, pmap, fit, cov_u, q, wide)
    intervals: dict[str, dict[str, Any]] = {}
    for i, p in enumerate(names):
        note: dict[str, Any] = {
            "method": "wald",
            "coverage_factor": q,
            "stderr_residual": float(sd_r[i]),
            "stderr_quantisation": float(sd_q[i]),
        }
        chk = checks.get(p)
        if chk is not None:
            note.update(method=chk["method"], cost_ratio=chk["ratio"], t=chk["t"])
            if chk["method"] == "profile":
                ends = [pmap.values(fit.u + tt * chk["direction"])[p] for tt in chk["t"]]
                ci95[p] = (min(ends), max(ends))
                # the drift test takes a standard uncertainty: never below the profile's
                se[p] = max(se[p], (ci95[p][1] - ci95[p][0]) / (2.0 * q))
        intervals[p] = note
    return {
        "values": values,
        "stderr": se,
        "ci95": ci95,
        "correlation": corr,
        "intervals": intervals,
        "combined": _combined(pmap, fit, cov_u, q, merged),
    }


def _combined(
    pmap: ParameterMap, fit: Fit, cov_u: np.ndarray, q: float, merged: str
) -> dict[str, dict[str, Any]]:
    """The whole inertia at the motor with its interval, when any part of it was fitted."""
    kind, initial, names = pmap.kind, pmap.initial, pmap.names
    members = [p for p in INERTIA[kind] if p in names]
    if TOTAL not in names and not members:
        return {}
    g = inertia_gains(kind, initial)
    G = np.diag(pmap.jacobian(fit.u))
    grad = np.array(
        [
            G[i] if n == TOTAL else (g[n] * G[i] if n in members else 0.0)
            for i, n in enumerate(names)
        ]
    )
    total = total_inertia(kind, {**initial, **pmap.flat(fit.u)})
    u_tot = float(np.sqrt(max(grad @ cov_u @ grad, 0.0)))
    of = list(INERTIA[kind]) if TOTAL in names else members
    why = merged or "the sum of the separately fitted " + " and ".join(members) + " at the motor"
    return {
        TOTAL: {
            "value": total,
            "stderr": u_tot,
            "ci95": [total - q * u_tot, total + q * u_tot],
            "initial": total_inertia(kind, initial),
            "of": of,
            "why": why,
        }
    }
