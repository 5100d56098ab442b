"""The trace side of a calibration (for :mod:`sim_core.calibration`): which measured signals
are fitted, the speed feedforward setting the trace shows, the residual of the calibrated
axis with its encoders, and progress."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from ._calibration_fit import Fit, Problem, fit_model
from .machines import Axis
from .residuals import replay
from .results import SimulationError
from .simulation import with_overrides

FIT_SIGNALS = ("x_L", "x_M", "e", "v_L", "w_M", "i_q", "tau_M", "tau_ref")
"""Measured signals a calibration fits (any subset present)."""


Progress = Callable[[float, str], None]


def fit_signals(axis: Axis, measured: Mapping[str, np.ndarray]) -> list[str]:
    """Measured signals to fit, without duplicates: ``x_L`` (``x_M`` on a motor-encoder
    axis) is the same measurement as ``e`` and is dropped then; of the torque-producing
    signals only the first of ``i_q``, ``tau_M``, ``tau_ref`` is kept (the drive computes
    ``tau_M`` from ``i_q``; the current loop makes ``i_q`` follow ``tau_ref``)."""
    sig = [s for s in FIT_SIGNALS if s in measured]
    pos = "x_L" if axis.params.encoder.direct else "x_M"
    if "e" in sig and pos in sig:
        sig.remove(pos)
    for torque in ("tau_M", "tau_ref"):
        if torque in sig and any(s in sig for s in ("i_q", "tau_M") if s != torque):
            sig.remove(torque)
    if not sig:
        raise ValueError(f"measured: none of the fitted signals {FIT_SIGNALS} is present")
    return sig


def detect_feedforward(
    axis: Axis,
    t: np.ndarray,
    x_ref: np.ndarray,
    meas: Mapping[str, np.ndarray],
    noise: Mapping[str, float],
    x0: float,
) -> tuple[Axis, dict[str, float], np.ndarray]:
    """``axis`` with the speed feedforward setting that replays ``meas`` better (the fit
    model, :func:`~sim_core._calibration_fit.fit_model`, two runs), the change, and the raw
    residual of the chosen one (signals concatenated)."""

    def raw(ax: Axis) -> np.ndarray:
        res = replay(fit_model(ax), t, x_ref, x_start=x0)
        return np.concatenate([v - res.signal(s) for s, v in meas.items()])

    def score(r: np.ndarray) -> float:
        parts = np.split(r, np.cumsum([v.size for v in meas.values()])[:-1])
        return sum(
            p.size * math.log(max(float(np.sqrt(np.mean(p * p))), noise[s]))
            for s, p in zip(meas, parts, strict=True)
        )

    now = float(axis.config.position.speed_feedforward)
    other = with_overrides(axis, {"speed_feedforward": 1.0 - now})
    r_now = raw(axis)
    try:
        r_other = raw(other)
    except SimulationError:
        return axis, {}, r_now
    if score(r_other) < score(r_now):
        return other, {"speed_feedforward": 1.0 - now}, r_other
    return axis, {}, r_now


class Meter:
    """Progress of one calibration: the identifiability step fills the first 10 %, the fit
    approaches 95 % (``1 - exp(-k / (4 (n + 1)))``: a fit takes about 3-6 Jacobians' worth)."""

    def __init__(self, progress: Progress | None, n_select: int) -> None:
        self.progress, self.n_select = progress, n_select
        self.k, self.n_fit = 0, 0

    def fit(self, n_params: int) -> None:
        self.k, self.n_fit = 0, n_params

    def tick(self) -> None:
        self.k += 1
        if self.progress is None:
            return
        if self.n_fit == 0:
            f = 0.1 * min(self.k / max(self.n_select, 1), 1.0)
            self.progress(f, f"identifiability: simulation {self.k}")
        else:
            f = 0.1 + 0.85 * (1.0 - math.exp(-self.k / (4.0 * (self.n_fit + 1))))
            self.progress(f, f"least squares: simulation {self.k}")

    def done(self, fit: Fit) -> None:
        if self.progress is not None:
            state = "converged" if fit.converged else "NOT converged"
            self.progress(1.0, f"done: {state}, cost {fit.cost:.4g} (start {fit.cost_start:.4g})")


def real_rms(prob: Problem, axis: Axis) -> dict[str, float]:
    """Per-signal rms of ``measured - model`` of ``axis`` with its encoders (one run)."""
    prob.n_eval += 1
    prob.on_eval()
    try:
        mod = prob.model(axis)
    except (SimulationError, ValueError):
        return {}
    return {s: float(np.sqrt(np.mean((v - mod[s]) ** 2))) for s, v in prob.meas.items()}
