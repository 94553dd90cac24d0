"""Terrain scenarios: plain data plus a pymunk builder.

A scenario (:class:`Scenario`) is a tuple of terrain pieces, frozen dataclasses with a ``kind``:

- :class:`Ground` ("ground"): infinite flat floor;
- :class:`Box` ("box"): rigid block, flat or with a sloped top (a chair seat);
- :class:`Foam` ("foam"): compliant patch, a damped spring under a light plate;
- :class:`MovingPlatform` ("platform"): a board moved on a scripted path (a hand-carried board);
- :class:`Target` ("target"): a mark on the floor, visual only.

``terrain_geometry(name)`` gives the station the pieces as plain dicts
(``dataclasses.asdict``, JSON-ready) to draw; ``build_terrain(space, name)`` adds them to a
pymunk space and returns a :class:`Terrain` (its ``before_step(t)`` drives moving platforms).

Add a scenario by adding an entry to ``SCENARIOS``; nothing else needs to change (the station
draws whatever pieces the robot's info lists). A new *kind* of piece needs a dataclass here, a
branch in ``build_terrain`` and in ``_surface``, and a drawing in ``groundstation/_scene.py``.

Units SI. pymunk x = world x (forward), pymunk y = world z (up), gravity (0, -9.81). Every
surface the robot can stand on has collision type ``CT_GROUND``: the simulation's foot-contact
and fallen detection count contacts with that type. Terrain shapes never collide with each
other (``TERRAIN_CATEGORY`` filter): the foam plate does not rest on the floor under it and a
platform passes through anything static; only the robot (and test bodies) touch them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import pymunk

from robot_link.terrain_path import path_state, platform_offset

from ._robot import CT_GROUND

__all__ = [
    "SCENARIOS",
    "TERRAIN_CATEGORY",
    "Box",
    "Foam",
    "Ground",
    "MovingPlatform",
    "Scenario",
    "Target",
    "Terrain",
    "build_terrain",
    "platform_offset",
    "scenario_start_x",
    "terrain_geometry",
]


# --- pieces ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ground:
    """Infinite flat floor."""

    kind: str = field(default="ground", init=False)
    """Piece type tag for the dict form."""
    z: float = 0.0
    """Top surface height, m."""


@dataclass(frozen=True)
class Box:
    """Rigid block from ``x_min`` to ``x_max``, bottom ``z_bottom``; flat top at ``z_top`` or,
    if ``z_top_at_x_max`` is given, a straight slope from ``z_top`` at ``x_min`` to
    ``z_top_at_x_max`` at ``x_max`` (a chair seat). After construction ``z_top_at_x_max`` is
    always a number (``z_top`` for a flat box)."""

    kind: str = field(default="box", init=False)
    """Piece type tag for the dict form."""
    x_min: float
    """Near (-x) side, the one a robot coming forward meets first, m."""
    x_max: float
    """Far (+x) side, m."""
    z_top: float
    """Top height at ``x_min``, m."""
    z_top_at_x_max: float | None = None
    """Top height at ``x_max``, m; None = flat (becomes ``z_top``)."""
    z_bottom: float = 0.0
    """Bottom height, m (0 = standing on the floor)."""

    def __post_init__(self) -> None:
        if self.z_top_at_x_max is None:
            # Frozen dataclass: fill the default through object.__setattr__ so the dict form
            # always carries a number and readers need no None check.
            object.__setattr__(self, "z_top_at_x_max", self.z_top)
        if not self.x_max > self.x_min:
            raise ValueError(f"Box needs x_max > x_min, got {self.x_min}..{self.x_max}")
        if not min(self.z_top, self.z_top_at_x_max) > self.z_bottom:
            raise ValueError("Box top must be above its bottom")


@dataclass(frozen=True)
class Foam:
    """Compliant patch (thesis Fig. 3.8: about 170 N/m for small deflections, strongly
    damped): a light plate, top at ``z_top`` at rest, on a damped spring; it bottoms out
    ``thickness`` below its rest top. It sits on the floor, which stays underneath."""

    kind: str = field(default="foam", init=False)
    """Piece type tag for the dict form."""
    x_min: float
    """Left side, m."""
    x_max: float
    """Right side, m."""
    z_top: float
    """Plate top at rest (with only its own weight), m."""
    stiffness: float = 170.0
    """Spring constant of the whole patch, N/m."""
    damping: float = 2.0
    """Damping of the whole patch, N s/m."""
    thickness: float = 0.06
    """Travel from rest top to hard bottom, m (also the drawn foam thickness)."""
    plate_mass: float = 0.005
    """Mass of the moving plate, kg (small: the foam's own moving mass)."""
    stiffening_depth: float = 0.02
    """Foam densifies: the spring force is ``k x (1 + (x / d)^2)`` for compression x, so
    ``stiffness`` holds for small deflections only (as the thesis measured it), m."""

    def __post_init__(self) -> None:
        if not self.x_max > self.x_min:
            raise ValueError(f"Foam needs x_max > x_min, got {self.x_min}..{self.x_max}")
        if not (
            self.stiffness > 0
            and self.thickness > 0
            and self.plate_mass > 0
            and self.stiffening_depth > 0
        ):
            raise ValueError(
                "Foam needs positive stiffness, thickness, plate_mass and stiffening_depth"
            )


@dataclass(frozen=True)
class MovingPlatform:
    """A board moved on a scripted path (thesis Fig. 2.10, a hand-carried board).

    ``x_min``, ``x_max``, ``z_top`` give its placement at t = 0; at time t it is offset by
    :func:`platform_offset` (``robot_link.terrain_path``): along a straight segment,
    ``(amplitude_x, amplitude_z) * (sin(2 pi t / period_s + phase_rad) - sin(phase_rad))``.
    """

    kind: str = field(default="platform", init=False)
    """Piece type tag for the dict form."""
    x_min: float
    """Left end at t = 0, m."""
    x_max: float
    """Right end at t = 0, m."""
    z_top: float
    """Top surface height at t = 0, m."""
    thickness: float = 0.02
    """Board thickness, m."""
    amplitude_x: float = 0.15
    """Horizontal sway amplitude, m."""
    amplitude_z: float = 0.05
    """Vertical sway amplitude, m."""
    period_s: float = 4.0
    """Period of the sway, s."""
    phase_rad: float = 0.0
    """Phase of the sway at t = 0, rad."""

    def __post_init__(self) -> None:
        if not self.x_max > self.x_min:
            raise ValueError(f"MovingPlatform needs x_max > x_min, got {self.x_min}..{self.x_max}")
        if not (self.thickness > 0 and self.period_s > 0):
            raise ValueError("MovingPlatform needs positive thickness and period_s")


@dataclass(frozen=True)
class Target:
    """A narrow mark on the floor (thesis Fig. 4.9, foothold targets); drawn only."""

    kind: str = field(default="target", init=False)
    """Piece type tag for the dict form."""
    x: float
    """Centre, m."""
    width: float = 0.03
    """Width along x, m."""


Piece = Ground | Box | Foam | MovingPlatform | Target


@dataclass(frozen=True)
class Scenario:
    """A named course: its pieces and where the robot starts."""

    pieces: tuple[Piece, ...]
    """Terrain pieces; later pieces win ties in ``surface_at``."""
    start_x: float = 0.0
    """Robot start, world x, m."""
    description: str = ""
    """One line for humans (with the thesis figure it reproduces)."""


SCENARIOS: dict[str, Scenario] = {
    "flat": Scenario((Ground(),), description="flat floor"),
    "step": Scenario(
        (Ground(), Box(0.6, 3.0, 0.43)),
        description="a 0.43 m step from x = 0.6 m (thesis Fig. 3.9)",
    ),
    "chair-desk": Scenario(
        (
            Ground(),
            # Seat 0.37 m deep, 0.44 m high at its front (facing the robot), 0.40 m at the back.
            Box(0.40, 0.77, 0.44, z_top_at_x_max=0.40),
            Box(0.80, 1.50, 0.71),
        ),
        description="floor, chair seat, desk (thesis Fig. 2.8)",
    ),
    "foam": Scenario(
        (Ground(), Foam(-0.6, 0.6, 0.06, thickness=0.06)),
        description="a 0.06 m foam patch on the floor, robot starts on it (thesis Fig. 3.8)",
    ),
    "moving-platform": Scenario(
        (Ground(), MovingPlatform(0.40, 0.80, 0.10)),
        description="floor and a swaying 0.40 m board centred at x = 0.6 m (thesis Fig. 2.10)",
    ),
    "targets": Scenario(
        (Ground(), Target(0.0), Target(0.10), Target(0.40)),
        start_x=-0.234,
        description="floor marks at x = 0, 0.10, 0.40 m (thesis Fig. 4.9)",
    ),
}


def _scenario(name: str | Scenario) -> Scenario:
    """The scenario called ``name``, or ``name`` itself when it is one (an experiment's own
    course: ``Simulation(scenario=Scenario(...))``)."""
    if isinstance(name, Scenario):
        return name
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(
            f"unknown scenario {name!r}; known: {', '.join(sorted(SCENARIOS))}"
        ) from None


def terrain_geometry(scenario: str) -> list[dict]:
    """The scenario's pieces as plain dicts (metres), e.g. ``{"kind": "ground", "z": 0.0}``
    or ``{"kind": "box", "x_min": 0.6, "x_max": 3.0, "z_top": 0.43, "z_top_at_x_max": 0.43,
    "z_bottom": 0.0}``. Raises ValueError for an unknown name."""
    return [asdict(p) for p in _scenario(scenario).pieces]


def scenario_start_x(scenario: str) -> float:
    """Where the robot starts in this scenario, world x, m."""
    return _scenario(scenario).start_x


# --- surface queries (pure) -----------------------------------------------------------------


def _surface(pieces: tuple[Piece, ...], x: float, t: float) -> tuple[float, str]:
    """Highest standing surface top (m) at ``x`` (m), time ``t`` (s), and its kind."""
    best_z, best_kind = -math.inf, "none"
    for p in pieces:
        if isinstance(p, Ground):
            z = p.z
        elif isinstance(p, Box):
            if not p.x_min <= x <= p.x_max:
                continue
            z = p.z_top + (p.z_top_at_x_max - p.z_top) * (x - p.x_min) / (p.x_max - p.x_min)
        elif isinstance(p, Foam):
            if not p.x_min <= x <= p.x_max:
                continue
            z = p.z_top  # rest top; its live deflection is in the pymunk plate
        elif isinstance(p, MovingPlatform):
            dx, dz = platform_offset(p, t)
            if not p.x_min + dx <= x <= p.x_max + dx:
                continue
            z = p.z_top + dz
        else:  # Target: a mark, not a surface
            continue
        if z >= best_z:  # ties: the later piece lies on top
            best_z, best_kind = z, p.kind
    return best_z, best_kind


# --- pymunk builder -------------------------------------------------------------------------

TERRAIN_CATEGORY = 1 << 30
"""ShapeFilter category bit of every terrain shape; terrain masks it out so terrain pieces
never collide with each other (foam plate vs floor, platform vs boxes)."""
_TERRAIN_FILTER = pymunk.ShapeFilter(
    categories=TERRAIN_CATEGORY, mask=pymunk.ShapeFilter.ALL_MASKS() ^ TERRAIN_CATEGORY
)
_GROUND_HALF_LENGTH = 1.0e4  # m
_GROUND_THICKNESS = 0.05  # m, segment radius; the segment is lowered so its top is at z
_FOAM_TOP_TRAVEL = 0.005  # m the plate may rise above its rest top (groove end)
_FOAM_ANCHOR_DEPTH = 1.0  # m below the hard bottom: a long spring stays vertical


def _foam_force(k: float, depth: float):
    """pymunk spring force callback: ``k x (1 + (x / depth)^2)`` for compression x = rest -
    dist (stiffening foam), plain ``k x`` when stretched."""
    inv_d2 = 1.0 / (depth * depth)

    def force(spring: pymunk.DampedSpring, dist: float) -> float:
        x = spring.rest_length - dist
        return k * x * (1.0 + x * x * inv_d2) if x > 0.0 else k * x

    return force


class Terrain:
    """What ``build_terrain`` added to a space, and the per-step driver of moving pieces."""

    def __init__(self, pieces: tuple[Piece, ...]) -> None:
        self.pieces: tuple[Piece, ...] = pieces
        """The scenario's pieces."""
        self.shapes: list[pymunk.Shape] = []
        """Every pymunk shape added (collision type ``CT_GROUND``)."""
        self.bodies: list[pymunk.Body | None] = [None] * len(pieces)
        """Per piece: its own body (foam plate: dynamic; platform: kinematic) or None."""
        # (body, x0, z0, amplitude_x, amplitude_z, period_s, phase_rad) per moving platform,
        # precomputed so before_step does no attribute lookups on dataclasses.
        self._drives: list[tuple[pymunk.Body, float, float, float, float, float, float]] = []

    @property
    def has_moving(self) -> bool:
        """Any piece needs ``before_step``; False => the caller may skip the call."""
        return bool(self._drives)

    def before_step(self, t: float) -> None:
        """Drive moving platforms for the physics step starting at time ``t`` (s).

        Sets each kinematic body's velocity to the path's analytic derivative, so contacts
        see a moving surface (friction carries the foot), and resets its position to the
        analytic pose, so integration error never accumulates. Called every physics step.
        """
        for body, x0, z0, ax, az, period, phase in self._drives:
            dx, dz, vx, vz = path_state(ax, az, period, phase, t)
            body.position = (x0 + dx, z0 + dz)
            body.velocity = (vx, vz)

    def surface_height(self, x: float, t: float = 0.0) -> float:
        """Highest standing surface top (m) at world ``x`` (m) at time ``t`` (s): ground
        if no piece covers ``x``; foam counts at its rest top; -inf if there is nothing."""
        return _surface(self.pieces, x, t)[0]

    def surface_at(self, x: float, t: float = 0.0) -> str:
        """Kind of the top surface at ``x`` (m), time ``t`` (s): "ground", "box", "foam",
        "platform" (targets are marks, not surfaces), or "none"."""
        return _surface(self.pieces, x, t)[1]


def _finish(shape: pymunk.Shape, friction: float) -> pymunk.Shape:
    shape.friction = friction
    shape.elasticity = 0.0
    shape.collision_type = CT_GROUND
    shape.filter = _TERRAIN_FILTER
    return shape


def _slab(body: pymunk.Body, half_width: float, depth: float) -> pymunk.Poly:
    """Rectangle in ``body``'s frame: top edge on the origin, ``depth`` m below it."""
    hw = half_width
    return pymunk.Poly(body, [(-hw, -depth), (hw, -depth), (hw, 0.0), (-hw, 0.0)])


def build_terrain(space: pymunk.Space, scenario: str, friction: float = 1.0) -> Terrain:
    """Add the scenario to ``space``; returns the :class:`Terrain` (call its ``before_step(t)``
    before every ``space.step`` if ``has_moving``). ``friction`` is each terrain shape's
    friction coefficient (pymunk multiplies it by the other shape's)."""
    terrain = Terrain(_scenario(scenario).pieces)
    sb = space.static_body
    g = -space.gravity.y  # m/s^2, for the foam preload
    added: list = []
    for i, p in enumerate(terrain.pieces):
        if isinstance(p, Ground):
            zc = p.z - _GROUND_THICKNESS
            ends = (-_GROUND_HALF_LENGTH, zc), (_GROUND_HALF_LENGTH, zc)
            terrain.shapes.append(_finish(pymunk.Segment(sb, *ends, _GROUND_THICKNESS), friction))
        elif isinstance(p, Box):
            verts = [
                (p.x_min, p.z_bottom),
                (p.x_max, p.z_bottom),
                (p.x_max, p.z_top_at_x_max),
                (p.x_min, p.z_top),
            ]
            terrain.shapes.append(_finish(pymunk.Poly(sb, verts), friction))
        elif isinstance(p, Foam):
            cx = 0.5 * (p.x_min + p.x_max)
            # Infinite moment: the plate translates only. Body origin = centre of its top.
            plate = pymunk.Body(p.plate_mass, math.inf)
            plate.position = (cx, p.z_top)
            # The plate's shape fills the whole foam thickness so that nothing can slip under
            # it from the side; it passes through the floor when compressed (terrain filter).
            shape = _finish(_slab(plate, 0.5 * (p.x_max - p.x_min), p.thickness), friction)
            # Vertical travel only; the groove's ends are the hard bottom and a small top stop.
            groove = pymunk.GrooveJoint(
                sb, plate, (cx, p.z_top - p.thickness), (cx, p.z_top + _FOAM_TOP_TRAVEL), (0, 0)
            )
            # Spring from an anchor far below, preloaded by the plate's weight so the plate
            # rests with its top at z_top: only extra load (the robot) deflects it.
            z_anchor = p.z_top - p.thickness - _FOAM_ANCHOR_DEPTH
            rest = (p.z_top - z_anchor) + p.plate_mass * g / p.stiffness
            spring = pymunk.DampedSpring(
                sb, plate, (cx, z_anchor), (0, 0), rest, p.stiffness, p.damping
            )
            spring.force_func = _foam_force(p.stiffness, p.stiffening_depth)
            added += [plate, groove, spring]
            terrain.shapes.append(shape)
            terrain.bodies[i] = plate
        elif isinstance(p, MovingPlatform):
            cx = 0.5 * (p.x_min + p.x_max)
            board = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            board.position = (cx, p.z_top)  # origin = centre of its top, at t = 0
            terrain.shapes.append(
                _finish(_slab(board, 0.5 * (p.x_max - p.x_min), p.thickness), friction)
            )
            added.append(board)
            terrain.bodies[i] = board
            terrain._drives.append(
                (board, cx, p.z_top, p.amplitude_x, p.amplitude_z, p.period_s, p.phase_rad)
            )
        # Target: visual only, nothing to add.
    space.add(*added, *terrain.shapes)
    terrain.before_step(0.0)  # moving pieces start with their t = 0 velocity
    return terrain
