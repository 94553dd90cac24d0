"""The 3D scene: terrain from ``hopper/{robot}/info`` and the robot drawn live.

The planar robot lives in the world x-z plane (y = 0); viser's world is z-up like ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import viser

BODY_COLOR = (60, 90, 160)
LEG_COLOR = (40, 40, 40)
FOOT_COLOR = (220, 120, 30)
TAIL_COLOR = (200, 60, 60)
TERRAIN_COLOR = (120, 135, 120)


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


class RobotScene:
    """Terrain and robot nodes; ``update(pose)`` moves the robot."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._server = server
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/grid", width=40.0, height=2.0, plane="xy", cell_size=0.1, section_size=1.0)
        self._terrain: list[viser.SceneNodeHandle] = []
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
        """Draw the terrain pieces of an info description (ground, boxes)."""
        for node in self._terrain:
            node.remove()
        self._terrain = []
        scene = self._server.scene
        for i, piece in enumerate(terrain):
            kind = piece.get("kind")
            if kind == "ground":
                z = float(piece.get("z", 0.0))
                x0 = float(piece.get("x_min", -20.0))
                x1 = float(piece.get("x_max", 20.0))
                node = scene.add_box(
                    f"/terrain/{i}",
                    color=TERRAIN_COLOR,
                    dimensions=(x1 - x0, 1.0, 0.02),
                    position=((x0 + x1) / 2, 0.0, z - 0.01),
                    opacity=0.6,
                )
            elif kind == "box":
                x0, x1 = float(piece["x_min"]), float(piece["x_max"])
                top = float(piece["z_top"])
                bottom = float(piece.get("z_bottom", 0.0))
                node = scene.add_box(
                    f"/terrain/{i}",
                    color=TERRAIN_COLOR,
                    dimensions=(x1 - x0, 1.0, top - bottom),
                    position=((x0 + x1) / 2, 0.0, (top + bottom) / 2),
                )
            else:
                continue
            self._terrain.append(node)

    def update(self, pose: RobotPose) -> None:
        """Move the robot; applied by the browser in one frame."""
        with self._server.atomic():
            self.robot.position = (pose.x, 0.0, pose.z)
            self.robot.wxyz = pitch_wxyz(pose.pitch)
            self._tail.wxyz = pitch_wxyz(pose.tail_angle)
            leg = max(pose.leg_length, 0.01)
            self._leg.scale = (1.0, 1.0, leg)
            self._leg.position = (0.0, 0.0, -leg / 2)
            self._foot.position = (0.0, 0.0, -leg)
