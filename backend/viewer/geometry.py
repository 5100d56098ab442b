"""The GEISS gantry as a kinematic tree: pure transform math, no viser.

World frame ``W``: z up, the gantry travels along world y (machine Y), the carriage along
world x (machine X), the ram along world z (machine Z). Lengths in m, angles in rad.

Each moving node's pose is given relative to its parent (``T_parent_child``: the child's
origin in parent coordinates and the rotation parent <- child as a unit quaternion
``wxyz``), the way viser's scene tree composes ``/parent/child`` names.

Dimensions are chosen for a readable picture of the machine, not taken from drawings; the
travels come from :mod:`sim_core.machines` (sec. 4.3: X 2450 mm, Y 1502 mm, Z 700 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_core.machines import GEISS_AXES

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)

# Chosen layout (m): side walls at +-SIDE_X carry the Y guideways at WALL_H; the beam spans
# between the gantry uprights; the X stroke is centred on the beam.
SIDE_X = 1.65
WALL_H = 1.0
UPRIGHT_H = 0.6
BEAM_Z = WALL_H + UPRIGHT_H + 0.15
BED_LENGTH = 3.2
Y_OFFSET = -0.75  # world y of machine Y = 0 (stroke centred on the bed)
X_OFFSET = -GEISS_AXES["X"].x_max / 2.0  # world x of machine X = 0
RAM_LENGTH = 1.0
RAM_TIP_Z0 = 0.55  # world z of the ram tip at machine Z = 0
CARRIAGE_Y = -0.32  # carriage in front of the beam
HEAD_DROP = 0.12  # B pivot below the ram tip
NUT_OFFSET = 0.17  # nut/screw beside the moving part
NUT_ON_RAM = 0.5  # Z nut above the ram tip
SCREW_DROP_Y = WALL_H - 0.12  # Y screws just under the guideways
Y_SCREW_INSET = 0.26  # Y screws on the inner face of the side walls
SCREW_RISE_X = 0.12  # X screw above the beam axis

LINEAR_AXES = ("X", "Y1", "Y2", "Z")
ROTARY_AXES = ("B", "C")
AXES = LINEAR_AXES + ROTARY_AXES


@dataclass(frozen=True)
class Pose:
    """``T_parent_child``: translation (m) and rotation quaternion (w, x, y, z)."""

    position: Vec3
    wxyz: Quat = IDENTITY


def quat_about_z(angle: float) -> Quat:
    """Rotation by ``angle`` (rad) about +z."""
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def quat_about_x(angle: float) -> Quat:
    """Rotation by ``angle`` (rad) about +x."""
    return (math.cos(angle / 2.0), math.sin(angle / 2.0), 0.0, 0.0)


def rotate(q: Quat, v: Vec3) -> Vec3:
    """``q`` applied to ``v`` (v' = q v q*), for tests and label placement."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def travel(axis: str) -> tuple[float, float]:
    """Travel limits of ``axis`` in SI (m or rad), from the GEISS presets."""
    a = GEISS_AXES[axis]
    return a.x_min, a.x_max


def clamp(axis: str, value: float) -> float:
    """``value`` limited to the travel of ``axis``: the picture never leaves the machine."""
    lo, hi = travel(axis)
    return min(max(value, lo), hi)


def home() -> dict[str, float]:
    """A neutral pose: linear axes mid-travel, rotary axes at 0 rad."""
    q = {a: 0.5 * sum(travel(a)) for a in LINEAR_AXES}
    q.update({a: 0.0 for a in ROTARY_AXES})
    q["Z"] = travel("Z")[1] * 0.8
    return q


def world_y(y: float) -> float:
    """World y of a gantry side at machine position ``y`` (m)."""
    return Y_OFFSET + y


def world_x(x: float) -> float:
    """World x of the carriage at machine position ``x`` (m)."""
    return X_OFFSET + x


def node_poses(q: dict[str, float]) -> dict[str, Pose]:
    """Pose of every moving node for axis positions ``q`` (SI; missing axes at :func:`home`).

    Y1 and Y2 move their own sides; the beam sits at their mean with the yaw their
    difference gives (skew, eq. of a rigid beam between two nuts ``2 * SIDE_X`` apart).
    """
    full = {**home(), **q}
    p = {a: clamp(a, full[a]) for a in AXES}
    y1, y2 = p["Y1"], p["Y2"]
    skew = math.atan2(y2 - y1, 2.0 * SIDE_X)
    return {
        "/machine/Y1_side": Pose((-SIDE_X, world_y(y1), WALL_H)),
        "/machine/Y2_side": Pose((SIDE_X, world_y(y2), WALL_H)),
        "/machine/gantry": Pose((0.0, world_y(0.5 * (y1 + y2)), BEAM_Z), quat_about_z(skew)),
        "/machine/gantry/X_carriage": Pose((world_x(p["X"]), CARRIAGE_Y, 0.0)),
        "/machine/gantry/X_carriage/Z_ram": Pose((0.0, 0.0, RAM_TIP_Z0 + p["Z"] - BEAM_Z)),
        "/machine/gantry/X_carriage/Z_ram/C_head": Pose((0.0, 0.0, 0.0), quat_about_z(p["C"])),
        "/machine/gantry/X_carriage/Z_ram/C_head/B_fork": Pose(
            (0.0, 0.0, -HEAD_DROP), quat_about_x(p["B"])
        ),
    }


def screw_point(axis: str, value: float) -> tuple[str, Vec3]:
    """Where on its screw the nut of linear ``axis`` is at machine position ``value`` (m).

    Returns the screw's parent node and the point in that node's frame, so AE markers and
    travel-limit marks ride along with a moving screw (X on the gantry, Z on the carriage).
    """
    v = clamp(axis, value)
    if axis in ("Y1", "Y2"):
        sx = SIDE_X - Y_SCREW_INSET
        return "/machine", (-sx if axis == "Y1" else sx, world_y(v), SCREW_DROP_Y)
    if axis == "X":
        return "/machine/gantry", (world_x(v), CARRIAGE_Y + NUT_OFFSET, SCREW_RISE_X)
    if axis == "Z":
        return "/machine/gantry/X_carriage", (NUT_OFFSET, 0.0, RAM_TIP_Z0 + v + NUT_ON_RAM - BEAM_Z)
    raise ValueError(f"axis {axis!r} has no ballscrew (linear axes: {', '.join(LINEAR_AXES)})")


NUT_NODES = {
    "Y1": ("/machine/Y1_side", (Y_SCREW_INSET, 0.0, SCREW_DROP_Y - WALL_H)),
    "Y2": ("/machine/Y2_side", (-Y_SCREW_INSET, 0.0, SCREW_DROP_Y - WALL_H)),
    "X": ("/machine/gantry/X_carriage", (0.0, NUT_OFFSET, SCREW_RISE_X)),
    "Z": ("/machine/gantry/X_carriage/Z_ram", (NUT_OFFSET, 0.0, NUT_ON_RAM)),
}
"""Each nut as a child of the node it drives: (parent, position in the parent)."""


def world_pose(q: dict[str, float], name: str) -> Pose:
    """Pose of node ``name`` in the world frame: the chain of :func:`node_poses` composed."""
    poses = node_poses(q)
    position: Vec3 = (0.0, 0.0, 0.0)
    wxyz: Quat = IDENTITY
    parts = name.strip("/").split("/")
    for i in range(1, len(parts) + 1):
        node = "/" + "/".join(parts[:i])
        if node in poses:
            local = poses[node]
            offset = rotate(wxyz, local.position)
            position = (position[0] + offset[0], position[1] + offset[1], position[2] + offset[2])
            wxyz = quat_mul(wxyz, local.wxyz)
    return Pose(position, wxyz)


def to_world(q: dict[str, float], parent: str, point: Vec3) -> Vec3:
    """``point`` given in node ``parent``'s frame, in world coordinates."""
    pose = world_pose(q, parent)
    p = rotate(pose.wxyz, point)
    return (pose.position[0] + p[0], pose.position[1] + p[1], pose.position[2] + p[2])


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a b`` (apply ``b`` first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@dataclass(frozen=True)
class Screw:
    """A ballscrew drawn as a thin bar: parent node, centre in it, length along ``along``."""

    axis: str
    parent: str
    centre: Vec3
    along: str  # "x", "y" or "z" of the parent frame
    length: float


def screws() -> list[Screw]:
    """The four ballscrews, length = travel + 0.6 m (as in :mod:`sim_core.machines`)."""
    ly = travel("Y1")[1] + 0.6
    lx = travel("X")[1] + 0.6
    lz = travel("Z")[1] + 0.6
    y_mid = world_y(0.5 * travel("Y1")[1])
    return [
        Screw("Y1", "/machine", (-SIDE_X + Y_SCREW_INSET, y_mid, SCREW_DROP_Y), "y", ly),
        Screw("Y2", "/machine", (SIDE_X - Y_SCREW_INSET, y_mid, SCREW_DROP_Y), "y", ly),
        Screw("X", "/machine/gantry", (0.0, CARRIAGE_Y + NUT_OFFSET, SCREW_RISE_X), "x", lx),
        Screw(
            "Z",
            "/machine/gantry/X_carriage",
            (NUT_OFFSET, 0.0, RAM_TIP_Z0 + NUT_ON_RAM + 0.5 * travel("Z")[1] - BEAM_Z),
            "z",
            lz,
        ),
    ]


HEALTH_COLORS: dict[str, tuple[int, int, int]] = {
    "smooth": (26, 127, 55),
    "normal": (45, 164, 78),
    "elevated": (212, 167, 44),
    "high_wear": (180, 35, 24),
    "unknown": (140, 149, 159),
}
"""Ballscrew colour per health class of issue 6 (Table 8-3 bands); grey when unknown."""


def health_color(health_class: str | None) -> tuple[int, int, int]:
    """Colour of a screw for a health class; unknown classes are grey, never green."""
    return HEALTH_COLORS.get(health_class or "unknown", HEALTH_COLORS["unknown"])


def amplitude_color(amplitude_db: float | None) -> tuple[int, int, int]:
    """AE marker colour: yellow at 40 dB_AE to red at 100 dB_AE (grey if unknown)."""
    if amplitude_db is None or not math.isfinite(amplitude_db):
        return (140, 149, 159)
    s = min(max((amplitude_db - 40.0) / 60.0, 0.0), 1.0)
    return (int(240 - 40 * s), int(200 * (1.0 - s) + 30 * s), 30)
