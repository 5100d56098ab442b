"""The 3D view's transform math and trace-to-animation mapping (pure, no viser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.ingest.trace import SignalKind, TraceSignal
from backend.viewer import geometry as g
from backend.viewer.animation import AEHit, Animation, from_columns, from_trace, hits_from_arrivals

RNG = np.random.default_rng(7)


def _close(a: tuple[float, ...], b: tuple[float, ...], tol: float = 1e-12) -> bool:
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_rotations_are_unit_quaternions_and_turn_the_right_way() -> None:
    for angle in RNG.uniform(-10, 10, 50):
        for q in (g.quat_about_z(angle), g.quat_about_x(angle)):
            assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    # +90 deg about z takes x to y; about x takes y to z (right-handed).
    assert _close(g.rotate(g.quat_about_z(math.pi / 2), (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0))
    assert _close(g.rotate(g.quat_about_x(math.pi / 2), (0.0, 1.0, 0.0)), (0.0, 0.0, 1.0))


def test_quaternion_product_composes_rotations() -> None:
    for a, b in RNG.uniform(-4, 4, (20, 2)):
        v = tuple(RNG.normal(size=3))
        once = g.rotate(g.quat_mul(g.quat_about_z(a), g.quat_about_x(b)), v)
        twice = g.rotate(g.quat_about_z(a), g.rotate(g.quat_about_x(b), v))
        assert _close(once, twice, 1e-9)
        # a rotation keeps lengths
        assert math.isclose(math.dist(once, (0, 0, 0)), math.dist(v, (0, 0, 0)), rel_tol=1e-12)


@pytest.mark.parametrize("axis", ["X", "Y1", "Y2", "Z"])
def test_the_nut_sits_on_its_travel_limit_marks_at_the_ends_of_travel(axis: str) -> None:
    """At each end of travel the nut (child of the moving part) meets the limit mark on the
    screw (child of the screw's parent): the kinematic chain and the marks agree."""
    nut_parent, nut_local = g.NUT_NODES[axis]
    for limit in g.travel(axis):
        q = {axis: limit}
        if axis in ("Y1", "Y2"):
            q = {"Y1": limit, "Y2": limit}
        nut = g.to_world(q, nut_parent, nut_local)
        mark_parent, mark_local = g.screw_point(axis, limit)
        assert _close(nut, g.to_world(q, mark_parent, mark_local), 1e-12)


def test_axes_move_their_nodes_by_exactly_the_commanded_distance() -> None:
    home = g.home()
    carriage = "/machine/gantry/X_carriage"
    ram = carriage + "/Z_ram"
    p0 = g.world_pose(home, carriage).position
    p1 = g.world_pose({**home, "X": home["X"] + 0.5}, carriage).position
    assert _close((p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]), (0.5, 0.0, 0.0), 1e-12)
    z0 = g.world_pose(home, ram).position
    z1 = g.world_pose({**home, "Z": 0.1}, ram).position
    assert math.isclose(z1[2] - z0[2], 0.1 - home["Z"], abs_tol=1e-12)
    # the gantry (with everything on it) follows Y
    y1 = g.world_pose({**home, "Y1": 0.2, "Y2": 0.2}, ram).position
    y2 = g.world_pose({**home, "Y1": 1.2, "Y2": 1.2}, ram).position
    assert math.isclose(y2[1] - y1[1], 1.0, abs_tol=1e-12)


def test_gantry_skew_yaws_the_beam_and_positions_are_clamped_to_travel() -> None:
    poses = g.node_poses({"Y1": 0.5, "Y2": 0.5 + 1e-3})
    w, _, _, z = poses["/machine/gantry"].wxyz
    assert math.isclose(2 * math.atan2(z, w), math.atan2(1e-3, 2 * g.SIDE_X), rel_tol=1e-9)
    over = g.node_poses({"X": 99.0, "C": -99.0})
    at_limit = g.node_poses({"X": g.travel("X")[1], "C": g.travel("C")[0]})
    assert over == at_limit


def test_health_colours_never_show_unknown_as_healthy() -> None:
    assert g.health_color(None) == g.health_color("nonsense") == g.HEALTH_COLORS["unknown"]
    assert g.health_color("high_wear") != g.health_color("smooth")


def _sig(kind: SignalKind, t: np.ndarray, v: np.ndarray, axis: str | None = "Y1") -> TraceSignal:
    return TraceSignal(
        id=str(kind),
        name=str(kind),
        variable=str(kind),
        axis=2,
        axis_name=axis,
        description="",
        kind=kind,
        unit="m",
        interval=float(t[1] - t[0]),
        time=t,
        value=v,
    )


def test_from_trace_prefers_the_scale_then_the_encoder_and_moves_both_gantry_sides() -> None:
    t = np.arange(0, 1, 0.002) + 5.0
    demand = np.linspace(0.1, 0.6, t.size)
    encoder = demand - 1e-3
    scale = demand - 2e-3
    a = from_trace(
        [
            _sig(SignalKind.POSITION_SETPOINT, t, demand),
            _sig(SignalKind.POSITION_ACTUAL_1, t, encoder),
        ],
        "x",
    )
    assert a.t[0] == 0.0 and math.isclose(a.duration, t[-1] - t[0])
    np.testing.assert_allclose(a.axes["Y1"], encoder)
    np.testing.assert_allclose(a.axes["Y2"], encoder)  # the slave follows the master
    b = from_trace(
        [
            _sig(SignalKind.POSITION_ACTUAL_1, t, encoder),
            _sig(SignalKind.POSITION_ACTUAL_2, t, scale),
        ],
        "x",
    )
    np.testing.assert_allclose(b.axes["Y1"], scale)


def test_from_trace_uses_the_upload_axis_and_refuses_traces_without_positions() -> None:
    t = np.arange(0, 0.1, 0.004)
    a = from_trace([_sig(SignalKind.POSITION_SETPOINT, t, t * 0.1, axis=None)], "x", axis_hint="X")
    assert set(a.axes) == {"X"}
    with pytest.raises(ValueError, match="no position signal"):
        from_trace([_sig(SignalKind.IQ, t, t)], "x", axis_hint="X")


def test_animation_interpolates_holds_the_ends_and_validates() -> None:
    a = from_columns("sim", [1.0, 2.0, 3.0], {"X": [0.0, 1.0, 0.5]})
    assert a.at(0.5)["X"] == 0.5 and a.at(-1.0)["X"] == 0.0 and a.at(9.0)["X"] == 0.5
    assert a.frame_times(30, 10_000).size == 61  # 2 s at 30 fps, both ends
    assert a.frame_times(30, 10).size == 10  # long motion sped up to the frame budget
    with pytest.raises(ValueError, match="ascending"):
        from_columns("bad", [0.0, 2.0, 1.0], {"X": [0, 0, 0]})
    with pytest.raises(ValueError, match="unknown axis"):
        Animation("bad", np.zeros(1), {"Q": np.zeros(1)})
    with pytest.raises(ValueError, match="positions for"):
        from_columns("bad", [0.0, 1.0], {"X": [0.0]})


def test_hits_land_at_the_nut_position_of_their_arrival_time() -> None:
    a = from_columns("ae", [0.0, 1.0], {"Y1": [0.2, 0.4]})
    (hit,) = hits_from_arrivals(a, "Y1", [0.25], [80.0])
    assert math.isclose(hit.position, 0.25, rel_tol=1e-12) and hit.amplitude_db == 80.0
    with pytest.raises(ValueError, match="only ballscrew"):
        AEHit("B", 0.0)
