"""Alarm rules as typed, frozen records: the defaults, an axis's overrides merged over them,
and the check of a change an engineer asks for.

The JSON shape (``{"ae_high_wear": {"enabled": ..., "limit": ...}, ...}``) is what the API
serves and what ``alarm_rules.rules`` stores: :meth:`RuleSet.as_dict` writes it,
:meth:`RuleSet.merged` reads it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any, Literal

from sim_core import failure_modes

Severity = Literal["warning", "alarm"]


@dataclass(frozen=True)
class Debounced:
    """Raise after ``n`` of the last ``m`` evaluations exceed; clear after ``k`` below."""

    enabled: bool
    severity: Severity
    n: int
    m: int
    k: int

    def __post_init__(self) -> None:
        failure_modes.DebounceConfig(n=self.n, m=self.m, k=self.k)  # 1 <= n <= m, k >= 1

    def debounce(self) -> failure_modes.DebounceConfig:
        return failure_modes.DebounceConfig(n=self.n, m=self.m, k=self.k)


@dataclass(frozen=True)
class LoadFactorRule(Debounced):
    """The AE load factor exceeds ``limit`` (x baseline) with probability >= ``confidence``
    (the JCGM 106 decision)."""

    limit: float
    confidence: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.5 <= self.confidence < 1:
            raise ValueError("confidence must be in [0.5, 1)")
        if not self.limit > 0:
            raise ValueError("limit must be > 0")


@dataclass(frozen=True)
class ResidualRule(Debounced):
    """The model residual rms of ``signal`` exceeds ``factor`` x its rms in the reference
    calibration (the noise level)."""

    signal: str
    factor: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.factor > 0:
            raise ValueError("factor must be > 0")


@dataclass(frozen=True)
class DriftRule:
    """A fitted parameter moved more than ``relative`` from the reference, by more than both
    calibrations' uncertainties explain (``sim_core.calibration.significant_change``)."""

    enabled: bool
    severity: Severity
    parameters: tuple[str, ...]
    relative: float

    def __post_init__(self) -> None:
        if not self.relative > 0:
            raise ValueError("relative must be > 0")


@dataclass(frozen=True)
class RuleSet:
    """Every rule of one axis."""

    ae_high_wear: LoadFactorRule
    ae_elevated: LoadFactorRule
    residual: ResidualRule
    drift: DriftRule

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """The JSON the API serves (lists for tuples)."""
        return {
            f.name: {
                k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(getattr(self, f.name)).items()
            }
            for f in fields(self)
        }

    def merged(self, stored: dict[str, dict[str, Any]]) -> RuleSet:
        """These rules with an axis's stored overrides over them (settings the rules no
        longer have are left out)."""
        changes = {}
        for f in fields(self):
            rule = getattr(self, f.name)
            known = {g.name for g in fields(rule)}
            given = {k: _typed(rule, k, v) for k, v in stored.get(f.name, {}).items() if k in known}
            changes[f.name] = dataclasses.replace(rule, **given)
        return dataclasses.replace(self, **changes)


# Chosen defaults: 5x is Table 8-3's high wear, 3x the upper edge of normal; 3 of 5 records
# keeps one noisy record from raising; a drift of 20 % in friction is well beyond what a
# reference fit's confidence interval spans (< 1 % on the demo traces).
DEFAULT = RuleSet(
    ae_high_wear=LoadFactorRule(
        enabled=True, severity="alarm", n=3, m=5, k=3, limit=5.0, confidence=0.95
    ),
    ae_elevated=LoadFactorRule(
        enabled=True, severity="warning", n=3, m=5, k=3, limit=3.0, confidence=0.95
    ),
    residual=ResidualRule(
        enabled=True, severity="warning", n=2, m=3, k=2, signal="i_q", factor=2.0
    ),
    drift=DriftRule(
        enabled=True,
        severity="warning",
        # m_L: the full model's load (when the trace tells it from J_M); J_total: the full
        # model's whole inertia at the motor (always); m_eq: the reduced model's whole inertia
        parameters=("F_c", "sigma", "m_L", "J_total", "m_eq"),
        relative=0.2,
    ),
)
"""The rules of an axis nobody changed."""

DEFAULT_RULES = DEFAULT.as_dict()
""":data:`DEFAULT` as JSON."""


def _typed(rule: Any, key: str, value: Any) -> Any:
    """``value`` as the type of ``rule.key``, or ValueError naming what is wrong."""
    current = getattr(rule, key)
    if isinstance(current, bool):
        ok = isinstance(value, bool)
    elif isinstance(current, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(current, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif isinstance(current, tuple):
        ok = isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)
        value = tuple(value) if ok else value
    else:
        ok = isinstance(value, type(current))
    if not ok:
        raise ValueError(f"must be {type(current).__name__}")
    return value


def validate(patch: dict[str, Any], base: RuleSet = DEFAULT) -> dict[str, dict[str, Any]]:
    """A requested change of rule settings, refused with a message naming the rule and the
    setting when a rule or setting is unknown or a value is wrong; returns the patch with
    its values in the rules' types (merged over ``base`` it must make valid rules)."""
    out: dict[str, dict[str, Any]] = {}
    names = [f.name for f in fields(base)]
    for name, rule in patch.items():
        if name not in names:
            raise ValueError(f"unknown rule {name!r}; rules are {', '.join(names)}")
        if not isinstance(rule, dict):
            raise ValueError(f"rule {name!r} must be an object")
        current = getattr(base, name)
        known = {g.name for g in fields(current)}
        typed: dict[str, Any] = {}
        for key, value in rule.items():
            if key not in known:
                raise ValueError(f"rule {name!r} has no setting {key!r}")
            try:
                typed[key] = _typed(current, key, value)
            except ValueError as exc:
                raise ValueError(f"{name}.{key} {exc}") from None
        try:
            dataclasses.replace(current, **typed)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
        out[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in typed.items()}
    return out
