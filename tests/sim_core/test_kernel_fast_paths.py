"""The kernel's shortcuts give the same bits as the step functions they stand in for.

The kernel (issue 18) skips the Stribeck ``exp`` where the curve is flat to the last bit,
skips the current PI's ``sqrt`` and anti-windup division inside the voltage circle, and
steps each uncoupled axis in a loop of its own. Each shortcut is checked here against the general
function on many inputs, bit for bit, and each check can fail: the thresholds are tight
enough that just beyond them the shortcut would be wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core import (
    GEISS_AXES,
    GEISS_GANTRY,
    SimulationError,
    SolverConfig,
    Trapezoid,
    simulate,
    with_overrides,
)
from sim_core._kernel import _current_control, _groups
from sim_core._pack import axis_const, pack_axes
from sim_core.control import current_step
from sim_core.friction import stribeck_secant

NAMES = ("X", "Y1", "Z", "B", "C")


def _const(name: str):
    P = pack_axes([GEISS_AXES[name]], SolverConfig(), None, ("Y1", "Y2"), False)
    return axis_const(P, 0)


@pytest.mark.parametrize("name", NAMES)
def test_flat_stribeck_secant_is_bit_for_bit_and_the_threshold_is_tight(name: str) -> None:
    c = _const(name)
    assert 0.0 < c.u_flat < 10.0  # the presets have a hump and Coulomb friction
    rng = np.random.default_rng(1)
    # speeds from the threshold up to 1000 times it, both directions
    u = c.u_flat * np.exp(rng.uniform(0.0, math.log(1000.0), 20000))
    v = u * c.v_s * rng.choice([-1.0, 1.0], u.size)
    for vi in v:
        full = stribeck_secant(vi, c.F_c, c.F_s, c.v_s, c.delta, c.sigma, c.v_eps)
        assert full == c.F_c / abs(vi) + c.sigma, vi
    # below the threshold by a fifth, the hump still shows: the shortcut would be wrong
    vi = 0.8 * c.u_flat * c.v_s
    full = stribeck_secant(vi, c.F_c, c.F_s, c.v_s, c.delta, c.sigma, c.v_eps)
    assert full != c.F_c / vi + c.sigma


def _ctl(i_d, i_q, I_d, I_q, w_f, i_d_ref, i_q_ref):
    z = 0.0
    return (i_d, i_q, I_d, I_q, z, w_f, z, z, z, z, i_d_ref, i_q_ref, z, z)


@pytest.mark.parametrize("name", ("X", "B"))
def test_linear_current_pi_equals_current_step_bit_for_bit(name: str) -> None:
    c = _const(name)
    T_c = SolverConfig().T_c
    rng = np.random.default_rng(2)
    inside = saturated = 0
    for _ in range(4000):
        i_d, i_q, i_d_ref, i_q_ref = rng.normal(0.0, 0.4 * c.i_max, 4)
        I_d, I_q = rng.normal(0.0, 0.3 * c.u_max, 2)
        w_f = rng.uniform(-1.2, 1.2) * c.w_max
        got = _current_control(c, _ctl(i_d, i_q, I_d, I_q, w_f, i_d_ref, i_q_ref), T_c)
        want = current_step(
            i_d_ref, i_q_ref, i_d, i_q, I_d, I_q, c.p * w_f, c.R_s, c.L_d, c.L_q, c.psi_f,
            c.alpha_c, c.u_max, T_c,
        )  # fmt: skip
        assert (got[12], got[13], got[2], got[3]) == want
        if math.hypot(want[0], want[1]) < 0.999 * c.u_max:
            inside += 1
        else:
            saturated += 1
    assert inside > 500 and saturated > 500  # both branches taken


def test_axes_of_one_run_equal_each_axis_alone() -> None:
    names = ("X", "Z", "B")
    axes = [GEISS_AXES[n] for n in names]
    prof = {
        "X": Trapezoid(0.4, 0.3, 3.0, 0.3, 0.002),
        "Z": Trapezoid(0.2, 0.2, 3.0, 0.1, 0.001),
        "B": Trapezoid(0.3, 1.0, 10.0, 0.0, 0.003),
    }
    P = pack_axes(axes, SolverConfig(), None, ("Y1", "Y2"), False)
    assert _groups(P).tolist() == [[0, -1], [1, -1], [2, -1]]
    together = simulate(axes, prof, 0.2)
    for k, n in enumerate(names):
        alone = simulate(GEISS_AXES[n], prof[n], 0.2)
        assert np.array_equal(together.data[:, k], alone.data[:, 0]), n
    assert np.abs(together.signal("i_q", "B")).max() > 0.1  # something happened


def test_the_gantry_pair_is_one_group() -> None:
    names = ("X", "Y1", "Z", "Y2")
    P = pack_axes([GEISS_AXES[n] for n in names], SolverConfig(), GEISS_GANTRY, ("Y1", "Y2"), False)
    assert _groups(P).tolist() == [[0, -1], [1, 3], [2, -1]]


def _unstable(name: str, f_c_hz: float):
    # a current loop far beyond the 16 kHz sampling, no voltage limit to bound it
    # (as test_parameters.py::test_divergence_names_time_and_state): the faster, the earlier
    return with_overrides(GEISS_AXES[name], {"alpha_c": 2.0 * math.pi * f_c_hz, "u_dc": 1e9})


PROF = Trapezoid(0.35, 0.2, 3.0, 0.3, 0.0)


def _diverges_at(axes) -> str:
    with pytest.raises(SimulationError) as err:
        simulate(axes, PROF, 0.05, check_travel=False)
    return str(err.value)


def test_the_earliest_divergence_is_reported_whichever_group_it_is_in() -> None:
    B = GEISS_AXES["B"]
    late, early = _unstable("X", 17e3), _unstable("Z", 40e3)
    t_late = _diverges_at(late).split("t = ")[1]
    t_early = _diverges_at(early).split("t = ")[1]
    assert float(t_early.split()[0]) < float(t_late.split()[0])
    # the early one in a later group than the late one, then in the last
    assert _diverges_at([late, early, B]) == "axis Z: state i_q diverged at t = " + t_early
    assert _diverges_at([late, B, early]) == "axis Z: state i_q diverged at t = " + t_early
    # at the same period the lower axis wins, as when all axes were stepped in one loop
    x, z = _unstable("X", 20e3), _unstable("Z", 20e3)
    assert _diverges_at([x, z]).startswith("axis X:")
    assert _diverges_at([B, z, x]).startswith("axis Z:")
