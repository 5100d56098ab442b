"""Identifiability and uncertainty of fitted parameters: noise levels, Jacobians, selection,
confidence (for :mod:`sim_core.calibration`).

A parameter is *identifiable* from a trace when the trace pins it down (small a priori
standard error at the trace's noise level) and its effect is not a mix of the others' (small
variance inflation factor of its Jacobian column).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

REL_SE_MAX = 0.02
"""A candidate is identifiable if the trace, at its noise level, fixes it to this relative
standard error (a priori, jointly with the parameters already chosen)."""

VIF_MAX = 20.0
"""... and its effect is not nearly a combination of the others': variance inflation factor
``(C^-1)_ii`` of the normalised Jacobian columns at most this (R^2 <= 0.95)."""

RESOLUTION = {
    "x_L": (1e-9, 1e-8),
    "x_M": (1e-9, 1e-8),
    "e": (1e-9, 1e-8),
    "v_L": (1e-6, 1e-5),
    "w_M": (1e-3, 1e-3),
    "i_q": (1e-3, 1e-3),
    "tau_M": (1e-3, 1e-3),
    "tau_ref": (1e-3, 1e-3),
}
"""Smallest noise level a signal is weighted by, (linear, rotary) axis, SI: the resolution a
SINUMERIK trace records it with (1 nm / 1e-8 rad, 1 um/s, 1e-3 rad/s, 1 mA, 1 mN m)."""


def noise_level(x: np.ndarray, floor: float = 0.0) -> float:
    """Robust white-noise standard deviation of a sampled signal (its unit).

    ``sigma = 1.4826 MAD(d4 x) / sqrt(70)`` with ``d4 x`` the fourth difference: for white
    noise ``var(d4 x) = C(8, 4) sigma^2 = 70 sigma^2``, while a smooth signal's (a settling
    tail ``exp(-kv t)``, a ramp, a parabola) is tiny; the median ignores the minority of
    samples near kinks and steps. At least ``floor`` and ``1e-9 max|x|``, so a noiseless or
    quantised signal keeps a finite weight.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.linspace(0.0, 1.0, 20001)
    >>> round(noise_level(np.sin(2 * np.pi * t) + rng.normal(0.0, 0.01, t.size)), 3)
    0.01
    """
    x = np.asarray(x, dtype=float)
    if x.size < 5 or not np.all(np.isfinite(x)):
        raise ValueError("noise_level: at least 5 samples, all finite, are required")
    d = np.diff(x, 4)
    mad = float(np.median(np.abs(d - np.median(d))))
    return max(1.4826 * mad / math.sqrt(70.0), floor, 1e-9 * float(np.max(np.abs(x))), 1e-300)


def ar1_factor(r: np.ndarray) -> float:
    """Long-run variance factor ``(1 + rho) / (1 - rho)`` of the lag-1 autocorrelation
    ``rho`` (clipped to [0, 0.99]) of a residual block."""
    s2 = float(np.mean(r * r))
    if r.size <= 2 or s2 == 0.0:
        return 1.0
    rho = float(np.clip(np.mean(r[1:] * r[:-1]) / s2, 0.0, 0.99))
    return (1.0 + rho) / (1.0 - rho)


def covariance(J: np.ndarray, r: np.ndarray, splits: np.ndarray, n: int) -> np.ndarray:
    """Covariance of the scaled parameters: ``s^2 (J^T J)^-1``, made robust per signal.

    Each signal block ``k`` gets its own residual variance ``s_k^2 = mean(r_k^2)`` (a
    misjudged noise level then does not skew the intervals) times the long-run factor
    ``f_k`` of :func:`ar1_factor` (residuals of a simulated loop are not white: in-loop
    quantisation and slow model error correlate them):
    ``cov = m / (m - n) A^-1 (sum_k s_k^2 f_k J_k^T J_k) A^-1`` with ``A = J^T J``.
    For white residuals of one variance this is ``s^2 (J^T J)^-1``.
    """
    A_inv = np.linalg.pinv(J.T @ J)
    B = np.zeros_like(A_inv)
    for Jk, rk in zip(np.split(J, splits), np.split(r, splits), strict=True):
        B += float(np.mean(rk * rk)) * ar1_factor(rk) * (Jk.T @ Jk)
    m = r.size
    return m / max(m - n, 1) * (A_inv @ B @ A_inv)


def batch_means_covariance(J: np.ndarray, r: np.ndarray, n_signals: int) -> np.ndarray:
    """Covariance of least-squares parameters, robust to residuals that are neither white
    nor of one variance: ``cov = m / (m - n) A^-1 B A^-1`` with ``A = J^T J``.

    ``J`` and ``r`` hold ``n_signals`` blocks of equal length ``T`` (signals sampled at the
    same instants). ``B`` is the long-run covariance of the per-instant score
    ``g_t = sum_k J_kt^T r_kt`` by overlapping batch means (Bartlett-kernel equivalent):
    ``B = T / (T - b + 1) / b sum_j G_j G_j^T``, ``G_j`` the score summed over the window of
    ``b = ceil(sqrt(T))`` instants starting at ``j``. Unlike a per-signal variance with a
    lag-1 factor (:func:`covariance`) it holds when the residual is largest where the
    sensitivity is (heteroscedastic) and when residual and sensitivity are correlated over
    many samples: the error of a model replaying a trace is both (encoder quantisation
    left in a trace gave errors 2-4x the standard error of :func:`covariance`, at
    ``b ~ 40`` those of this one). ``b = sqrt(T)`` is the usual batch size of simulation
    output analysis: it grows with the trace but keeps ``sqrt(T)`` batches.
    """
    m, n = J.shape
    if n_signals < 1 or m % n_signals:
        raise ValueError(f"batch_means_covariance: {m} rows are not {n_signals} equal blocks")
    T = m // n_signals
    A_inv = np.linalg.pinv(J.T @ J)
    g = (J * r[:, None]).reshape(n_signals, T, n).sum(axis=0)
    b = max(1, min(math.ceil(math.sqrt(T)), T))
    c = np.vstack([np.zeros((1, n)), np.cumsum(g, axis=0)])
    w = c[b:] - c[:-b]
    B = (w.T @ w) / b * (T / (T - b + 1))
    return m / max(m - n, 1) * (A_inv @ B @ A_inv)


def rel_se_vif(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A priori relative standard errors (s = 1) and variance inflation factors."""
    cov = np.linalg.pinv(J.T @ J)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    norm = np.linalg.norm(J, axis=0)
    if np.any(norm == 0.0):
        return np.where(norm == 0.0, np.inf, se), np.where(norm == 0.0, np.inf, 1.0)
    Jn = J / norm
    vif = np.diag(np.linalg.pinv(Jn.T @ Jn))
    return se, vif


def select_identifiable(
    J: np.ndarray, names: Sequence[str]
) -> tuple[list[str], dict[str, dict[str, Any]]]:
    """Greedy forward selection of identifiable parameters, most sensitive first.

    Parameters
    ----------
    J : ndarray
        Jacobian ``(m, n)`` of the noise-weighted residuals with respect to the parameters
        scaled by their values (columns: effect of a relative change).
    names : sequence of str
        The ``n`` parameter names.

    Returns
    -------
    chosen : list of str
        Kept in the order of ``names``: each candidate, taken by decreasing column norm,
        stays if with it every chosen parameter has an a priori relative standard error
        ``<= REL_SE_MAX`` and a variance inflation factor ``<= VIF_MAX``.
    info : dict
        Per candidate ``rel_se_apriori``, ``vif``, ``sensitivity`` (column norm) and
        ``decision`` (``fitted``, ``confounded``, ``insensitive``, ``spoils a fitted
        parameter``).
    """
    norms = np.linalg.norm(J, axis=0)
    chosen: list[int] = []
    info: dict[str, dict[str, Any]] = {}
    for i in np.argsort(-norms):
        trial = [*chosen, int(i)]
        se, vif = rel_se_vif(J[:, trial])
        ok = bool(np.all(se <= REL_SE_MAX) and np.all(vif <= VIF_MAX))
        if ok:
            chosen = trial
            why = "fitted"
        elif vif[-1] > VIF_MAX:
            why = "confounded"  # its effect is (nearly) a mix of the fitted ones'
        elif se[-1] > REL_SE_MAX:
            why = "insensitive"  # the trace does not pin it down
        else:
            why = "spoils a fitted parameter"  # would blur one already chosen
        info[names[i]] = {
            "rel_se_apriori": float(se[-1]),
            "vif": float(vif[-1]),
            "sensitivity": float(norms[i]),
            "decision": why,
        }
    return [names[i] for i in sorted(chosen)], info


def linear_fit(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ordinary least squares ``y ~ X beta`` with a covariance honest for correlated residuals.

    Returns ``(beta, cov, resid)``: ``cov = f s^2 (X^T X)^-1`` with ``s^2 = RSS / (m - n)``
    and ``f`` the long-run factor :func:`ar1_factor` of the residuals in sample order. For a
    slowly varying regressor ``f`` is the exact inflation of AR(1) residuals; for a regressor
    that varies faster than the residuals it overstates the variance (conservative), never
    understates it. Columns are scaled to unit norm before solving (conditioning).
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    m, n = X.shape
    norm = np.linalg.norm(X, axis=0)
    norm = np.where(norm > 0.0, norm, 1.0)
    Xn = X / norm
    beta_n, *_ = np.linalg.lstsq(Xn, y, rcond=None)
    resid = y - Xn @ beta_n
    s2 = float(resid @ resid) / max(m - n, 1)
    cov_n = s2 * ar1_factor(resid) * np.linalg.pinv(Xn.T @ Xn)
    return beta_n / norm, cov_n / np.outer(norm, norm), resid


def bic_nested(
    rss_1: float, rss_2: float, resid_2: np.ndarray, k_1: int, k_2: int
) -> dict[str, float]:
    """Bayesian information criterion of two nested least-squares fits on the same residual
    weights, honest for correlated residuals.

    ``BIC_k = n_eff ln(RSS_k / n) + k ln(n_eff)`` with ``n_eff = n / f`` and ``f`` the
    long-run factor (:func:`ar1_factor`) of the larger model's residuals ``resid_2``: ``n``
    correlated samples carry the evidence of ``n_eff`` independent ones, so a misfit the
    larger model only shuffles (slow, correlated) does not pass for a better model. Lower is
    better. Returns ``bic_1``, ``bic_2``, ``rss_1``, ``rss_2``, ``n``, ``n_eff``, ``k_1``,
    ``k_2``.
    """
    n = int(resid_2.size)
    n_eff = max(n / ar1_factor(resid_2), float(k_2 + 1))
    bic = [
        n_eff * math.log(max(rss, 1e-300) / n) + k * math.log(n_eff)
        for rss, k in ((rss_1, k_1), (rss_2, k_2))
    ]
    return {
        "bic_1": bic[0],
        "bic_2": bic[1],
        "rss_1": float(rss_1),
        "rss_2": float(rss_2),
        "n": float(n),
        "n_eff": float(n_eff),
        "k_1": float(k_1),
        "k_2": float(k_2),
    }
