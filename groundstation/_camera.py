"""The operator's camera: a side view that follows the robot, per browser, and "Fit scene".

Following is the default: ``rate_hz`` times a second it moves every following browser's
camera (viser's ``client.camera.look_at`` / ``position``) toward a side view of the robot's
sagittal plane that keeps the robot and its next footholds in view, with first-order
smoothing so that a hop does not shake the view. "Follow robot" off frees the camera (the
browser's own orbit, pan and zoom); "Fit scene" frames the whole terrain and frees it too.

The control panel floats over the right of the canvas (about a third of a 1280 px window):
the robot and its footholds are kept in the left part (``ViewParams.screen_span``), so the
robot is not drawn behind the panel. (viser reports the canvas in drawn pixels, which
``render.js`` lowers on a software renderer: a fraction works where a pixel width would not.)
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import viser

from groundstation._footholds import surfaces


@dataclass(frozen=True)
class ViewParams:
    """The side view's geometry and smoothing."""

    fov_deg: float = 40.0
    """Vertical field of view, deg (narrower than viser's 75: less perspective between the
    terrain's near edge and the robot's plane)."""
    view_height_m: float = 1.4
    """m visible vertically in the robot's plane at the default zoom: the 0.3 m robot is
    about a fifth of the view's height."""
    max_view_height_m: float = 8.0
    """m: the farthest the follow zooms out to keep footholds in view."""
    elevation_deg: float = 8.0
    """deg the camera looks down: the terrain tops show as strips one can click."""
    look_height_m: float = 0.45
    """m above the terrain under the robot of the view's centre (a 3 m/s hop's apex is
    ~0.46 m above the CG at rest)."""
    margin_m: float = 0.3
    """m kept around the robot and the footholds."""
    lookahead: int = 2
    """Next footholds kept in view."""
    follow_tau_s: float = 0.35
    """s: time constant of the follow (at 1 m/s the view lags the robot by ~0.35 m)."""
    deadband_m: float = 0.005
    """m: smaller framing changes are not sent (a robot holding its spot sways by mm)."""
    rate_hz: float = 10.0
    """Follow updates per second: each is three camera messages the page must apply (and
    answer with its own camera), on a software renderer in the thread that polls the pad."""
    screen_span: tuple[float, float] = (0.05, 0.62)
    """Fractions of the canvas width, from its left, the robot and footholds are kept in."""

    def __post_init__(self) -> None:
        if not 5.0 <= self.fov_deg <= 120.0:
            raise ValueError(f"fov_deg {self.fov_deg} outside 5..120")
        if not 0 < self.view_height_m <= self.max_view_height_m:
            raise ValueError("need 0 < view_height_m <= max_view_height_m")
        if self.follow_tau_s <= 0:
            raise ValueError("follow_tau_s must be > 0")
        if not 0.0 <= self.screen_span[0] < self.screen_span[1] <= 1.0:
            raise ValueError(f"screen_span {self.screen_span} is not within 0..1")

    def distance(self, view_height: float) -> float:
        """Camera-to-plane distance (m) at which ``view_height`` (m) fills the view."""
        return view_height / 2 / math.tan(math.radians(self.fov_deg) / 2)


@dataclass(frozen=True)
class Framing:
    """What one view shows: centre x, z of the robot's plane and its visible height (m)."""

    x: float
    z: float
    height: float


def side_view(framing: Framing, params: ViewParams) -> tuple[tuple, tuple]:
    """(camera position, look-at point) of the side view of ``framing``, world frame."""
    d = params.distance(framing.height)
    el = math.radians(params.elevation_deg)
    look = (framing.x, 0.0, framing.z)
    return (framing.x, -d * math.cos(el), framing.z + d * math.sin(el)), look


def follow_framing(
    robot: tuple[float, float],
    ground_z: float,
    footholds: Sequence[tuple[float, float]],
    *,
    aspect: float,
    params: ViewParams,
) -> Framing:
    """The framing that keeps the robot (CG x, z) and the next footholds (x, z) within
    ``params.screen_span`` of the canvas' width (``aspect``: width / height); ``ground_z``:
    the top under the robot (m)."""
    xs = [robot[0], *(x for x, _ in footholds[: params.lookahead])]
    zs = [ground_z, *(z for _, z in footholds[: params.lookahead])]
    lo, hi = min(xs) - params.margin_m, max(xs) + params.margin_m
    left, right = params.screen_span
    z_lo, z_hi = min(zs), max(zs) + 2 * params.look_height_m
    aspect = max(aspect, 0.1)
    height = min(
        params.max_view_height_m,
        max(
            params.view_height_m,
            (hi - lo) / ((right - left) * aspect),
            z_hi - z_lo + params.margin_m,
        ),
    )
    # The span's middle at the middle of screen_span: that far left of the canvas' centre.
    x = (lo + hi) / 2 + (0.5 - (left + right) / 2) * height * aspect
    z = max((z_lo + z_hi) / 2, ground_z + params.look_height_m)
    return Framing(x, z, height)


def fit_framing(terrain: list, robot_x: float, *, aspect: float, params: ViewParams) -> Framing:
    """Everything of the terrain but the ground's far ends (its pieces, and 1 m beyond them
    on the ground) and the robot."""
    tops, _ = surfaces(terrain)
    xs = [robot_x - 1.5, robot_x + 1.5]
    zs = [0.0]
    for s in tops:
        if s.kind != "ground":
            xs += [s.x0 - 1.0, s.x1 + 1.0]
            zs += [s.z0, s.z1]
        else:
            zs.append(s.z0)
    framing = follow_framing(
        (min(xs), min(zs)),
        min(zs),
        [(max(xs), max(zs))],
        aspect=aspect,
        params=ViewParams(
            fov_deg=params.fov_deg,
            view_height_m=params.view_height_m,
            max_view_height_m=max(params.max_view_height_m, 40.0),
            elevation_deg=params.elevation_deg,
            look_height_m=params.look_height_m,
            margin_m=0.0,
            lookahead=1,
            follow_tau_s=params.follow_tau_s,
            screen_span=params.screen_span,
        ),
    )
    return framing


class ClientCamera:
    """One browser's camera: following or free, and its "View" controls."""

    def __init__(self, client: viser.ClientHandle, owner: CameraMan) -> None:
        self.client = client
        self._owner = owner
        self._ready = False
        self.framing: Framing | None = None
        """The framing last sent (None: not yet, or the camera is free)."""
        with client.gui.add_folder("View"):
            self.follow = client.gui.add_checkbox(
                "Follow robot",
                True,
                hint="The camera follows the robot and its next footholds; off: move it freely",
            )
            fit = client.gui.add_button(
                "Fit scene", hint="Show the whole terrain (frees the camera)"
            )
        fit.on_click(lambda _: owner.fit(self))
        self.follow.on_update(lambda _: self._follow_changed())
        # viser knows a browser's camera (and canvas size) only once it has reported it.
        client.camera.on_update(lambda _: self._camera_reported())
        client.camera.fov = math.radians(owner.params.fov_deg)

    def _camera_reported(self) -> None:
        self._ready = True

    def _follow_changed(self) -> None:
        if not self.follow.value:
            self.framing = None

    @property
    def ready(self) -> bool:
        return self._ready

    def aspect(self) -> float:
        """Width / height of this browser's canvas."""
        cam = self.client.camera
        w, h = cam.image_width, cam.image_height
        return w / h if w > 0 and h > 0 else 16 / 9

    def show(self, framing: Framing) -> None:
        position, look_at = side_view(framing, self._owner.params)
        with self.client.atomic():
            self.client.camera.up_direction = (0.0, 0.0, 1.0)
            self.client.camera.position = position
            self.client.camera.look_at = look_at
        self.framing = framing


class CameraMan:
    """The cameras of every browser of one station."""

    def __init__(self, server: viser.ViserServer, *, params: ViewParams | None = None) -> None:
        self.params = params or ViewParams()
        self._lock = threading.Lock()
        self._cameras: dict[int, ClientCamera] = {}
        self._terrain: list = []
        self._last_t: float | None = None
        self.robot_x = 0.0
        """The robot's x last drawn (m), for "Fit scene"; set by the station."""
        # The page's first view before any follow update: the same side view at x 0.
        position, look_at = side_view(
            Framing(0.0, self.params.look_height_m, self.params.view_height_m), self.params
        )
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        server.initial_camera.fov = math.radians(self.params.fov_deg)

    def add(self, client: viser.ClientHandle) -> ClientCamera:
        cam = ClientCamera(client, self)
        with self._lock:
            self._cameras[client.client_id] = cam
        return cam

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._cameras.pop(client_id, None)

    def set_terrain(self, terrain: list) -> None:
        self._terrain = terrain if isinstance(terrain, list) else []

    def ground_z(self, x: float, cg_z: float, t: float = 0.0) -> float:
        """The highest terrain top at ``x`` not above the CG (m; 0 without terrain)."""
        tops, _ = surfaces(self._terrain, t)
        under = [s.z_at(x) for s in tops if s.x0 <= x <= s.x1 and s.z_at(x) <= cg_z]
        return max(under) if under else 0.0

    def update(
        self,
        now: float,
        robot: tuple[float, float],
        footholds: Sequence[tuple[float, float]],
        *,
        terrain_t: float = 0.0,
    ) -> None:
        """Move every following camera one smoothing step toward the robot (CG x, z) and its
        next ``footholds`` (x, z), at monotonic time ``now`` (s)."""
        dt = 0.0 if self._last_t is None else max(0.0, now - self._last_t)
        self._last_t = now
        alpha = 1.0 - math.exp(-dt / self.params.follow_tau_s)
        ground = self.ground_z(robot[0], robot[1], terrain_t)
        with self._lock:
            cams = list(self._cameras.values())
        for cam in cams:
            if not cam.ready or not cam.follow.value:
                continue
            goal = follow_framing(robot, ground, footholds, aspect=cam.aspect(), params=self.params)
            prev = cam.framing
            if prev is not None:  # first-order smoothing toward the goal
                goal = Framing(
                    prev.x + alpha * (goal.x - prev.x),
                    prev.z + alpha * (goal.z - prev.z),
                    prev.height + alpha * (goal.height - prev.height),
                )
                steps = (goal.x - prev.x, goal.z - prev.z, goal.height - prev.height)
                if max(map(abs, steps)) < self.params.deadband_m:
                    continue  # three camera messages per browser saved
            cam.show(goal)

    def fit(self, cam: ClientCamera, robot_x: float | None = None) -> None:
        """Frame the whole terrain in ``cam``'s browser and free its camera."""
        cam.follow.value = False
        cam.framing = None
        if not cam.ready:
            return
        x = robot_x if robot_x is not None else self.robot_x
        framing = fit_framing(self._terrain, x, aspect=cam.aspect(), params=self.params)
        cam.show(framing)
        cam.framing = None  # free: the follow does not start from here
