"""Failure modes of the ballscrew feed drive (Table 8-2) and alarm logic (debounce).

Table 8-2 as data: each mode with the signals that detect it, so an alarm raised on a signal
can name its likely causes; and the N-of-M raise / K-below clear debounce as a pure function
of the sequence of per-record decisions (each decision from the probability rule of
:func:`sim_core.uncertainty.confident_exceedance`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._fields import param, require

Signal = Literal["motor_current", "ae", "position", "inspection", "indicator"]
SIGNALS: tuple[Signal, ...] = ("motor_current", "ae", "position", "inspection", "indicator")


@dataclass(frozen=True)
class FailureMode:
    """One row of Table 8-2: component, its function, how it fails, root causes, effect,
    and the signals that detect it (``detection``; ``source`` says where they come from)."""

    key: str
    component: str
    function: str
    mode: str
    root_causes: tuple[str, ...]
    effect: str
    detection: tuple[Signal, ...]
    source: str = "Table 8-2"

    def __post_init__(self) -> None:
        bad = [s for s in self.detection if s not in SIGNALS]
        require(not bad, self, "detection", f"signals from {SIGNALS}")


FAILURE_MODES: tuple[FailureMode, ...] = (
    FailureMode(
        "bearing_wear", "Ball bearings", "various", "wear",
        ("misassembly", "dirt", "material defect"), "reduced lifespan",
        ("motor_current", "ae"),
    ),
    FailureMode(
        "drive_shaft_wear", "Drive shaft", "connects motor and spindle", "wear",
        ("dirt", "ageing"), "not given",
        ("motor_current", "ae"),
        # Table 8-2 leaves effect and detection blank for this row
        "Table 8-2; detection chosen: as for the other worn rotating parts",
    ),
    FailureMode(
        "seal_break", "Seal system", "seal rings", "break",
        ("stress corrosion",), "outage extended for drive repair",
        ("inspection",),
    ),
    FailureMode(
        "drive_shaft_break", "Drive shaft", "couples motor and spindle", "break",
        ("misassembly stress",), "loss of drive",
        ("indicator",),
    ),
    FailureMode(
        "ball_nut_rollers", "Ball nut rollers", "support the ball nut",
        "break, seize, increased friction", ("impact",), "excess motor torque",
        ("motor_current", "ae"),
    ),
    FailureMode(
        "ballscrew_distortion", "Ballscrew", "drives ball nut and rod",
        "distortion; increased friction and wear", ("residual stress",),
        "excess motor torque", ("motor_current", "ae"),
    ),
    FailureMode(
        "ball_nut_jam", "Ball nut", "spindle rotation to ballscrew motion",
        "balls jam, friction, wear", ("ball failure", "crud", "foreign object"),
        "misplaced (position error)", ("ae", "motor_current", "position"),
    ),
    FailureMode(
        "return_tube", "Nut return tube", "retain and recirculate the balls",
        "breaks, ball wear", ("stress corrosion", "over-pressure"),
        "rotation interference", ("ae", "motor_current", "position"),
    ),
    FailureMode(
        "motor_stall", "Motor", "drives ball nut and rod", "stall",
        ("short or open winding", "bearing seizure"), "motor-driven function lost",
        ("indicator",),
    ),
)  # fmt: skip
"""Table 8-2 ("AE Current position" read as AE, motor current and position)."""

# What each alarm source observes. Residuals of the model (SPEC sec. 3; the signal names of
# sim_core.calibration.FIT_SIGNALS) and drifts of fitted parameters (ch. 9; its CANDIDATES)
# map to the Table 8-2 signal whose change they show: torque / current and the friction and
# inertia parameters -> motor current; position, following error, speed (from the encoders),
# stiffness, damping and Kv -> position.
_RESIDUAL_SIGNAL: dict[str, Signal] = {
    "tau_M": "motor_current",
    "tau_ref": "motor_current",
    "i_q": "motor_current",
    "x_L": "position",
    "x_M": "position",
    "e": "position",
    "v_L": "position",
    "w_M": "position",
}
_DRIFT_SIGNAL: dict[str, Signal] = {
    "F_c": "motor_current",
    "F_s": "motor_current",
    "sigma": "motor_current",
    "T_f": "motor_current",
    "B_M": "motor_current",
    "J_M": "motor_current",
    "J_L": "motor_current",
    "m_L": "motor_current",
    "k_S": "position",
    "k_g": "position",
    "D": "position",
    "kv": "position",
    "backlash": "position",
}

AlarmKind = Literal["ae_class", "residual", "drift", "indicator"]


def alarm_signal(kind: AlarmKind, name: str = "") -> Signal:
    """The signal an alarm observes: AE class, model residual ``name``, parameter drift
    ``name`` (a ``parameter_names`` key) or a drive indicator (fault message)."""
    if kind == "ae_class":
        return "ae"
    if kind == "indicator":
        return "indicator"
    table = {"residual": _RESIDUAL_SIGNAL, "drift": _DRIFT_SIGNAL}.get(kind)
    if table is None:
        raise ValueError(f"kind = {kind!r}: must be 'ae_class', 'residual', 'drift', 'indicator'")
    if name not in table:
        raise ValueError(f"no signal known for {kind} {name!r}; known: {sorted(table)}")
    return table[name]


def likely_causes(signals: Iterable[Signal]) -> tuple[FailureMode, ...]:
    """Failure modes detectable by any of the alarming ``signals``, best explained first.

    Ranked by how many of the signals each mode shows (a mode seen on AE *and* current ranks
    above one seen on AE alone), then by the order of Table 8-2.
    """
    active = set(signals)
    bad = active - set(SIGNALS)
    if bad:
        raise ValueError(f"unknown signals {sorted(bad)}; signals are {SIGNALS}")
    scored = [(len(active & set(m.detection)), i, m) for i, m in enumerate(FAILURE_MODES)]
    return tuple(m for s, _, m in sorted(scored, key=lambda x: (-x[0], x[1])) if s > 0)


# -- debounce ----------------------------------------------------------------------------


@dataclass(frozen=True)
class DebounceConfig:
    """Raise when ``n`` of the last ``m`` evaluations are over the limit; clear after ``k``
    consecutive evaluations below. Defaults chosen: 3 of 5, clear after 3."""

    n: int = param("-", "evaluations over the limit needed to raise", 3)
    m: int = param("-", "window length, evaluations", 5)
    k: int = param("-", "consecutive evaluations below needed to clear", 3)

    def __post_init__(self) -> None:
        for name in ("n", "m", "k"):
            v = getattr(self, name)
            require(isinstance(v, int) and v >= 1, self, name, "an int >= 1")
        require(self.n <= self.m, self, "n", f"<= m = {self.m}")


def debounce_step(active: bool, recent: Sequence[bool], cfg: DebounceConfig) -> bool:
    """Next alarm state from the current one and the latest decisions (newest last)."""
    if active:
        tail = recent[-cfg.k :]
        return not (len(tail) == cfg.k and not any(tail))
    return sum(bool(x) for x in recent[-cfg.m :]) >= cfg.n


def debounce(over: Sequence[bool], cfg: DebounceConfig | None = None) -> np.ndarray:
    """Alarm state after each evaluation of a sequence of over-limit decisions.

    ``over[i]`` is True when evaluation ``i`` exceeded the limit with the required confidence.
    Returns a boolean array of the same length (starting from "not active").

    Examples
    --------
    >>> from sim_core.uncertainty import confident_exceedance
    >>> a = [4.0, 6.5, 5.2, 6.8, 7.0, 4.1, 4.0, 3.9]  # load factors, 5 % uncertainty each
    >>> over = [confident_exceedance(x, 0.05 * x, 5.0, 0.95) for x in a]
    >>> debounce(over, DebounceConfig(n=2, m=3, k=2)).astype(int).tolist()
    [0, 0, 0, 1, 1, 1, 0, 0]
    """
    c = DebounceConfig() if cfg is None else cfg
    flags = [bool(x) for x in over]
    state, out = False, np.zeros(len(flags), dtype=bool)
    for i in range(len(flags)):
        state = debounce_step(state, flags[max(0, i + 1 - max(c.m, c.k)) : i + 1], c)
        out[i] = state
    return out
