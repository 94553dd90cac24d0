"""Terrain scenarios: plain data plus a pymunk builder.

A scenario is a tuple of terrain pieces (:class:`Ground`, :class:`Box`). ``terrain_geometry``
gives the station plain dicts to draw; ``build_terrain`` adds static pymunk shapes. Add a
scenario (steps, the thesis' chair-and-desk course of section 2.3, Fig. 2.8) by adding an entry
to ``SCENARIOS``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import pymunk

from ._robot import CT_GROUND

__all__ = ["SCENARIOS", "Box", "Ground", "build_terrain", "terrain_geometry"]


@dataclass(frozen=True)
class Ground:
    """Infinite flat ground, top surface at height ``z`` (m)."""

    z: float = 0.0
    kind: str = "ground"


@dataclass(frozen=True)
class Box:
    """Rigid block from ``x_min`` to ``x_max`` (m) standing on the ground, top at ``z_top`` (m)."""

    x_min: float
    x_max: float
    z_top: float
    kind: str = "box"


SCENARIOS: dict[str, tuple[Ground | Box, ...]] = {
    "flat": (Ground(z=0.0),),
}

_GROUND_HALF_LENGTH = 1.0e4  # m
_GROUND_THICKNESS = 0.05  # m, segment radius; the segment is lowered so its top is at z


def _pieces(scenario: str) -> tuple[Ground | Box, ...]:
    try:
        return SCENARIOS[scenario]
    except KeyError:
        raise ValueError(
            f"unknown scenario {scenario!r}; known: {', '.join(sorted(SCENARIOS))}"
        ) from None


def terrain_geometry(scenario: str) -> list[dict]:
    """Plain dicts describing the terrain, e.g. ``{"kind": "ground", "z": 0.0}`` or
    ``{"kind": "box", "x_min": 1.0, "x_max": 1.5, "z_top": 0.2}`` (metres)."""
    return [asdict(p) for p in _pieces(scenario)]


def build_terrain(space: pymunk.Space, scenario: str, friction: float = 1.0) -> list[pymunk.Shape]:
    """Add the scenario's static shapes (collision type ``CT_GROUND``) to ``space``."""
    shapes: list[pymunk.Shape] = []
    sb = space.static_body
    for p in _pieces(scenario):
        if isinstance(p, Ground):
            zc = p.z - _GROUND_THICKNESS
            s = pymunk.Segment(
                sb, (-_GROUND_HALF_LENGTH, zc), (_GROUND_HALF_LENGTH, zc), _GROUND_THICKNESS
            )
        else:
            s = pymunk.Poly(
                sb,
                [(p.x_min, -1.0), (p.x_max, -1.0), (p.x_max, p.z_top), (p.x_min, p.z_top)],
            )
        s.friction = friction
        s.elasticity = 0.0
        s.collision_type = CT_GROUND
        shapes.append(s)
    space.add(*shapes)
    return shapes
