"""Which model a trace of an axis is held against: its reference, or why there is none.

An axis has a reference model when one was identified from a healthy trace of the machine
itself (the reduced closed-loop model, :mod:`sim_core.identification`), or when it points at
a full preset (the GEISS demo axes, ``axis.preset``) — then the newest reference parameter
set, if any, is applied over the preset. An axis with only a drive template has no
reference until one is identified: its traces are stored and plotted, and the comparison
says what to do (:class:`NoReferenceError`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Axis, ParameterSet
from sim_core import machines, model_parameters, templates, with_overrides
from sim_core.calibration import parameter_values
from sim_core.reduced import ReducedParams, replay_reduced
from sim_core.residuals import replay
from sim_core.results import SimulationResult

REDUCED_VERSION_PREFIX = "axiswatch-reduced"
"""``ParameterSet.model_version`` of an identified reduced closed-loop model."""

DEFAULT_TEMPLATE = {"linear": "ballscrew", "rotary": "rotary-direct"}
"""The template whose transmission and torque constant set the force scale of an axis that
names no template (its inertia and friction are then relative to that assumption)."""


class NoReferenceError(ValueError):
    """The axis has no reference model yet (not a failure of the trace)."""


NO_REFERENCE = "no reference model yet: identify one from a healthy trace"


@dataclass(frozen=True)
class Reference:
    """The model a trace is compared against, and where it came from."""

    kind: Literal["full", "reduced"]
    parameter_set: ParameterSet | None
    full: machines.Axis | None = None
    reduced: ReducedParams | None = None

    @property
    def parameter_set_id(self) -> int | None:
        return self.parameter_set.id if self.parameter_set is not None else None

    def replay(self, t: np.ndarray, x_ref: np.ndarray, x_start: float) -> SimulationResult:
        """Drive the model with a recorded set position (SI, on the trace's grid)."""
        if self.reduced is not None:
            return replay_reduced(self.reduced, t, x_ref, x_start=x_start)
        assert self.full is not None
        return replay(self.full, t, x_ref, x_start=x_start)


def is_reduced(pset: ParameterSet | None) -> bool:
    return pset is not None and (pset.model_version or "").startswith(REDUCED_VERSION_PREFIX)


def preset(axis: Axis) -> machines.Axis:
    """The full drive model of an axis: its preset, else its template with its parameters.

    Raises ValueError naming what is missing when the axis has neither.
    """
    values = _floats(axis.parameters or {})
    if axis.preset:
        base = templates.preset(axis.preset)
        return (
            with_overrides(base, _model_names(parameter_values(base), values)) if values else base
        )
    name = axis.template or DEFAULT_TEMPLATE.get(axis.kind)
    if name is None:
        raise ValueError(f"axis {axis.name!r} has no drive template; set one (PATCH its 'drive')")
    tpl = templates.template(name)
    kw: dict[str, Any] = {}
    if axis.travel_min is not None and axis.travel_max is not None:
        kw = {"x_min": axis.travel_min, "x_max": axis.travel_max}
    return tpl.build(axis.name, _model_names(tpl.parameter_names(), values), **kw)


def _model_names(names: Mapping[str, object], values: dict[str, float]) -> dict[str, float]:
    """The values that are parameters of the full model (``names``: its flat names; machine
    data also gives reduced-model values such as ``ff`` or ``T_v``, which it has no field
    for)."""
    return {k: v for k, v in values.items() if k in names}


def reference_set(session: Session, axis_id: int) -> ParameterSet | None:
    """The newest reference parameter set of an axis, if one was calibrated or saved."""
    return session.scalar(
        select(ParameterSet)
        .where(ParameterSet.axis_id == axis_id, ParameterSet.is_reference.is_(True))
        .order_by(ParameterSet.created_at.desc(), ParameterSet.id.desc())
        .limit(1)
    )


def from_set(axis: Axis, pset: ParameterSet) -> Reference:
    """The reference a parameter set describes (reduced or full-model overrides)."""
    if is_reduced(pset):
        return Reference("reduced", pset, reduced=reduced_params(axis, pset.values))
    return Reference("full", pset, full=with_overrides(preset(axis), _floats(pset.values)))


def reduced_params(axis: Axis, values: dict[str, Any]) -> ReducedParams:
    kind = "rotary" if axis.kind == "rotary" else "linear"
    return ReducedParams.from_values(kind, _floats(values))


def model_for(session: Session, axis: Axis) -> Reference:
    """The reference ``axis`` is compared against; :class:`NoReferenceError` when there is none."""
    pset = reference_set(session, axis.id)
    if pset is not None:
        return from_set(axis, pset)
    if axis.preset:
        return Reference("full", None, full=preset(axis))
    raise NoReferenceError(NO_REFERENCE)


def edited(ref: Reference, overrides: dict[str, float]) -> Reference:
    """``ref`` with parameters changed by flat name (the parameter editor's re-run)."""
    if not overrides:
        return ref
    if ref.reduced is not None:
        values = {**ref.reduced.values(), **{k: float(v) for k, v in overrides.items()}}
        unknown = sorted(set(overrides) - set(ref.reduced.values()))
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {', '.join(unknown)} of the reduced model; valid names: "
                + ", ".join(sorted(ref.reduced.values()))
            )
        return Reference(
            "reduced",
            ref.parameter_set,
            reduced=ReducedParams.from_values(ref.reduced.kind, values),
        )
    assert ref.full is not None
    return Reference("full", ref.parameter_set, full=with_overrides(ref.full, overrides))


def parameter_table(session: Session, axis: Axis) -> tuple[str, dict[str, tuple[float, str, str]]]:
    """``(model kind, {name: (value, unit, description)})`` of the model an editor starts
    from: the identified reduced model when the reference is one, else the full model."""
    ref = reference_set(session, axis.id)
    if ref is not None and is_reduced(ref):
        p = reduced_params(axis, ref.values)
        table = {
            f.name: (float(getattr(p, f.name)), f.metadata["unit"], f.metadata["doc"])
            for f in dataclasses.fields(p)
            if "unit" in f.metadata and f.name != "kind"
        }
        return "reduced", table
    return "full", model_parameters(preset(axis))


def gantry_params(master: Axis) -> machines.GantryParams:
    """The beam of a gantry pair: the GEISS's for its presets; for any other machine the
    same values, chosen because a welded beam of that order is what a gantry has and the
    skew the replay predicts is insensitive to it while both sides are alike."""
    return machines.GEISS_GANTRY


def force_scale(axis: Axis) -> tuple[float, float, str]:
    """``(r, k_T, why)``: transmission (m/rad | rad/rad) and torque per peak ampere (N m/A)
    that turn a traced current into a force at the load, from the axis's drive model."""
    model = preset(axis)
    r = model.params.two_mass().r
    m = model.params.motor
    k_T = 1.5 * m.p * m.psi_f
    if axis.preset:
        why = f"from the preset {axis.preset}"
    elif axis.template:
        why = f"from the drive template {axis.template} and the axis's parameters"
    else:
        why = (
            f"no drive template given: assumed {DEFAULT_TEMPLATE[axis.kind]}'s transmission "
            "and motor; inertia and friction are relative to that assumption"
        )
    return r, k_T, why


def _floats(values: dict[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in values.items() if v is not None}
