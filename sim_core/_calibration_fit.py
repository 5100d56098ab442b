"""The optimiser behind :func:`sim_core.calibration.calibrate`: noise-weighted residuals of the
model and a fit that stops when it has converged, not when a call budget is spent.

Why it is built as it is
------------------------
* The model is fitted with ideal encoders (``q_L = q_M = 0``, :func:`fit_model`). With the
  quantisation inside the loop the residual is piecewise constant in the parameters: a
  trial point a little off moves hundreds of samples by one count, the cost is rough at
  every scale below ~1 %, finite differences measure that noise (a damping ratio's column
  was mostly quantisation flips) and a fit stops anywhere on the plateau. The recorded
  quantisation error (sd ``q / sqrt(12)``, a few nm) is then part of the measurement noise,
  as it is for a real trace; the calibrated axis keeps its encoders, and what the
  quantisation does to the estimate is added to its uncertainty
  (:mod:`sim_core._calibration_stats`).
* Variables ``z`` are the parameters in units of their a priori standard error at the
  current weights (``u = p / p_start = 1 + s z``, ``s_i = 1 / |J_i|``): the tolerances then
  mean the same for ``kv``, which a trace fixes to 1e-8, and for a damping ratio known to
  1e-2.
* Levenberg-Marquardt on the normal equations (a 60 s trace is 94 000 residuals: an SVD of
  the Jacobian per step, as ``scipy.optimize.least_squares`` takes it, cost 0.3 s, ``J^T J``
  10 ms), box-bounded by holding parameters at a bound the gradient pushes outward.
* Jacobian: forward differences at the start (relative step :data:`FD_STEP`) and at the
  point reached (:data:`FD_SD` standard errors), Broyden rank-one updates from every model
  run in between (a Jacobian costs ``n`` runs, an update none). A fit is accepted
  (``converged``) only when, with a fresh Jacobian there and the weights settled, the
  Gauss-Newton step promises less than :data:`STOP_DF` of cost decrease.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ._calibration_params import ParameterMap
from .machines import Axis
from .residuals import replay
from .results import SimulationError
from .simulation import with_overrides

FD_STEP = 1e-2
"""Relative forward-difference step of the first Jacobian (the selection's, the fit's start):
large enough to step over the model's own roughness (a stop settles through the friction
law's sticking band differently for every small change of a parameter: on a trace with long
dwells the residual jumps at each stop), small enough for a start."""

FD_SD = 1.0
"""Forward-difference step of every later Jacobian, in a priori standard errors of each
parameter (``s_i = 1 / |J_i|`` of the Jacobian the fit started from): the scale that matters
for the statistics, above the roughness (errors 5-20 % on a trace with long dwells where a
relative 1e-4 gave 40-1400 %), far below the scale on which the model bends (on a smooth
trace any step from 0.1 to 3 standard errors agreed to < 1 %)."""

LINEAR_TOL = 0.2
"""A Jacobian is taken as measured when one more run along all its steps at once misses the
linear prediction by at most this share of the predicted change (see checked_jacobian)."""

STOP_DF = 0.02
"""Converged when a Gauss-Newton step from a fresh Jacobian promises less cost decrease than
this (cost ``0.5 sum r^2`` of noise-weighted residuals): the point is then within
``sqrt(2 STOP_DF) = 0.2`` standard errors of the minimum of the local quadratic model. On a
model too rough for that (:func:`checked_jacobian`) the bar is ``roughness^2 / 2``, what the
cost is known to."""

NEAR = 0.01
"""A Jacobian taken within this relative change of every parameter still holds (Broyden
updated) for the convergence check: the model bends on the scale of the parameter itself."""

ROUNDS = 4
"""Convergence checks (a fresh Jacobian each, or one taken within ``NEAR``) before a fit is
reported as not converged."""

MAX_NFEV = 100
"""Safety cap on the trial runs of one fit (all its rounds; Jacobians not counted): a fit
stops by its tolerances long before, hitting it is reported as not converged."""

FTOL = 1e-5
"""An accepted step that decreased the cost by less than this share of it (or than
``STOP_DF / 2``) ends a fit on the Broyden Jacobian; the fresh-Jacobian check decides."""

GTOL = 1e-3
"""Gradient (columns of unit norm: in standard errors) below which a fit stops."""
XTOL = 1e-4
"""Step (in standard errors) below which a fit stops."""


def fit_model(axis: Axis) -> Axis:
    """``axis`` with ideal encoders, the model the residuals are taken of (module docstring)."""
    enc = axis.params.encoder
    if enc.q_L == 0.0 and enc.q_M == 0.0:
        return axis
    return with_overrides(axis, {"q_L": 0.0, "q_M": 0.0})


class Problem:
    """Residuals ``measured - model`` of the fit model, weighted per signal. Every model run
    is cached, so a fit restarted at a point already run costs nothing; a point where the
    model fails (unstable, invalid) has no residual and sends the fit back."""

    def __init__(
        self,
        axis: Axis,
        t: np.ndarray,
        x_ref: np.ndarray,
        meas: Mapping[str, np.ndarray],
        weights: Mapping[str, float],
        x_start: float,
        on_eval: Callable[[], None],
    ) -> None:
        self.axis, self.t, self.x_ref, self.x_start = fit_model(axis), t, x_ref, x_start
        self.meas, self.on_eval = meas, on_eval
        self.sizes = [v.size for v in meas.values()]
        self.splits = np.cumsum(self.sizes)[:-1]
        self.n_eval = 0
        self._cache: dict[tuple[tuple[str, ...], bytes], np.ndarray | None] = {}
        self.set_weights(weights)

    def set_weights(self, weights: Mapping[str, float]) -> None:
        self.weights = dict(weights)
        self.w = np.concatenate(
            [np.full(n, self.weights[s]) for s, n in zip(self.meas, self.sizes, strict=True)]
        )

    def model(self, axis: Axis) -> dict[str, np.ndarray]:
        res = replay(axis, self.t, self.x_ref, x_start=self.x_start)
        return {s: res.signal(s) for s in self.meas}

    def shifted(self, axis: Axis, dx: float) -> dict[str, np.ndarray]:
        """Signals of ``axis`` (one counted run) with setpoint and start moved by ``dx``
        (m | rad), positions moved back: the same moves at another phase of the encoder."""
        self.n_eval += 1
        self.on_eval()
        res = replay(axis, self.t, self.x_ref + dx, x_start=self.x_start + dx)
        return {s: res.signal(s) - (dx if s in ("x_L", "x_M") else 0.0) for s in self.meas}

    def remember(self, pmap: ParameterMap, u: np.ndarray, r: np.ndarray) -> None:
        """Keep a raw residual already run (the feedforward check's) for ``u``."""
        self._cache[(pmap.names, np.asarray(u, dtype=float).tobytes())] = r

    def raw(self, pmap: ParameterMap, u: np.ndarray) -> np.ndarray | None:
        """``measured - model`` at ``u`` (signals concatenated), ``None`` if the model
        fails there (unstable, invalid)."""
        key = (pmap.names, np.asarray(u, dtype=float).tobytes())
        if key in self._cache:
            return self._cache[key]
        self.n_eval += 1
        self.on_eval()
        try:
            mod = self.model(with_overrides(self.axis, pmap.overrides(u)))
            r: np.ndarray | None = np.concatenate([self.meas[s] - mod[s] for s in self.meas])
        except (SimulationError, ValueError):
            r = None
        self._cache[key] = r
        return r

    def rms(self, r: np.ndarray) -> dict[str, float]:
        """Per-signal rms of a raw residual, SI."""
        parts = zip(self.meas, np.split(r, self.splits), strict=True)
        return {s: float(np.sqrt(np.mean(p * p))) for s, p in parts}

    def jacobian(
        self, pmap: ParameterMap, u: np.ndarray, r0: np.ndarray, steps: np.ndarray | None = None
    ) -> np.ndarray:
        """Forward-difference Jacobian of the raw residual w.r.t. ``u`` (``r0`` at ``u``);
        ``steps`` in ``u`` (default :data:`FD_STEP` relative); one run per column."""
        J = np.empty((r0.size, u.size))
        for i in range(u.size):
            h = FD_STEP * max(1.0, abs(float(u[i]))) if steps is None else float(steps[i])
            du = np.array(u, dtype=float)
            du[i] += h
            r = self.raw(pmap, du)
            if r is None:  # at the edge of stability: step back instead
                du[i] -= 2.0 * h
                r = self.raw(pmap, du)
                h = -h
            J[:, i] = 0.0 if r is None else (r - r0) / h
        return J


@dataclass
class Fit:
    """Where a fit ended: ``u``, the raw residual ``r`` and the fresh raw Jacobian ``J``
    there, whether it converged, the costs at the start and the end (same weights),
    ``predicted`` the decrease a Gauss-Newton step from the fresh Jacobian still promised,
    ``rounds`` the checks made, ``capped`` whether the cap on model runs was hit, how the
    last Levenberg-Marquardt run stopped (``status``, :data:`MESSAGES`) and the model's
    ``roughness`` found by the last Jacobian's check (:func:`checked_jacobian`)."""

    u: np.ndarray
    r: np.ndarray
    J: np.ndarray
    cost: float
    cost_start: float
    converged: bool
    status: int
    message: str
    predicted: float
    rounds: int
    capped: bool
    roughness: float = 0.0


MESSAGES = {
    1: "gradient below its tolerance",
    2: "cost decrease below its tolerance",
    3: "step below its tolerance",
    0: "cap on model runs hit",
    4: "weights moved",
    5: "Jacobian estimate off",
    -1: "no decrease found (damping at its limit)",
}


def cost_of(prob: Problem, r: np.ndarray) -> float:
    f = r / prob.w
    return 0.5 * float(f @ f)


def _held(z: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Parameters at a bound that the gradient pushes outward."""
    tol = 1e-9 * np.maximum(hi - lo, 1.0)
    return ((z <= lo + tol) & (g > 0.0)) | ((z >= hi - tol) & (g < 0.0))


def predicted_decrease(
    J: np.ndarray, f: np.ndarray, z: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> float:
    """Cost decrease the Gauss-Newton step ``min |f + J dz|`` promises within the box
    (parameters at a bound that the gradient pushes outward are held)."""
    free = ~_held(z, J.T @ f, lo, hi)
    if not np.any(free):
        return 0.0
    step, *_ = np.linalg.lstsq(J[:, free], -f, rcond=None)
    zn = z.copy()
    zn[free] = np.clip(z[free] + step, lo[free], hi[free])
    dz = zn - z
    return float(0.5 * (f @ f) - 0.5 * np.sum((f + J @ dz) ** 2))


def _broyden(J: np.ndarray, dz: np.ndarray, dr: np.ndarray) -> None:
    """Rank-one (Broyden) update of ``J`` in place so that ``J dz = dr``."""
    nn = float(dz @ dz)
    if nn > 0.0:
        J += np.outer(dr - J @ dz, dz) / nn


class Reweight:
    """Weights of the signals: each its noise level, or the misfit the model leaves if that
    is larger (a signal the model cannot explain down to its noise must not buy a little
    less error there with a lot more everywhere else). Called with the residual after each
    accepted step; moves the weights (at most ``changes`` times) when one is off by more
    than 25 %, and says so."""

    def __init__(self, prob: Problem, noise: Mapping[str, float], changes: int) -> None:
        self.prob, self.noise, self.left = prob, dict(noise), changes

    def __call__(self, r: np.ndarray) -> bool:
        if self.left <= 0:
            return False
        achieved = self.prob.rms(r)
        new = {s: max(self.noise[s], achieved[s]) for s in self.noise}
        old = self.prob.weights
        if all(abs(math.log(new[s] / old[s])) < math.log(1.25) for s in new):
            return False
        self.prob.set_weights(new)
        self.left -= 1
        return True


def _levenberg_marquardt(
    prob: Problem,
    pmap: ParameterMap,
    z: np.ndarray,
    r: np.ndarray,
    Jz: np.ndarray,
    s: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
    max_nfev: int,
    reweight: Reweight | None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Box-bounded Levenberg-Marquardt on the normal equations (``n`` is small, the
    residual long: ``J^T J`` costs ``m n^2``, an SVD of ``J`` several times more), the
    Jacobian ``Jz`` (raw residual w.r.t. ``z``) updated by Broyden from every run, in place;
    the weights moved by ``reweight`` after accepted steps. Stops on the gradient
    (``GTOL``), an accepted step that decreased the cost by less than ``FTOL`` of it or
    ``STOP_DF / 2``, a step below ``XTOL`` (gradient and step in standard errors), the cap,
    moved weights, or two accepted steps in a row whose decrease was off the prediction by
    more than 2x; returns ``(z, r, status)``."""
    lo, hi = bounds
    f = r / prob.w
    F = 0.5 * float(f @ f)
    lam, nu, nfev, off = -1.0, 2.0, 0, 0
    while True:
        Jw = Jz / prob.w[:, None]
        H = Jw.T @ Jw
        g = Jw.T @ f
        free = ~_held(z, g, lo, hi)
        if not np.any(free) or np.max(np.abs(g[free])) < GTOL:
            return z, r, 1
        if nfev >= max_nfev:
            return z, r, 0
        d = np.maximum(np.diag(H), 1e-12)
        if lam < 0.0:
            lam = 1e-3 * float(np.max(d))
        Hf = H[np.ix_(free, free)] + lam * np.diag(d[free])
        step = np.zeros_like(z)
        try:
            step[free] = np.linalg.solve(Hf, -g[free])
        except np.linalg.LinAlgError:
            step[free] = np.linalg.lstsq(Hf, -g[free], rcond=None)[0]
        z_new = np.clip(z + step, lo, hi)
        dz = z_new - z
        if np.max(np.abs(dz)) < XTOL:
            return z, r, 3
        pred = -float(g @ dz + 0.5 * dz @ H @ dz)
        r_new = prob.raw(pmap, 1.0 + s * z_new)
        nfev += 1
        if r_new is None:
            lam, nu = lam * nu, nu * 2.0
            if lam > 1e16 * float(np.max(d)):
                return z, r, -1
            continue
        _broyden(Jz, dz, r_new - r)
        f_new = r_new / prob.w
        F_new = 0.5 * float(f_new @ f_new)
        act = F - F_new
        rho = act / pred if pred > 0.0 else -1.0
        if act > 0.0:
            z, r, f, F = z_new, r_new, f_new, F_new
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            off = off + 1 if abs(math.log(max(rho, 1e-12))) > math.log(2.0) else 0
            if off >= 2:
                return z, r, 5  # the Broyden Jacobian mispredicts: let a fresh one take over
            if reweight is not None and reweight(r):
                return z, r, 4  # a new cost: go on in standard errors of the new weights
            if act < max(STOP_DF / 2.0, FTOL * F) and rho > 0.25:
                return z, r, 2  # little left to gain on this Jacobian: let a fresh one judge
        else:
            lam, nu = lam * nu, nu * 2.0
            if lam > 1e16 * float(np.max(d)):
                return z, r, -1


def checked_jacobian(
    prob: Problem, pmap: ParameterMap, u: np.ndarray, r: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, float]:
    """Forward-difference Jacobian at ``u`` with steps of ``FD_SD`` standard errors ``s``,
    checked by one more run along all parameters at once (random signs, fixed seed): where
    the residual there misses the linear prediction by more than ``LINEAR_TOL`` of the
    predicted change, the model's own roughness (a stop through the friction law's sticking
    band chatters differently for every small change) swamps the step, and the steps grow
    4x (at most twice, at most 5 % of each value). Returns the Jacobian and the residual's
    roughness at that step (norm of the miss, in noise units)."""
    mag = np.maximum(1.0, np.abs(u))
    h = np.clip(FD_SD * s, 1e-9 * mag, 0.05 * mag)
    signs = np.random.default_rng(1).choice((-1.0, 1.0), u.size)
    J, rough = prob.jacobian(pmap, u, r, h), 0.0
    for attempt in range(3):
        d = signs * h
        r_d = prob.raw(pmap, np.asarray(u) + d)
        if r_d is None:
            return J, rough
        pred = (J @ d) / prob.w
        miss = float(np.linalg.norm((r_d - r) / prob.w - pred))
        rough = miss
        if miss <= LINEAR_TOL * float(np.linalg.norm(pred)) or attempt == 2:
            return J, rough
        h = np.minimum(4.0 * h, 0.05 * mag)
        J = prob.jacobian(pmap, u, r, h)
    return J, rough


def _sd_units(prob: Problem, J: np.ndarray) -> np.ndarray:
    """A priori standard errors of ``u`` (``1 / |J_i|``, weighted), at most 1 (an insensitive
    parameter moves by at most its start value per unit)."""
    return np.minimum(1.0 / np.maximum(np.linalg.norm(J / prob.w[:, None], axis=0), 1e-300), 1.0)


def converge(
    prob: Problem,
    pmap: ParameterMap,
    u0: np.ndarray,
    r0: np.ndarray,
    J0: np.ndarray,
    *,
    reweight: Reweight | None = None,
    max_nfev: int = MAX_NFEV,
) -> Fit:
    """Fit from ``u0`` (raw residual ``r0``, raw Jacobian ``J0`` w.r.t. ``u`` there) until a
    fresh Jacobian, with the weights settled, confirms the minimum (at most ``ROUNDS``
    checks and ``max_nfev`` trial runs in all)."""
    lo_u, hi_u = pmap.bounds()
    u, r, J = np.array(u0, dtype=float), r0, np.array(J0, dtype=float)
    status, pred, capped, converged, k, nfev = 0, math.inf, False, False, 0, 0
    fresh, u_fresh, rough = False, None, 0.0
    s = _sd_units(prob, J)
    while k < ROUNDS and nfev < max_nfev:
        s = _sd_units(prob, J)  # at the current weights
        box = ((lo_u - 1.0) / s, (hi_u - 1.0) / s)
        Jz = J * s
        n0 = prob.n_eval
        z, r, status = _levenberg_marquardt(
            prob, pmap, np.clip((u - 1.0) / s, *box), r, Jz, s, box, max_nfev - nfev, reweight
        )
        nfev += prob.n_eval - n0
        capped = capped or status == 0
        u, J = 1.0 + s * z, Jz / s  # J: Broyden-updated since the last fresh one
        near = u_fresh is not None and float(np.max(np.abs(u - u_fresh))) < NEAR
        fresh = near
        if status == 4 or (reweight is not None and reweight(r)):
            continue  # the weights moved: fit on before checking
        k += 1
        if not near:  # a fresh Jacobian, unless one was taken close by
            J, rough = checked_jacobian(prob, pmap, u, r, s)
            u_fresh, fresh = u.copy(), True
        pred = predicted_decrease((J / prob.w[:, None]) * s, r / prob.w, z, *box)
        # a rough model's cost is only known to about half its residual's roughness squared
        if pred < max(STOP_DF, 0.5 * rough * rough):
            converged = True
            break
        u_fresh = None if near else u_fresh  # it did not hold: the next check takes a new one
    if not converged and nfev >= max_nfev:
        status, capped = 0, True
    if not fresh:
        J, rough = checked_jacobian(prob, pmap, u, r, s)
    return Fit(
        u=u,
        r=r,
        J=J,
        cost=cost_of(prob, r),
        cost_start=cost_of(prob, r0),  # with the final weights, comparable with ``cost``
        converged=converged,
        status=status,
        message=MESSAGES[status],
        predicted=pred,
        rounds=k,
        capped=capped,
        roughness=rough,
    )


def at_bound(pmap: ParameterMap, u: np.ndarray) -> tuple[str, ...]:
    """Parameters within 1e-4 of the box width from a bound."""
    lo, hi = pmap.bounds()
    tol = 1e-4 * (hi - lo)
    inside = (lo + tol < u) & (u < hi - tol)
    return tuple(p for p, ok in zip(pmap.names, inside, strict=True) if not ok)


def restart_points(
    u: np.ndarray, sd_u: np.ndarray, pmap: ParameterMap, n: int, spread: float = 3.0
) -> list[np.ndarray]:
    """``n`` starts around ``u``, each parameter moved by ``spread`` standard errors with a
    random sign (fixed seed: a calibration repeats exactly), clipped into the box."""
    lo, hi = pmap.bounds()
    rng = np.random.default_rng(0)
    width = np.where(np.isfinite(sd_u) & (sd_u > 0.0), sd_u, 0.05)
    width = np.minimum(width, 0.5)
    return [
        np.clip(u + spread * width * rng.choice((-1.0, 1.0), u.size), lo + 1e-6, hi - 1e-6)
        for _ in range(n)
    ]
