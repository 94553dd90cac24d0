"""Scene overlays: the CG trail over the last hops, the estimate's ghost beside the truth,
and the achieved foot placements coloured by their error."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import viser

from groundstation._link import RobotLink
from groundstation._plots import Ring
from groundstation._scene import pitch_wxyz
from robot_link import HopEvent, Phase, RobotState, Truth

TRAIL_SECONDS = 6.0
"""CG trail length, s (about ten hops at the nominal 0.6 s flight)."""
TRAIL_HZ = 50.0
"""Trail samples per second kept (the robot publishes 200)."""
TRAIL_REDRAW_HZ = 5.0
FOOTFALLS = 40
"""Achieved foot placements drawn."""
GHOST_COLOR = (120, 160, 255)


def footfall_color(has_target: bool, error_m: float) -> tuple[int, int, int]:
    """Grey without a target; green below 3 cm of error, amber below 10 cm, red beyond."""
    if not has_target:
        return (140, 140, 140)
    e = abs(error_m)
    if e < 0.03:
        return (40, 170, 80)
    if e < 0.10:
        return (240, 170, 20)
    return (220, 30, 30)


def estimate_valid(state: RobotState, truth: Truth | None) -> bool:
    """Whether the robot's estimate still tracks it: not after a fall or an E-stop (the
    firmware stops estimating there, and its last pose would float where the robot was)."""
    fallen = state.phase is Phase.FALLEN or (truth is not None and truth.fallen)
    return not (fallen or state.estop)


class Overlays:
    """Fed by the link's listeners (one ring write each), drawn from the station loop."""

    def __init__(self, server: viser.ViserServer, link: RobotLink) -> None:
        self._server = server
        self._link = link
        self._trail = Ring(3, int(TRAIL_SECONDS * TRAIL_HZ))
        self._last_trail_t = -math.inf
        self._truth_seen = 0.0
        self._hops: list[HopEvent] = []
        self._hops_lock = threading.Lock()
        self._hops_drawn = 0
        self._next_trail = 0.0
        scene = server.scene
        self._trail_node: viser.SceneNodeHandle | None = None
        self._foot_node: viser.SceneNodeHandle | None = None
        # The estimate's ghost: drawn only while Truth arrives (the robot is drawn from it)
        # and the estimate is valid.
        self.ghost = scene.add_frame("/ghost", show_axes=False, visible=False)
        scene.add_box(
            "/ghost/body",
            color=GHOST_COLOR,
            dimensions=(0.07, 0.05, 0.09),
            position=(0.0, 0.0, 0.03),
            opacity=0.35,
        )
        self._ghost_leg = scene.add_box(
            "/ghost/leg",
            color=GHOST_COLOR,
            dimensions=(0.006, 0.006, 1.0),
            position=(0.0, 0.0, -0.1),
            scale=(1.0, 1.0, 0.2),
            opacity=0.35,
        )
        link.listeners["truth"].append(self._on_truth)
        link.listeners["state"].append(self._on_state)
        link.listeners["hop"].append(self._on_hop)

    # -- Zenoh callback thread ------------------------------------------------------------

    def _add_trail(self, t: float, x: float, z: float) -> None:
        if t < self._last_trail_t:  # the robot restarted
            self._trail.clear()
        elif t - self._last_trail_t < 1.0 / TRAIL_HZ:
            return
        self._last_trail_t = t
        self._trail.append((t, x, z))

    def _on_truth(self, msg: Truth) -> None:
        self._truth_seen = time.monotonic()
        self._add_trail(msg.t, msg.x, msg.z)

    def _on_state(self, msg: RobotState) -> None:
        if time.monotonic() - self._truth_seen > 0.5:  # no truth (real robot): the estimate
            self._add_trail(msg.t, msg.x, msg.z)

    def _on_hop(self, msg: HopEvent) -> None:
        with self._hops_lock:
            self._hops.append(msg)
            del self._hops[:-FOOTFALLS]

    # -- station loop ---------------------------------------------------------------------

    def update(self, now: float) -> None:
        """Redraw what changed: the ghost every call, the trail at TRAIL_REDRAW_HZ, the
        footfalls when a hop arrived."""
        truth, state = self._link.fresh_truth(), self._link.state
        show_ghost = truth is not None and state is not None and estimate_valid(state, truth)
        if show_ghost:
            self.ghost.position = (state.x, 0.0, state.z)
            self.ghost.wxyz = pitch_wxyz(state.pitch)
            leg = max(state.leg_length, 0.01)
            self._ghost_leg.scale = (1.0, 1.0, leg)
            self._ghost_leg.position = (0.0, 0.0, -leg / 2)
        if self.ghost.visible != show_ghost:
            self.ghost.visible = show_ghost
        if now >= self._next_trail:
            self._next_trail = now + 1.0 / TRAIL_REDRAW_HZ
            self._draw_trail()
        with self._hops_lock:
            hops = list(self._hops) if len(self._hops) != self._hops_drawn else None
            if hops is not None:
                self._hops_drawn = len(self._hops)
        if hops:
            self._draw_footfalls(hops)

    def _draw_trail(self) -> None:
        cols = self._trail.last()
        if cols.shape[1] < 2:
            return
        pts = np.stack([cols[1], np.zeros(cols.shape[1]), cols[2]], axis=1)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        # Older samples fade toward the background.
        age = np.linspace(1.0, 0.0, len(segs))[:, None]
        rgb = (np.array([60, 90, 160]) * (1 - age) + np.array([225, 225, 235]) * age).astype(
            np.uint8
        )
        colors = np.repeat(rgb[:, None, :], 2, axis=1)
        self._trail_node = self._server.scene.add_line_segments(
            "/trail", segs, colors, thickness=2.0, thickness_units="screen"
        )

    def _draw_footfalls(self, hops: list[HopEvent]) -> None:
        pts = np.array([(h.foot_x, 0.0, h.foot_z + 0.004) for h in hops], dtype=np.float32)
        colors = np.array([footfall_color(h.has_target, h.error_x) for h in hops], dtype=np.uint8)
        self._foot_node = self._server.scene.add_point_cloud(
            "/footfalls", pts, colors, point_size=0.02, point_shape="circle"
        )
