"""Shared builders for the sim_core tests: frictionless / linearised variants of presets."""

from __future__ import annotations

from sim_core import GEISS_AXES, Axis, parameter_names, with_overrides

FRICTIONLESS = {
    "F_c": 0.0,
    "F_s": 0.0,
    "sigma": 0.0,
    "F_gw0": 0.0,
    "mu_gw": 0.0,
    "c_gw": 0.0,
    "T_f": 0.0,
    "k_Td": 0.0,
    "B_M": 0.0,
}


def frictionless(name: str, **more: float) -> Axis:
    """A preset with every friction term zero, plus further overrides."""
    known = parameter_names(name)
    zero = {k: v for k, v in FRICTIONLESS.items() if k in known}  # rotary axes: no guideway
    return with_overrides(GEISS_AXES[name], {**zero, **more})
