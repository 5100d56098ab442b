"""The GEISS gantry drawn into a viser scene; the same builder serves live and recorded scenes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from backend.viewer import geometry as g
from backend.viewer.animation import AEHit

STEEL = (176, 184, 193)
CAST = (96, 112, 128)
PAINT = (226, 232, 240)
ACCENT = (11, 107, 203)
LIMIT = (180, 35, 24)
SCREW_THICKNESS = 0.04

# Every node the scene must contain; the route reports them and the tests check them.
GANTRY_NODES = (
    "/machine/bed",
    "/machine/Y1_side",
    "/machine/Y2_side",
    "/machine/gantry/beam",
    "/machine/gantry/X_carriage",
    "/machine/gantry/X_carriage/Z_ram",
    "/machine/gantry/X_carriage/Z_ram/C_head",
    "/machine/gantry/X_carriage/Z_ram/C_head/B_fork",
)


@dataclass
class SceneHandles:
    """Handles kept from ``scene.add_*`` so frames are updated by assignment."""

    frames: dict[str, Any] = field(default_factory=dict)
    screws: dict[str, Any] = field(default_factory=dict)
    hits: list[Any] = field(default_factory=list)
    colors: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    names: list[str] = field(default_factory=list)


def _dims(along: str, length: float) -> tuple[float, float, float]:
    t = SCREW_THICKNESS
    return {"x": (length, t, t), "y": (t, length, t), "z": (t, t, length)}[along]


def build(scene: Any) -> SceneHandles:
    """Add the machine to ``scene`` (a viser ``SceneApi``) at the home pose."""
    h = SceneHandles()

    def box(name: str, dims: tuple[float, float, float], pos: g.Vec3, color: Any) -> Any:
        handle = scene.add_box(name, color=color, dimensions=dims, position=pos)
        h.names.append(name)
        return handle

    def frame(name: str) -> Any:
        handle = scene.add_frame(name, show_axes=False)
        h.frames[name] = handle
        h.names.append(name)
        return handle

    scene.set_up_direction("+z")
    scene.add_frame("/machine", show_axes=False)
    scene.add_grid("/machine/floor", width=6.0, height=6.0, cell_size=0.5, position=(0, 0, 0))
    y_len = g.travel("Y1")[1]
    y_mid = g.world_y(0.5 * y_len)
    box("/machine/bed", (2.6, g.BED_LENGTH, 0.4), (0.0, y_mid, 0.2), CAST)
    for side, x in (("left", -g.SIDE_X), ("right", g.SIDE_X)):
        wall = f"/machine/wall_{side}"
        box(wall, (0.35, g.BED_LENGTH, g.WALL_H), (x, y_mid, g.WALL_H / 2), PAINT)
        box(f"{wall}/rail", (0.12, g.BED_LENGTH, 0.04), (0.0, 0.0, g.WALL_H / 2 + 0.02), STEEL)

    for side in ("Y1", "Y2"):
        name = f"/machine/{side}_side"
        frame(name)
        box(f"{name}/upright", (0.35, 0.45, g.UPRIGHT_H), (0.0, 0.0, g.UPRIGHT_H / 2 + 0.05), PAINT)
    frame("/machine/gantry")
    box("/machine/gantry/beam", (2 * g.SIDE_X + 0.35, 0.35, 0.35), (0.0, 0.0, 0.0), PAINT)
    frame("/machine/gantry/X_carriage")
    box("/machine/gantry/X_carriage/body", (0.45, 0.25, 0.55), (0.0, 0.0, 0.0), ACCENT)
    ram = "/machine/gantry/X_carriage/Z_ram"
    frame(ram)
    box(f"{ram}/body", (0.22, 0.22, g.RAM_LENGTH), (0.0, 0.0, g.RAM_LENGTH / 2), STEEL)
    frame(f"{ram}/C_head")
    box(f"{ram}/C_head/housing", (0.28, 0.28, 0.1), (0.0, 0.0, -0.05), CAST)
    fork = f"{ram}/C_head/B_fork"
    h.frames[fork] = scene.add_frame(fork, show_axes=True, axes_length=0.18, axes_radius=0.01)
    h.names.append(fork)
    box(f"{fork}/body", (0.2, 0.12, 0.14), (0.0, 0.0, -0.02), ACCENT)
    box(f"{fork}/spindle", (0.06, 0.06, 0.2), (0.0, 0.0, -0.17), (40, 44, 52))

    for s in g.screws():
        name = f"{s.parent}/screw_{s.axis}"
        h.screws[s.axis] = box(name, _dims(s.along, s.length), s.centre, g.health_color(None))
        h.colors[s.axis] = g.health_color(None)
        for end, limit in zip(("min", "max"), g.travel(s.axis), strict=True):
            parent, p = g.screw_point(s.axis, limit)
            box(f"{parent}/limit_{s.axis}_{end}", (0.09, 0.09, 0.09), p, LIMIT)
    for axis, (parent, p) in g.NUT_NODES.items():
        box(f"{parent}/nut_{axis}", (0.1, 0.1, 0.1), p, (60, 60, 70))
    labels = {"Y1": "Y1 (gantry master)", "Y2": "Y2 (gantry slave)", "X": "X", "Z": "Z"}
    for axis, text in labels.items():
        parent, p = g.screw_point(axis, g.travel(axis)[1])
        scene.add_label(f"{parent}/label_{axis}", text, position=p)
    scene.add_label(f"{fork}/label_BC", "B / C head", position=(0.15, 0.0, -0.25))
    apply_pose(h, g.home())
    return h


def apply_pose(h: SceneHandles, q: dict[str, float]) -> None:
    """Move the frames to axis positions ``q`` (call inside ``server.atomic()``)."""
    for name, pose in g.node_poses(q).items():
        handle = h.frames.get(name)
        if handle is not None:
            handle.position = pose.position
            handle.wxyz = pose.wxyz


def set_health(h: SceneHandles, classes: dict[str, str]) -> None:
    """Colour each screw by its axis's health class; colours are sent only when they change."""
    for axis, handle in h.screws.items():
        color = g.health_color(classes.get(axis))
        if h.colors.get(axis) != color:
            handle.color = color
            h.colors[axis] = color


def set_hits(scene: Any, h: SceneHandles, hits: tuple[AEHit, ...]) -> None:
    """Replace the AE markers: one sphere per hit at the nut position where it happened."""
    for handle in h.hits:
        handle.remove()
    h.hits.clear()
    for i, hit in enumerate(hits):
        parent, p = g.screw_point(hit.axis, hit.position)
        h.hits.append(
            scene.add_icosphere(
                f"{parent}/ae_hit_{i}",
                radius=0.035,
                color=g.amplitude_color(hit.amplitude_db),
                subdivisions=1,
                position=(p[0], p[1], p[2] + 0.06),
            )
        )
