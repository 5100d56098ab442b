"""What a calibration fits (for :mod:`sim_core.calibration`): the candidates a trace can
inform, motor and load inertia merged where it cannot tell them apart, parameters fixed
after the fit where it cannot inform them, and restarts where a fit did not converge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._calibration_fit import Fit, Problem, at_bound, converge, restart_points
from ._calibration_params import INERTIA, TOTAL, ParameterMap, inertia_gains
from ._calibration_stats import quantisation_covariance, residual_covariance
from .identifiability import VIF_MAX, rel_se_vif, select_identifiable
from .machines import Axis
from .results import SimulationError

POST_REL_SE_MAX = 0.1
"""After the fit, a parameter whose standard error exceeds this share of its value is not
informed by the trace: a change of the 20-30 % that wear makes could not be told from
noise. It is kept at its start value (default selection); an inertia pair is merged."""

RESTARTS = 2
"""Perturbed restarts (3 standard errors) when a fit did not converge or ended at a bound;
the best is kept."""


def merge_columns(J: np.ndarray, names: Sequence[str], kind: str) -> tuple[list[str], np.ndarray]:
    """Names and Jacobian (w.r.t. ``u``) with the inertia pair replaced by ``J_total``:
    scaling both members from their start values, its column is the sum of theirs."""
    cols = [list(names).index(p) for p in INERTIA[kind]]
    at = min(cols)
    order = [i for i in range(len(names)) if i not in cols or i == at]
    out_names = [TOTAL if i == at else names[i] for i in order]
    out = np.column_stack([J[:, cols].sum(axis=1) if i == at else J[:, i] for i in order])
    return out_names, out


def inertia_why(kind: str, initial: Mapping[str, float], detail: str) -> str:
    """Why the pair was merged, and what ``J_total`` is."""
    load = INERTIA[kind][1]
    g = inertia_gains(kind, initial)
    a, b = g["J_M"] * initial["J_M"], g[load] * initial[load]
    formula = (
        "J_M + J_nut / i_belt^2 + m_L (lead / (2 pi i_belt))^2"
        if kind == "linear"
        else "J_M + J_L / i_g^2"
    )
    return (
        f"the trace does not tell J_M from {load} apart ({detail}): fitted as the whole "
        f"inertia at the motor, {formula}, their split kept as in the start model by "
        f"assumption (J_M : {load} share {a / (a + b):.3f} : {b / (a + b):.3f})"
    )


def select(
    J: np.ndarray, cands: Sequence[str], kind: str, initial: Mapping[str, float]
) -> tuple[list[str], dict[str, dict[str, Any]], str]:
    """The identifiable candidates (:func:`select_identifiable` on the weighted start
    Jacobian ``J``); when only one of the inertia pair passes, their total is tried instead
    (the one left out would otherwise be carried by the other). Returns the names, the
    decisions and why the pair was merged ("" when not)."""
    chosen, info = select_identifiable(J, cands)
    pair = INERTIA[kind]
    if not all(p in cands for p in pair) or sum(p in chosen for p in pair) != 1:
        return chosen, info, ""
    names2, J2 = merge_columns(J, cands, kind)
    chosen2, info2 = select_identifiable(J2, names2)
    if TOTAL not in chosen2:
        return chosen, info, ""
    left = next(p for p in pair if p not in chosen)
    why = inertia_why(kind, initial, f"{left} {info[left]['decision']} on its own")
    for p in pair:
        info2[p] = {**info[p], "decision": f"combined into {TOTAL}"}
    return chosen2, info2, why


def check_params(params: Sequence[str], allv: Mapping[str, float], axis: Axis) -> list[str]:
    """``params`` validated (``ValueError`` naming the problem)."""
    cands = list(params)
    pair = INERTIA[axis.kind]
    unknown = [p for p in cands if p not in allv and p != TOTAL]
    if unknown:
        raise ValueError(f"params: unknown parameters {unknown} for axis {axis.name}")
    if len(set(cands)) != len(cands) or not cands:
        raise ValueError(f"params: {cands!r} must be distinct, at least one")
    if TOTAL in cands and any(p in cands for p in pair):
        raise ValueError(f"params: {TOTAL} stands for {pair}; give it or them, not both")
    zero = [p for p in cands if p != TOTAL and allv[p] == 0.0]
    zero += [p for p in pair if TOTAL in cands and allv[p] == 0.0]
    if zero:
        raise ValueError(
            f"params: {zero} are 0 in the start model; give them a non-zero start value "
            "(with_overrides): parameters are fitted relative to it"
        )
    return cands


def fixed_why(info: Mapping[str, Any]) -> str:
    """Why a candidate the selection left out is kept at its start value."""
    d = info["decision"]
    if d == "insensitive":
        return (
            f"the trace cannot inform it (a priori standard error "
            f"{100 * info['rel_se_apriori']:.2g} % of its value); kept at the start model's value"
        )
    if d == "confounded":
        return (
            f"its effect is nearly a mix of the fitted parameters' (variance inflation "
            f"{info['vif']:.0f}); kept at the start model's value"
        )
    if d == "zero in the start model":
        return "0 in the start model (parameters are fitted relative to their start)"
    return f"{d} (would blur one already chosen); kept at the start model's value"


@dataclass
class State:
    """The fit as it goes: map and fit, what was decided on the way, and the quantisation
    covariance once computed at the final point (``cov_q``, replays saved)."""

    pmap: ParameterMap
    fit: Fit
    axis: Axis
    merged: str = ""
    fixed: dict[str, dict[str, Any]] = field(default_factory=dict)
    restarts: list[dict[str, Any]] = field(default_factory=list)
    cov_q: np.ndarray | None = None
    rms_real: dict[str, float] = field(default_factory=dict)

    def covariances(self, prob: Problem) -> tuple[np.ndarray, np.ndarray]:
        """Residual and quantisation covariance of ``u`` at the fit."""
        if self.cov_q is None:
            self.cov_q, self.rms_real = quantisation_covariance(
                prob, self.pmap, self.fit, self.axis
            )
        return residual_covariance(prob, self.fit), self.cov_q


def _fit_from(
    prob: Problem, pmap: ParameterMap, u: np.ndarray, J: np.ndarray, max_nfev: int
) -> Fit:
    r = prob.raw(pmap, u)
    if r is None:
        raise SimulationError("calibrate: the model fails at the point the fit restarts from")
    return converge(prob, pmap, u, r, J, max_nfev=max_nfev)


def restart(prob: Problem, st: State, restarts: int, max_nfev: int) -> None:
    """Restart from perturbed points when the fit did not converge or ended at a bound;
    keep the best (converged first, then lowest cost)."""
    fit = st.fit
    if restarts <= 0 or (fit.converged and not at_bound(st.pmap, fit.u)):
        return
    sd = np.sqrt(np.maximum(np.diag(residual_covariance(prob, fit)), 0.0))
    for u0 in restart_points(fit.u, sd, st.pmap, restarts):
        r0 = prob.raw(st.pmap, u0)
        if r0 is None:
            continue
        other = converge(prob, st.pmap, u0, r0, fit.J, max_nfev=max_nfev)
        st.restarts.append({"cost": other.cost, "converged": other.converged})
        if (other.converged, -other.cost) > (st.fit.converged, -st.fit.cost):
            st.fit, st.cov_q = other, None


def revise(prob: Problem, st: State, prune: bool, max_nfev: int) -> bool:
    """After a fit: merge an inertia pair the trace cannot separate (variance inflation
    above ``VIF_MAX`` or a standard error above ``POST_REL_SE_MAX``); with ``prune`` fix the
    other parameters whose standard error exceeds ``POST_REL_SE_MAX``. Re-fits and returns
    True when anything changed."""
    fit, pmap = st.fit, st.pmap
    kind, initial = pmap.kind, pmap.initial
    names = list(pmap.names)
    cov_r, cov_q = st.covariances(prob)
    cov = cov_r + cov_q
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    vals = pmap.values(fit.u)
    G = pmap.jacobian(fit.u)
    sd_si = np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))
    rel = {n: sd_si[i] / abs(vals[n]) if vals[n] else math.inf for i, n in enumerate(names)}
    _, vif = rel_se_vif(fit.J / prob.w[:, None])
    pair = INERTIA[kind]
    u, J = fit.u.copy(), fit.J.copy()
    changed = False
    if all(p in names for p in pair):
        worst = max(
            pair, key=lambda p: max(vif[names.index(p)] / VIF_MAX, rel[p] / POST_REL_SE_MAX)
        )
        i = names.index(worst)
        if vif[i] > VIF_MAX or rel[worst] > POST_REL_SE_MAX:
            a, b = names.index(pair[0]), names.index(pair[1])
            rho = cov[a, b] / (sd[a] * sd[b]) if sd[a] * sd[b] > 0 else math.nan
            g = inertia_gains(kind, initial)
            now = sum(g[p] * vals[p] for p in pair) / sum(g[p] * initial[p] for p in pair)
            old = list(names)
            names, J = merge_columns(J, names, kind)
            u = np.array([now if n == TOTAL else u[old.index(n)] for n in names])
            st.merged = inertia_why(
                kind,
                initial,
                f"correlation {rho:.2f}, variance inflation {vif[i]:.0f}, standard error "
                f"{100 * rel[worst]:.1f} % of {worst}",
            )
            changed = True
    if prune:
        weak = [n for n in names if n not in (TOTAL, *pair) and rel.get(n, 0.0) > POST_REL_SE_MAX]
        if weak and len(weak) < len(names):
            for n in weak:
                st.fixed[n] = {
                    "value": initial[n],
                    "why": f"the trace cannot inform it: standard error {100 * rel[n]:.0f} % "
                    f"of its value after the fit (> {100 * POST_REL_SE_MAX:.0f} %); kept at the "
                    "start model's value",
                }
            keep = [i for i, n in enumerate(names) if n not in weak]
            names, u, J = [names[i] for i in keep], u[keep], J[:, keep]
            changed = True
    if not changed:
        return False
    st.pmap = ParameterMap(tuple(names), initial, kind)
    st.fit, st.cov_q = _fit_from(prob, st.pmap, u, J, max_nfev), None
    return True
