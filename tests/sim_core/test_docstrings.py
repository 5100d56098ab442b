"""The drive-model API polices itself: every public callable is documented, every parameter
of the entry points is described, every parameter field has a unit."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

import sim_core
from sim_core import analytic, control, friction, machines, mechanics, pmsm, profiles

DRIVE_NAMES = [n for n in sim_core.__all__ if not n.startswith("AE") and hasattr(sim_core, n)]
ENTRY_POINTS = [sim_core.simulate, sim_core.run_scenario]


@pytest.mark.parametrize("name", DRIVE_NAMES)
def test_public_names_have_docstrings(name: str) -> None:
    obj = getattr(sim_core, name)
    if callable(obj):
        assert inspect.getdoc(obj), f"{name} has no docstring"


@pytest.mark.parametrize("fn", ENTRY_POINTS, ids=lambda f: f.__name__)
def test_every_parameter_is_documented(fn) -> None:
    doc = inspect.getdoc(fn) or ""
    for pname in inspect.signature(fn).parameters:
        assert f"{pname} :" in doc, f"{fn.__name__}: parameter {pname!r} undocumented"


@pytest.mark.parametrize(
    "record",
    [
        pmsm.PMSMParams,
        pmsm.InverterParams,
        mechanics.LinearTrainParams,
        mechanics.RotaryTrainParams,
        friction.StribeckParams,
        friction.GuidewayParams,
        friction.BearingParams,
        friction.GMSParams,
        machines.EncoderParams,
        machines.GantryParams,
        control.CurrentControlConfig,
        control.SpeedControlConfig,
        control.PositionControlConfig,
        control.SolverConfig,
    ],
)
def test_parameter_fields_carry_unit_and_description(record) -> None:
    for f in dataclasses.fields(record):
        assert f.metadata.get("unit"), f"{record.__name__}.{f.name} has no unit"
        assert f.metadata.get("doc"), f"{record.__name__}.{f.name} has no description"
    assert record.__dataclass_params__.frozen


def test_modules_cite_the_thesis_equations() -> None:
    for mod, eqs in (
        (pmsm, ["3-9", "3-24"]),
        (mechanics, ["3-65", "3-66", "3-59"]),
        (friction, ["3-77", "3-75", "3-50", "3-69"]),
        (analytic, ["4-1", "4-2", "4-3", "4-6"]),
        (control, ["4-4", "3-18"]),
        (profiles, []),
    ):
        src = inspect.getsource(mod)
        for eq in eqs:
            assert f"eq. {eq}" in src, (mod.__name__, eq)


def test_examples_run() -> None:
    import doctest

    from sim_core import scenarios, simulation

    for mod in (simulation, scenarios):
        failed, tried = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert tried > 0 and failed == 0, mod.__name__
