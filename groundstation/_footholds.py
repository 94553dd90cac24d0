"""Foothold geometry and ballistics (pure functions, SI units, world frame x forward, z up).

- :func:`surfaces` turns the terrain of ``hopper/{robot}/info`` into standable tops at time
  ``t`` (moving platforms offset along their path, ``robot_link.terrain_path``);
- :func:`pick` intersects a click ray with the terrain solids as the station draws them at
  time ``t`` (extruded over ``y`` in +-``depth`` / 2; the ground too: a strip of
  ``GROUND_THICKNESS`` over ``GROUND_X``, not an infinite plane) and returns the top surface
  point it lands on; for a planar robot, the point of that top in the robot's plane (y = 0)
  under the cursor;
- :func:`plan_hop` checks one hop between footholds: the flight, the takeoff limits, the
  friction cone, and the expected landing scatter from the thesis' sensitivity analysis
  (section 2.3, Fig. 2.7A: the liftoff horizontal velocity error is ~ sensitivity x touchdown
  angle error, the sensitivity growing about linearly with the vertical velocity, 0.13
  (m/s)/deg at 2.4 m/s and 0.35 (m/s)/deg at 4.0 m/s; touchdown angle errors had a standard
  deviation of 0.58 deg; the foot error is ~ velocity error x flight time).

Model of a hop: the CG-to-foot offset is the same at liftoff and touchdown, so the foot
travels the CG's ballistic displacement: dx = vx T, dz = vz T - g T^2 / 2, landing on the way
down. A leap (chapter 4) is planned as the robot plans it (``onboard.plan_leap``:
the lean at liftoff, eq. 4.20's leg and eq. 4.12's touchdown angle), and its arc is the CG's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard import FirmwareParams, plan_leap
from onboard.limits import COMMAND_LIMITS
from robot_link.terrain_path import platform_offset

G = 9.81
"""m/s^2."""
SENSITIVITY_POINTS = ((2.4, 0.13), (4.0, 0.35))
"""(vertical speed m/s, d vx_liftoff / d touchdown angle in (m/s)/deg), thesis section 2.3."""
SENSITIVITY_MIN = 0.03
"""(m/s)/deg: floor of the linear fit's extrapolation to slow hops."""
ANGLE_SIGMA_DEG = 0.58
"""Standard deviation of the touchdown pitch error, deg (thesis 2.3, random walk task)."""
SCATTER_SIGMAS = 2.0
"""The drawn landing scatter is +-2 standard deviations (95 %)."""
LEAN_SIGMA_RAD = 0.023
"""Standard deviation of the launch lean angle error, rad (thesis 4.4, Fig. 4.6: leaps)."""
FRICTION_MU = 1.0
"""Foot-terrain Coulomb friction assumed when info gives none (the simulator's default)."""
DEPTH = 0.4
"""m along y of the drawn terrain (``_scene.TERRAIN_DEPTH``)."""
GROUND_THICKNESS = 0.02
"""m: the ground is drawn (and picked) as a strip this thick under its top."""
GROUND_X = (-20.0, 20.0)
"""m: the ground's x range when info gives none (drawn and picked the same)."""
_FIRMWARE = FirmwareParams()
"""The robot's fast-layer parameters a leap is planned with (the simulated robot's)."""


@dataclass(frozen=True)
class Surface:
    """A standable top: z = z0 at x0 rising linearly to z1 at x1 (x0 < x1)."""

    kind: str
    """ground, box, foam or platform."""
    x0: float
    x1: float
    z0: float
    z1: float
    index: int
    """Index of the piece in the info terrain list (-1: none)."""

    def z_at(self, x: float) -> float:
        if not math.isfinite(self.x0) or not math.isfinite(self.x1) or self.x1 == self.x0:
            return self.z0
        return self.z0 + (self.z1 - self.z0) * (x - self.x0) / (self.x1 - self.x0)

    @property
    def slope(self) -> float:
        """dz/dx of the top."""
        if not (math.isfinite(self.x0) and math.isfinite(self.x1)) or self.x1 == self.x0:
            return 0.0
        return (self.z1 - self.z0) / (self.x1 - self.x0)


@dataclass(frozen=True)
class Solid:
    """A block under a top surface (box, foam slab, platform), for ray occlusion."""

    top: Surface
    z_bottom: float


def surfaces(terrain: list, t: float = 0.0) -> tuple[list[Surface], list[Solid]]:
    """Tops of the standable pieces of an info terrain list, and the solids under them.

    The ground is a strip over its x range (``GROUND_X`` by default); boxes, foam and
    platforms are blocks too, a moving
    platform where it is at robot/simulation time ``t`` (s; the geometry in info is its t = 0
    pose). Unknown kinds and targets (marks on the floor) add no surface."""
    tops: list[Surface] = []
    solids: list[Solid] = []
    for i, p in enumerate(terrain):
        if not isinstance(p, dict):
            continue
        try:
            kind = p.get("kind")
            if kind == "ground":
                z = float(p.get("z", 0.0))
                x0, x1 = float(p.get("x_min", GROUND_X[0])), float(p.get("x_max", GROUND_X[1]))
                s = Surface("ground", x0, x1, z, z, i)
                tops.append(s)
                solids.append(Solid(s, z - GROUND_THICKNESS))
            elif kind == "box":
                x0, x1, z0 = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
                z1 = float(p.get("z_top_at_x_max", z0))
                s = Surface("box", x0, x1, z0, z1, i)
                tops.append(s)
                solids.append(Solid(s, float(p.get("z_bottom", 0.0))))
            elif kind in ("foam", "platform"):
                x0, x1, top = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
                if kind == "platform":
                    dx, dz = platform_offset(p, t)
                    x0, x1, top = x0 + dx, x1 + dx, top + dz
                s = Surface(kind, x0, x1, top, top, i)
                tops.append(s)
                depth = float(p.get("thickness", 0.06 if kind == "foam" else 0.02))
                solids.append(Solid(s, top - depth))
        except (KeyError, TypeError, ValueError):
            continue  # the scene reports bad pieces; here they are simply not standable
    return tops, solids


@dataclass(frozen=True)
class Pick:
    """Where a click lands on the terrain."""

    x: float
    y: float
    z: float
    surface: Surface


def _ray_top(o, d, s: Surface, half_depth: float) -> float | None:
    """Ray parameter of the hit with the (sloped) top of ``s`` within its x range and depth."""
    # Plane z = z0 + k (x - x0): (oz + t dz) - z0 - k (ox + t dx - x0) = 0.
    k = s.slope
    x_ref = s.x0 if math.isfinite(s.x0) else 0.0
    denom = d[2] - k * d[0]
    if abs(denom) < 1e-12:
        return None
    t = (s.z_at(x_ref) + k * (o[0] - x_ref) - o[2]) / denom
    if t <= 0:
        return None
    x, y = o[0] + t * d[0], o[1] + t * d[1]
    if not (s.x0 - 1e-9 <= x <= s.x1 + 1e-9):
        return None
    if abs(y) > half_depth:
        return None
    return t


def _ray_block_sides(o, d, solid: Solid, half_depth: float) -> tuple[float, bool] | None:
    """Nearest hit with the block's sides: (t, True for the front/back faces y = +-h whose
    point lies under the top, False for the end faces x = x0, x1)."""
    s = solid.top
    best: tuple[float, bool] | None = None
    for y_face in (-half_depth, half_depth):
        if abs(d[1]) < 1e-12:
            break
        t = (y_face - o[1]) / d[1]
        if t <= 0:
            continue
        x, z = o[0] + t * d[0], o[2] + t * d[2]
        if s.x0 <= x <= s.x1 and solid.z_bottom <= z <= s.z_at(x) and (best is None or t < best[0]):
            best = (t, True)
    for x_face in (s.x0, s.x1):
        if abs(d[0]) < 1e-12:
            continue
        t = (x_face - o[0]) / d[0]
        if t <= 0:
            continue
        y, z = o[1] + t * d[1], o[2] + t * d[2]
        inside = abs(y) <= half_depth and solid.z_bottom <= z <= s.z_at(x_face)
        if inside and (best is None or t < best[0]):
            best = (t, False)
    return best


def pick(
    origin: tuple[float, float, float],
    direction: tuple[float, float, float],
    terrain: list,
    *,
    planar: bool = True,
    depth: float = DEPTH,
    t: float = 0.0,
) -> Pick | None:
    """The terrain top a click ray lands on, or None (nothing there: sky, empty space beside
    or below the terrain, or the end face of a block, a wall).

    A ray that meets the front or back face of a block (the ground strip included) first
    means the operator clicked the block seen from the side: the foothold is on its top. A
    planar robot's foothold is in its plane (y = 0) at the x where the ray crosses that plane,
    so that it is drawn under the cursor, not beside it (the top's near edge is nearer the
    camera than the plane: its x there is off by the perspective), clamped to the top's x
    range, at the top's height there; a 3D robot's is where the ray meets the top.

    ``t`` (s) is the robot/simulation time of the terrain as drawn: moving platforms are
    where the station shows them then (``RobotScene.terrain_t``)."""
    n = math.sqrt(sum(c * c for c in direction))
    if not all(math.isfinite(c) for c in (*origin, *direction)) or n == 0:
        return None
    d = tuple(c / n for c in direction)
    tops, solids = surfaces(terrain, t)
    h = depth / 2
    # (ray parameter, surface, landed on the top itself)
    best: tuple[float, Surface, bool] | None = None
    for s in tops:
        r = _ray_top(origin, d, s, h)
        if r is not None and (best is None or r < best[0]):
            best = (r, s, True)
    for solid in solids:
        side = _ray_block_sides(origin, d, solid, h)
        if side is not None and (best is None or side[0] < best[0] - 1e-9):
            best = (side[0], solid.top, side[1])
    if best is None:
        return None
    r, s, usable = best
    if not usable:
        return None  # the end face of a block: a wall, not a foothold
    x, y = origin[0] + r * d[0], origin[1] + r * d[1]
    if planar and abs(d[1]) > 1e-9 and -origin[1] / d[1] > 0:
        x = origin[0] - origin[1] / d[1] * d[0]  # where the ray crosses the robot's plane
    x = min(max(x, s.x0), s.x1)
    return Pick(x, 0.0 if planar else y, s.z_at(x), s)


def free_extent(s: Surface, x: float, terrain: list, t: float = 0.0) -> tuple[float, float]:
    """The x interval of ``s`` around ``x`` a landing may use: a block's top, or the ground
    between the blocks standing on it (moving platforms where they are at time ``t``, s;
    pass the ``t`` that gave ``s``)."""
    if s.kind != "ground":
        return s.x0, s.x1
    lo, hi = s.x0, s.x1
    _, solids = surfaces(terrain, t)
    for b in solids:
        if b.z_bottom <= s.z0 + 1e-6 and b.top.kind in ("box", "platform"):
            if b.top.x1 <= x:
                lo = max(lo, b.top.x1)
            elif b.top.x0 >= x:
                hi = min(hi, b.top.x0)
    return lo, hi


def sensitivity(vz: float) -> float:
    """d vx_liftoff / d touchdown angle, (m/s)/deg, at vertical speed ``vz`` (m/s): the linear
    fit through the thesis' two quoted points (section 2.3), floored at SENSITIVITY_MIN."""
    (v0, s0), (v1, s1) = SENSITIVITY_POINTS
    return max(SENSITIVITY_MIN, s0 + (s1 - s0) * (abs(vz) - v0) / (v1 - v0))


@dataclass(frozen=True)
class HopPlan:
    """One hop from a takeoff foothold to a landing foothold."""

    reachable: bool
    reason: str
    """Why not reachable, or a warning ("" when all is well)."""
    vx: float
    """Liftoff horizontal velocity needed, m/s (nan if the height cannot be reached)."""
    vz: float
    """Takeoff vertical velocity, m/s."""
    flight_time: float
    """s (nan if unreachable in height)."""
    scatter: float
    """One standard deviation of the landing x, m."""
    scatter_ok: bool
    """The +-SCATTER_SIGMAS landing interval stays on the clicked surface."""
    arc: tuple[tuple[float, float], ...]
    """(x, z) points of the foot's path, for drawing."""
    v_td: tuple[float, float] = (math.nan, math.nan)
    """Touchdown velocity (vx, vz) at the target, m/s: the next hop's incoming velocity."""

    @property
    def ok(self) -> bool:
        return self.reachable and self.scatter_ok


def plan_hop(
    start: tuple[float, float],
    target: tuple[float, float],
    vz: float,
    *,
    vx_max: float = COMMAND_LIMITS.vx_max,
    vz_min: float = COMMAND_LIMITS.vz_min,
    vz_max: float = COMMAND_LIMITS.vz_max,
    mu: float = FRICTION_MU,
    landing_extent: tuple[float, float] = (-math.inf, math.inf),
    v_in: tuple[float, float] = (0.0, -3.0),
    vz_after: float = 3.0,
    points: int = 24,
    leap: bool = False,
) -> HopPlan:
    """Check the hop from foothold ``start`` (x, z) to ``target`` (x, z), m, with takeoff
    vertical velocity ``vz`` (m/s); ``landing_extent`` is the x range of the target surface.

    Friction (approximate): a stance turns the touchdown velocity into the liftoff velocity;
    the ground impulse must lie in the friction cone, |dvx| <= mu |dvz|. Checked for the
    takeoff (from ``v_in``, the touchdown velocity at ``start``: hopping in place by default)
    and for the landing stance (braking to a hop in place at ``vz_after``).

    ``leap``: a chapter 4 leap from standing (stance-phase control), planned as the robot
    plans it (the default FirmwareParams): ``vx`` and the flight time are the plan's and the
    arc is the CG's, from liftoff to touchdown. The liftoff velocity is set by the lean angle,
    d vx / d lean = vz (eq. 4.15), so the scatter is ``vz x LEAN_SIGMA_RAD x flight time``; the
    landing ends balanced, not in a hop."""
    dx, dz = target[0] - start[0], target[1] - start[1]
    disc = vz * vz - 2.0 * G * dz
    if not (vz_min - 1e-9 <= vz <= vz_max + 1e-9):
        limits = f"takeoff vz {vz:.2f} m/s outside {vz_min:.1f}..{vz_max:.1f}"
    else:
        limits = ""
    if vz <= 0 or disc < 0:
        apex = vz * vz / (2 * G) if vz > 0 else 0.0
        reason = limits or f"too high: {dz:.2f} m up, apex only {apex:.2f} m at vz {vz:.2f}"
        return HopPlan(False, reason, math.nan, vz, math.nan, math.nan, False, ())
    try:
        leap_flight = plan_leap(_FIRMWARE, start, target, vz)[2] if leap else None
    except ValueError as e:  # the CG, not only the foot, must clear the target's height
        return HopPlan(False, str(e), math.nan, vz, math.nan, math.nan, False, ())
    if leap_flight is not None:
        t, vx = leap_flight.flight_time, leap_flight.velocity[0]
    else:
        t = (vz + math.sqrt(disc)) / G  # on the way down
        vx = dx / t
    vz_td = vz - G * t  # negative: falling at touchdown
    reasons = [limits] if limits else []
    if abs(vx) > vx_max + 1e-9:
        reasons.append(f"needs |vx| {abs(vx):.2f} > {vx_max:.2f} m/s")
    takeoff = abs(vx - v_in[0]) / (vz + abs(v_in[1]))
    landing = abs(vx) / (abs(vz_td) + vz_after)
    if takeoff > mu:
        reasons.append(f"takeoff stance outside the friction cone ({takeoff:.2f} > {mu})")
    if landing > mu:
        reasons.append(f"landing stance outside the friction cone ({landing:.2f} > {mu})")
    sigma = vz * LEAN_SIGMA_RAD * t if leap else sensitivity(vz) * ANGLE_SIGMA_DEG * t
    lo, hi = landing_extent
    scatter_ok = (
        lo <= target[0] - SCATTER_SIGMAS * sigma and target[0] + SCATTER_SIGMAS * sigma <= hi
    )
    warn = (
        "" if scatter_ok else f"landing scatter +-{SCATTER_SIGMAS * sigma:.2f} m leaves the surface"
    )
    times = [t * i / (points - 1) for i in range(points)]
    if leap_flight is not None:
        arc = tuple(leap_flight.cg_at(tt, G) for tt in times)
    else:
        arc = tuple((start[0] + vx * tt, start[1] + vz * tt - 0.5 * G * tt * tt) for tt in times)
    reachable = not reasons
    reason = "; ".join(reasons) if reasons else warn
    return HopPlan(reachable, reason, vx, vz, t, sigma, scatter_ok, arc, (vx, vz_td))


def default_vz(start_z: float, target_z: float, nominal: float, vz_max: float) -> float:
    """A takeoff vz for a new foothold: nominal, or enough to clear a step up with 0.1 m of
    margin above the landing (capped at ``vz_max``)."""
    need = math.sqrt(2 * G * max(0.0, target_z - start_z + 0.1))
    return round(min(vz_max, max(nominal, need)), 2)
