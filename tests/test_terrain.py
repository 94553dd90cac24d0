"""Terrain scenarios in real pymunk (what a body dropped on them does, the surface queries)
and in the station's scene (every kind drawn, platforms animated, unknown kinds skipped)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import pymunk
import pytest

from sim2d import (
    CT_GROUND,
    SCENARIOS,
    MovingPlatform,
    build_terrain,
    platform_offset,
    scenario_start_x,
    terrain_geometry,
)
from tests.helpers import free_port

G = 9.81
DT = 0.0005  # s, the simulator's physics step


def _space() -> pymunk.Space:
    space = pymunk.Space()
    space.gravity = (0.0, -G)
    # As in the simulator: pymunk's default slop (0.1) is 10 cm in SI units.
    space.collision_slop = 1.0e-4
    return space


def _drop_box(
    space: pymunk.Space, x: float, z_bottom: float, mass: float, w: float = 0.02, h: float = 0.02
) -> pymunk.Body:
    """A small dynamic box with its bottom at ``z_bottom`` (m), centred on ``x`` (m)."""
    body = pymunk.Body(mass, pymunk.moment_for_box(mass, (w, h)))
    body.position = (x, z_bottom + h / 2)
    shape = pymunk.Poly.create_box(body, (w, h))
    shape.friction = 1.0
    space.add(body, shape)
    return body


def _run(space: pymunk.Space, terrain, seconds: float, t0: float = 0.0) -> float:
    n = int(round(seconds / DT))
    for k in range(n):
        if terrain.has_moving:
            terrain.before_step(t0 + k * DT)
        space.step(DT)
    return t0 + n * DT


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_is_json_and_builds(name):
    geometry = terrain_geometry(name)
    assert json.loads(json.dumps(geometry)) == geometry
    assert geometry[0] == {"kind": "ground", "z": 0.0}
    space = _space()
    terrain = build_terrain(space, name, friction=0.8)
    assert all(s.collision_type == CT_GROUND and s.friction == 0.8 for s in terrain.shapes)
    assert [p["kind"] for p in geometry] == [p.kind for p in terrain.pieces]
    _run(space, terrain, 0.5)  # a moving or compliant piece must not blow up on its own
    for body in terrain.bodies:
        if body is not None:
            assert math.isfinite(body.position.x) and math.isfinite(body.position.y)


def test_box_rests_on_the_sloped_chair_seat_and_on_the_desk():
    space = _space()
    terrain = build_terrain(space, "chair-desk")
    seat = _drop_box(space, 0.50, 0.50, mass=0.05)
    desk = _drop_box(space, 1.20, 0.75, mass=0.05)
    _run(space, terrain, 2.0)

    slope = math.atan2(0.44 - 0.40, 0.37)  # the seat falls 4 cm toward the back
    expected_seat = 0.44 - 0.04 * (seat.position.x - 0.40) / 0.37
    assert terrain.surface_height(seat.position.x) == pytest.approx(expected_seat, abs=1e-9)
    # The box tilts with the seat; its centre is h/2 / cos(slope) above the seat's top.
    bottom = seat.position.y - 0.01 / math.cos(slope)
    assert bottom == pytest.approx(expected_seat, abs=1.5e-3)
    assert abs(bottom - 0.44) > 5e-3  # it is the slope, not a flat 0.44 m seat
    assert seat.angle == pytest.approx(-slope, abs=0.01)
    assert abs(seat.velocity.x) < 1e-3  # friction holds it on the 6 degree slope

    assert desk.position.y - 0.01 == pytest.approx(0.71, abs=1e-3)
    assert terrain.surface_at(desk.position.x) == "box"


def test_foam_sinks_by_weight_over_stiffness():
    space = _space()
    terrain = build_terrain(space, "foam")
    plate = terrain.bodies[1]
    _run(space, terrain, 0.3)
    assert plate.position.y == pytest.approx(0.06, abs=1e-4)  # unloaded: rests at its top

    mass = 0.111  # kg, the robot's mass
    box = _drop_box(space, 0.0, 0.0605, mass=mass, w=0.05)
    _run(space, terrain, 3.0)
    sink = 0.06 - (box.position.y - 0.01)
    expected = mass * G / 170.0  # 6.4 mm
    assert sink == pytest.approx(expected, rel=0.2)
    assert plate.position.x == pytest.approx(0.0, abs=1e-9)  # vertical travel only
    assert box.position.y > 0.01  # not through the floor


def test_platform_follows_its_path_and_carries_a_box():
    space = _space()
    terrain = build_terrain(space, "moving-platform")
    piece = terrain.pieces[1]
    assert isinstance(piece, MovingPlatform)
    board = terrain.bodies[1]
    assert terrain.has_moving
    cx0 = 0.5 * (piece.x_min + piece.x_max)

    box = _drop_box(space, cx0, piece.z_top, mass=0.05)
    # Start the box moving with the board, as if it had been riding it.
    box.velocity = board.velocity

    t = 0.0
    worst = 0.0
    for _ in range(20):
        t = _run(space, terrain, 0.1, t)
        dx, _ = platform_offset(piece, t)
        worst = max(worst, abs((box.position.x - cx0) - dx))
    assert worst < 5e-3
    assert t == pytest.approx(2.0)

    dx, dz = platform_offset(piece, t)
    assert board.position.x == pytest.approx(cx0 + dx, abs=1e-6)
    assert board.position.y == pytest.approx(piece.z_top + dz, abs=1e-6)
    # The path really moves it: 0.15 m forward at a quarter period.
    assert platform_offset(piece, 1.0) == pytest.approx((0.15, 0.05))
    assert box.position.y - 0.01 == pytest.approx(piece.z_top + dz, abs=1e-3)


def test_platform_offset_is_the_same_for_the_dict_the_station_gets():
    piece = MovingPlatform(0.0, 0.3, 0.1, phase_rad=0.7)
    geometry = json.loads(json.dumps(asdict(piece)))
    for t in (0.0, 0.4, 1.3, 7.9):
        assert platform_offset(geometry, t) == platform_offset(piece, t)
    assert platform_offset(piece, 0.0) == (0.0, 0.0)  # the geometry is the t = 0 pose


@pytest.mark.parametrize(
    ("name", "x", "t", "height", "kind"),
    [
        ("flat", 5.0, 0.0, 0.0, "ground"),
        ("step", 0.5, 0.0, 0.0, "ground"),
        ("step", 1.0, 0.0, 0.43, "box"),
        ("chair-desk", 0.40, 0.0, 0.44, "box"),  # seat front
        ("chair-desk", 0.77, 0.0, 0.40, "box"),  # seat back
        ("chair-desk", 0.785, 0.0, 0.0, "ground"),  # gap between chair and desk
        ("chair-desk", 1.0, 0.0, 0.71, "box"),
        ("foam", 0.0, 0.0, 0.06, "foam"),
        ("foam", 1.0, 0.0, 0.0, "ground"),
        ("moving-platform", 0.6, 0.0, 0.10, "platform"),
        ("moving-platform", 0.85, 1.0, 0.15, "platform"),  # moved +0.15, +0.05
        ("moving-platform", 0.5, 1.0, 0.0, "ground"),  # the board has left x = 0.5
        ("targets", 0.10, 0.0, 0.0, "ground"),  # marks are not surfaces
    ],
)
def test_surface_height(name, x, t, height, kind):
    terrain = build_terrain(_space(), name)
    assert terrain.surface_height(x, t) == pytest.approx(height, abs=1e-9)
    assert terrain.surface_at(x, t) == kind


def test_start_positions_and_moving_flags():
    assert scenario_start_x("targets") == pytest.approx(-0.234)
    assert scenario_start_x("foam") == 0.0
    assert not build_terrain(_space(), "chair-desk").has_moving
    assert [p["x"] for p in terrain_geometry("targets") if p["kind"] == "target"] == [0, 0.1, 0.4]


def test_unknown_scenario_names_the_known_ones():
    known = "chair-desk, flat, foam, moving-platform, step, targets"
    for call in (terrain_geometry, scenario_start_x, lambda n: build_terrain(_space(), n)):
        with pytest.raises(ValueError, match=f"^unknown scenario 'nope'; known: {known}$"):
            call("nope")


# --- the station draws what the robot's info lists ----------------------------------------


@pytest.fixture
def scene():
    import viser

    from groundstation._scene import RobotScene

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield RobotScene(server)
    finally:
        server.stop()


def test_station_draws_every_scenario_and_animates_the_platform(scene):
    for name in sorted(SCENARIOS):
        geometry = terrain_geometry(name)
        scene.set_terrain(geometry)
        assert len(scene._terrain) == len(geometry), name

    scene.set_terrain(terrain_geometry("chair-desk"))
    seat = scene._terrain[1]
    top = {round(float(x), 3): round(float(z), 3) for x, _, z in seat.vertices if z > 0}
    assert top == {0.40: 0.44, 0.77: 0.40}  # the drawn seat slopes like the simulated one

    scene.set_terrain(terrain_geometry("moving-platform"))
    board = scene._terrain[1]
    assert tuple(board.position) == pytest.approx((0.60, 0.0, 0.09))  # centre, 0.02 m thick
    scene.update_terrain(1.0)  # a quarter period: +0.15 m forward, +0.05 m up
    assert tuple(board.position) == pytest.approx((0.75, 0.0, 0.14), abs=1e-6)


def test_station_skips_unknown_or_broken_pieces_with_one_warning(scene, capsys):
    terrain = [
        {"kind": "ground", "z": 0.0},
        {"kind": "lava", "x_min": 0.0},
        {"kind": "lava", "x_min": 1.0},
        {"kind": "box", "x_min": 0.0},  # no x_max, z_top
        {"kind": "target", "x": 0.1, "width": 0.03},
    ]
    scene.set_terrain(terrain)
    scene.set_terrain(terrain)
    assert len(scene._terrain) == 2  # the ground and the target are drawn
    err = capsys.readouterr().err
    assert err.count("'lava' skipped") == 1
    assert err.count("'box' skipped") == 1
