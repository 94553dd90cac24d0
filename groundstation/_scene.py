"""The 3D scene: terrain from ``hopper/{robot}/info`` and the robot drawn live.

The planar robot lives in the world x-z plane (y = 0); viser's world is z-up like ours.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from groundstation._footholds import DEPTH, GROUND_THICKNESS, GROUND_X
from robot_link.terrain_path import platform_offset

BODY_COLOR = (60, 90, 160)
LEG_COLOR = (40, 40, 40)
FOOT_COLOR = (220, 120, 30)
TAIL_COLOR = (200, 60, 60)
TERRAIN_COLOR = (120, 135, 120)
FOAM_COLOR = (240, 190, 70)
"""Soft yellow-orange: compliant ground."""
PLATFORM_COLOR = (150, 105, 60)
"""Wood brown: the hand-carried board."""
TARGET_COLOR = (235, 30, 30)
TERRAIN_DEPTH = DEPTH
"""m along world y given to the planar terrain pieces (the robot lives in y = 0); clicks
are picked on the same solids (``_footholds``)."""
TARGET_HEIGHT = 0.003
"""m: a target is a thin mark on the floor."""
SCALE_COLOR = (60, 60, 60)
SCALE_HALF_SPAN = 4
"""Metre marks drawn each side of the robot (each is a DOM label the page moves every frame:
a few, kept around the robot, rather than one per metre of the whole ground)."""


def pitch_wxyz(pitch: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``pitch`` rad about world +y."""
    return (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)


@dataclass(frozen=True)
class RobotPose:
    """What the scene needs to draw the robot: CG position, attitude, leg and tail."""

    x: float
    """CG, world x, m."""
    z: float
    """CG, world z, m."""
    pitch: float
    """rad about world +y."""
    leg_length: float
    """CG-to-foot, m."""
    tail_angle: float
    """tail wheel angle relative to the body, rad."""


# --- terrain drawers: (scene, node name, piece dict, floor z) -> node --------------------------


def _draw_ground(scene: viser.SceneApi, name: str, p: dict, floor_z: float):
    z = float(p.get("z", 0.0))
    x0, x1 = float(p.get("x_min", GROUND_X[0])), float(p.get("x_max", GROUND_X[1]))
    return scene.add_box(
        name,
        color=TERRAIN_COLOR,
        dimensions=(x1 - x0, TERRAIN_DEPTH, GROUND_THICKNESS),
        position=((x0 + x1) / 2, 0.0, z - GROUND_THICKNESS / 2),
    )


def _prism(x0: float, x1: float, zb: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward-wound faces of the side profile (x0, zb), (x1, zb), (x1, z1),
    (x0, z0) extruded over y in +-TERRAIN_DEPTH / 2: a box whose top may slope."""
    h = TERRAIN_DEPTH / 2
    profile = [(x0, zb), (x1, zb), (x1, z1), (x0, z0)]  # counter-clockwise in x-z
    vertices = np.array(
        [(x, -h, z) for x, z in profile] + [(x, h, z) for x, z in profile], dtype=np.float32
    )
    faces = [(0, 1, 2), (0, 2, 3), (4, 6, 5), (4, 7, 6)]  # -y face, +y face
    for i in range(4):  # the four sides, edge i -> j of the profile
        j = (i + 1) % 4
        faces += [(i, i + 4, j + 4), (i, j + 4, j)]
    return vertices, np.array(faces, dtype=np.uint32)


def _draw_box(scene: viser.SceneApi, name: str, p: dict, floor_z: float):
    x0, x1 = float(p["x_min"]), float(p["x_max"])
    z0 = float(p["z_top"])
    z1 = float(p.get("z_top_at_x_max", z0))
    zb = float(p.get("z_bottom", 0.0))
    if not (x1 > x0 and min(z0, z1) > zb):
        raise ValueError("empty box")
    vertices, faces = _prism(x0, x1, zb, z0, z1)
    return scene.add_mesh_simple(name, vertices, faces, color=TERRAIN_COLOR, flat_shading=True)


def _draw_slab(scene, name: str, x0: float, x1: float, top: float, depth: float, color):
    return scene.add_box(
        name,
        color=color,
        dimensions=(x1 - x0, TERRAIN_DEPTH, depth),
        position=((x0 + x1) / 2, 0.0, top - depth / 2),
    )


def _draw_foam(scene: viser.SceneApi, name: str, p: dict, floor_z: float):
    # Drawn at rest: the station is not told the foam's live deflection.
    x0, x1, top = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
    return _draw_slab(scene, name, x0, x1, top, float(p.get("thickness", 0.06)), FOAM_COLOR)


def _draw_platform(scene: viser.SceneApi, name: str, p: dict, floor_z: float):
    platform_offset(p, 0.0)  # check now that it has its path fields, not on every frame
    x0, x1, top = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
    return _draw_slab(scene, name, x0, x1, top, float(p.get("thickness", 0.02)), PLATFORM_COLOR)


def _draw_target(scene: viser.SceneApi, name: str, p: dict, floor_z: float):
    x, w = float(p["x"]), float(p.get("width", 0.03))
    return _draw_slab(
        scene, name, x - w / 2, x + w / 2, floor_z + TARGET_HEIGHT, TARGET_HEIGHT, TARGET_COLOR
    )


_DRAWERS: dict[str, Callable[[viser.SceneApi, str, dict, float], viser.SceneNodeHandle]] = {
    "ground": _draw_ground,
    "box": _draw_box,
    "foam": _draw_foam,
    "platform": _draw_platform,
    "target": _draw_target,
}


class RobotScene:
    """Terrain and robot nodes; ``update(pose)`` moves the robot, ``update_terrain(t)`` the
    moving platforms."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._server = server
        scene = server.scene
        scene.set_up_direction("+z")
        # Shadows cost the most per frame (cascaded shadow maps) and a side view gains little
        # from them; a browser without a GPU renders several times faster without.
        scene.configure_default_lights(cast_shadow=False)
        # The grid lies on the ground strip, 1 mm above it (an opaque ground at the grid's
        # own depth would flicker through it). An opaque ground and a grid no wider than the
        # strip: on a software renderer a translucent 40 m ground cost up to ~9 ms a frame.
        scene.add_grid(
            "/grid",
            width=40.0,
            height=TERRAIN_DEPTH,
            plane="xy",
            cell_size=0.1,
            section_size=1.0,
            position=(0.0, 0.0, 0.001),
        )
        self._terrain: list[viser.SceneNodeHandle] = []
        # (node, its t = 0 position, the piece dict) per moving platform.
        self._platforms: list[tuple[viser.SceneNodeHandle, tuple[float, float, float], dict]] = []
        self.terrain_t = 0.0
        """Robot/simulation time (s) of the platform poses last drawn (footholds use it)."""
        self._warned_kinds: set[str] = set()
        self._scale: list[viser.SceneNodeHandle] = []
        self._scale_centre = 0
        self._draw_scale(0)
        self.robot = scene.add_frame("/robot", show_axes=False, position=(0.0, 0.0, 0.2))
        scene.add_box(
            "/robot/body",
            color=BODY_COLOR,
            dimensions=(0.07, 0.05, 0.09),
            position=(0.0, 0.0, 0.03),
        )
        self._tail = scene.add_frame("/robot/tail", show_axes=False, position=(-0.045, 0.0, 0.0))
        # A wheel whose axis is the body y axis, and a spoke so its spin is visible.
        scene.add_cylinder(
            "/robot/tail/wheel",
            radius=0.03,
            height=0.01,
            color=TAIL_COLOR,
            wxyz=(math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0),
        )
        scene.add_box(
            "/robot/tail/spoke",
            color=(250, 250, 250),
            dimensions=(0.055, 0.012, 0.006),
            position=(0.0, 0.0, 0.0),
        )
        self._leg = scene.add_box(
            "/robot/leg",
            color=LEG_COLOR,
            dimensions=(0.008, 0.008, 1.0),
            position=(0.0, 0.0, -0.1),
            scale=(1.0, 1.0, 0.2),
        )
        self._foot = scene.add_icosphere(
            "/robot/foot", radius=0.008, color=FOOT_COLOR, position=(0.0, 0.0, -0.2)
        )

    def set_terrain(self, terrain: list[dict]) -> None:
        """Draw the terrain pieces of an info description (see ``sim2d._terrain``): ground,
        boxes (sloped tops too), foam, moving platforms and target marks. A piece of an unknown
        kind, or one missing a field, is skipped with one warning per kind."""
        for node in self._terrain:
            node.remove()
        self._terrain = []
        self._platforms = []
        self.terrain_t = 0.0  # drawn at their t = 0 placement until update_terrain
        grounds = [p for p in terrain if isinstance(p, dict) and p.get("kind") == "ground"]
        floor_z = float(grounds[0].get("z", 0.0)) if grounds else 0.0  # where targets lie
        for i, piece in enumerate(terrain):
            kind = str(piece.get("kind")) if isinstance(piece, dict) else repr(piece)
            draw = _DRAWERS.get(kind)
            try:
                if draw is None:
                    raise ValueError(f"unknown terrain kind {kind!r}")
                node = draw(self._server.scene, f"/terrain/{i}", piece, floor_z)
            except (KeyError, TypeError, ValueError, ArithmeticError) as exc:
                # A newer robot may send kinds this station does not know: draw the rest.
                if kind not in self._warned_kinds:
                    self._warned_kinds.add(kind)
                    print(
                        f"ground station: terrain piece {kind!r} skipped"
                        f" ({type(exc).__name__}: {exc})",
                        file=sys.stderr,
                    )
                continue
            self._terrain.append(node)
            if kind == "platform":
                # Placement at t = 0; update_terrain offsets it along the shared path.
                x0, y0, z0 = (float(v) for v in node.position)
                self._platforms.append((node, (x0, y0, z0), piece))

    def _draw_scale(self, centre: int) -> None:
        """A scale in metres along the ground strip's front edge: a tick and "N m" at every
        whole metre within SCALE_HALF_SPAN of ``centre`` (the grid's lines are 0.1 m apart)."""
        for node in self._scale:
            node.remove()
        self._scale_centre = centre
        scene = self._server.scene
        y = -TERRAIN_DEPTH / 2
        xs = range(centre - SCALE_HALF_SPAN, centre + SCALE_HALF_SPAN + 1)
        ticks = np.array([((x, y, 0.0), (x, y, -0.06)) for x in xs], dtype=np.float32)
        self._scale = [
            scene.add_line_segments(
                "/scale/ticks", ticks, SCALE_COLOR, thickness=2.0, thickness_units="screen"
            )
        ]
        for x in xs:
            self._scale.append(
                scene.add_label(
                    f"/scale/{x}",
                    f"{x} m",
                    position=(x, y, -0.07),
                    font_screen_scale=0.8,
                    anchor="top-center",
                )
            )

    def update_terrain(self, t: float) -> None:
        """Move the moving platforms to their pose at robot/simulation time ``t`` (s)."""
        for node, (x0, y0, z0), piece in self._platforms:
            dx, dz = platform_offset(piece, t)
            node.position = (x0 + dx, y0, z0 + dz)
        self.terrain_t = t

    def update(self, pose: RobotPose) -> None:
        """Move the robot; applied by the browser in one frame."""
        if abs(pose.x - self._scale_centre) > SCALE_HALF_SPAN / 2:
            self._draw_scale(round(pose.x))  # the marks move along with the robot
        with self._server.atomic():
            self.robot.position = (pose.x, 0.0, pose.z)
            self.robot.wxyz = pitch_wxyz(pose.pitch)
            self._tail.wxyz = pitch_wxyz(pose.tail_angle)
            leg = max(pose.leg_length, 0.01)
            self._leg.scale = (1.0, 1.0, leg)
            self._leg.position = (0.0, 0.0, -leg / 2)
            self._foot.position = (0.0, 0.0, -leg)
