"""Setpoint profiles: positions, velocities and accelerations agree and respect limits."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core import (
    G01Moves,
    JerkLimited,
    LoadTable,
    Ramp,
    Sampled,
    Sine,
    Step,
    Trapezoid,
    Triangle,
)

DT = 1e-4
T = np.arange(0.0, 3.0, DT)


def _consistent(prof, tol_v: float, tol_a: float | None) -> None:
    x, v, a = prof.sample(T)
    v_num = np.gradient(x, DT)
    inner = slice(5, -5)
    assert np.percentile(np.abs(v_num - v)[inner], 99) < tol_v
    if tol_a is not None:
        a_num = np.gradient(v, DT)
        assert np.percentile(np.abs(a_num - a)[inner], 99) < tol_a


@pytest.mark.parametrize(
    "prof",
    [
        Trapezoid(0.5, 0.8, 2.0, 0.1, 0.2),
        Trapezoid(-0.05, 0.8, 2.0, 0.1, 0.0),  # triangle velocity: never reaches v_max
        JerkLimited(0.5, 0.8, 2.0, 40.0, 0.0, 0.1),
        G01Moves(((0.2, 0.5), (0.1, 0.2), (0.4, 0.8)), 3.0, 0.0, 0.1),
    ],
)
def test_moves_rest_to_rest_within_limits(prof) -> None:
    x, v, a = prof.sample(T)
    end = prof.moves[-1][0] if isinstance(prof, G01Moves) else prof.target
    assert x[-1] == pytest.approx(end, abs=1e-12)
    assert v[-1] == 0.0 and a[-1] == 0.0
    v_max = max(f for _, f in prof.moves) if isinstance(prof, G01Moves) else prof.v_max
    assert np.max(np.abs(v)) <= v_max * (1 + 1e-9)
    assert np.max(np.abs(a)) <= prof.a_max * (1 + 1e-9)
    _consistent(prof, tol_v=1e-3, tol_a=None)
    assert prof.t_end < T[-1]


def test_jerk_limited_has_bounded_jerk() -> None:
    prof = JerkLimited(0.5, 0.8, 2.0, 40.0, 0.0, 0.1)
    _, _, a = prof.sample(T)
    jerk = np.diff(a) / DT
    assert np.max(np.abs(jerk)) <= 40.0 * 1.05
    # the plain trapezoid has an unbounded (step) jerk
    _, _, a_t = Trapezoid(0.5, 0.8, 2.0, 0.0, 0.1).sample(T)
    assert np.max(np.abs(np.diff(a_t) / DT)) > 1e3


def test_g01_visits_each_position_at_rest() -> None:
    prof = G01Moves(((0.2, 0.5), (0.1, 0.2), (0.4, 0.8)), 3.0, 0.0, 0.1)
    x, v, _ = prof.sample(T)
    ends = [seg.t_end for seg in prof._segments()]
    for (pos, _), t_end in zip(prof.moves, ends, strict=True):
        k = np.searchsorted(T, t_end)
        # at the first sample after the segment's end (the next move has just started)
        assert x[k] == pytest.approx(pos, abs=1e-6)
        assert abs(v[k]) < 1e-3


def test_ramp_triangle_sine_step() -> None:
    x, v, _ = Ramp(0.3, 0.2, 0.1, 0.5).sample(T)
    assert x[0] == 0.1 and x[-1] == pytest.approx(0.3)
    assert v[np.searchsorted(T, 1.0)] == pytest.approx(0.2)
    _consistent(Ramp(0.3, 0.2, 0.1, 0.5), 1e-9 + 0.2, None)
    x, v, _ = Triangle(0.1, 0.2, 0.0, 2, 0.0).sample(T)
    assert np.max(x) == pytest.approx(0.1, abs=1e-4) and x[-1] == pytest.approx(0.0, abs=1e-12)
    sine = Sine(0.01, 2.0, 0.05, 0.1, -np.pi / 2, cycles=2)
    _consistent(sine, 1e-5, 1e-2)
    x, _, _ = sine.sample(T)
    assert x[0] == pytest.approx(0.04) and x[-1] == pytest.approx(0.04)
    x, v, _ = Step(1.0, 0.5, 0.2).sample(T)
    assert x[0] == 0.5 and x[-1] == 1.0 and not v.any()


def test_sampled_replays_a_trace() -> None:
    t = np.linspace(0, 1, 11)
    prof = Sampled(t, t**2)
    x, v, _ = prof.sample(np.array([0.05, 0.5, 2.0]))
    np.testing.assert_allclose(x, [0.005, 0.25, 1.0])
    assert v[1] == pytest.approx(1.0, rel=1e-9)
    assert prof.x0 == 0.0 and prof.t_end == 1.0


def test_profiles_validate() -> None:
    with pytest.raises(ValueError, match="v_max"):
        Trapezoid(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="moves"):
        G01Moves((), 1.0)
    with pytest.raises(ValueError, match="at"):
        LoadTable((0.0,), (1.0,), at="nut")
    with pytest.raises(ValueError, match="sorted"):
        LoadTable((1.0, 0.0), (1.0, 2.0))


def test_load_table_steps() -> None:
    tab = LoadTable.steps((0.4, 1.5), (2.0, -2.0), at="motor")
    vals = np.interp([0.3, 0.5, 1.6], tab.t, tab.value)
    np.testing.assert_allclose(vals, [0.0, 2.0, -2.0])
