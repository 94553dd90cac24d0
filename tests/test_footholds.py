"""Foothold geometry and ballistics: click rays on the real terrain, hop checks, scatter."""

from __future__ import annotations

import math

import pytest

from groundstation._footholds import (
    G,
    default_vz,
    free_extent,
    pick,
    plan_hop,
    sensitivity,
)
from tests.helpers import CAMERA, STEP, ray_to

CHAIR = [
    {"kind": "ground", "z": 0.0},
    {"kind": "box", "x_min": 0.4, "x_max": 0.77, "z_top": 0.44, "z_top_at_x_max": 0.4},
    {"kind": "box", "x_min": 0.8, "x_max": 1.5, "z_top": 0.71, "z_top_at_x_max": 0.71},
]


def test_a_click_on_the_box_top_lands_at_the_box_height_not_z0():
    hit = pick(*ray_to((1.2, 0.0, 0.43)), STEP)
    assert hit is not None and hit.surface.kind == "box"
    assert hit.x == pytest.approx(1.2) and hit.z == pytest.approx(0.43) and hit.y == 0.0


def test_a_click_on_the_ground_in_front_of_the_step():
    hit = pick(*ray_to((0.2, 0.0, 0.0)), STEP)
    assert hit.surface.kind == "ground" and hit.z == 0.0 and hit.x == pytest.approx(0.2)


def test_the_sloped_chair_seat_gives_the_height_at_that_x():
    hit = pick(*ray_to((0.6, 0.0, 0.44 - 0.04 * 0.2 / 0.37)), CHAIR)
    assert hit.surface.index == 1
    assert hit.z == pytest.approx(0.44 - 0.04 * (hit.x - 0.4) / 0.37)
    assert hit.x == pytest.approx(0.6, abs=1e-6)


def test_a_click_on_the_front_face_means_the_top_above_it_in_the_robots_plane():
    # Aim at the side of the step facing the camera (y = -0.2), below its top: the foothold
    # is on the top, in the robot's plane (y = 0) where the click ray crosses it, so that it
    # is drawn under the cursor rather than at the face's x (off by the perspective).
    origin, d = ray_to((1.5, -0.2, 0.2))
    hit = pick(origin, d, STEP)
    assert hit.surface.kind == "box" and hit.z == pytest.approx(0.43) and hit.y == 0.0
    assert hit.x == pytest.approx(origin[0] - origin[1] / d[1] * d[0], abs=1e-9)
    assert hit.x == pytest.approx(0.5 + 1.0 * 3.5 / 3.3)


def test_the_ground_is_a_strip_a_click_beside_or_below_it_is_nothing():
    # Below the strip (its front face spans z -0.02..0 at y = -0.2): the ray passes under
    # the ground and meets nothing; an infinite ground plane would have taken it.
    assert pick(*ray_to((0.3, -0.2, -0.05)), STEP) is None
    # Beyond its far edge (y > 0.2), nothing either.
    assert pick(*ray_to((0.3, 0.25, 0.0)), STEP) is None
    # Its front face is the ground seen from the side: the top, in the robot's plane.
    origin, d = ray_to((0.3, -0.2, -0.01))
    hit = pick(origin, d, STEP)
    assert hit.surface.kind == "ground" and hit.z == 0.0
    assert hit.x == pytest.approx(origin[0] - origin[1] / d[1] * d[0], abs=1e-9)
    # On its top off the robot's plane: still the plane's x under the cursor.
    origin, d = ray_to((0.3, -0.1, 0.0))
    near = pick(origin, d, STEP)
    assert near.x == pytest.approx(origin[0] - origin[1] / d[1] * d[0], abs=1e-9)
    assert near.x != pytest.approx(0.3, abs=1e-3)


def test_the_riser_of_a_step_is_not_a_foothold_and_the_sky_is_nothing():
    # From the left, level with the riser (x = 0.6): the ray meets the wall x = 0.6.
    assert pick((-1.0, 0.0, 0.2), (1.0, 0.0, 0.0), STEP) is None
    assert pick(CAMERA, (0.0, 1.0, 0.3), STEP) is None  # looking up
    assert pick(CAMERA, (math.nan, 1.0, 0.0), STEP) is None


def test_a_3d_robot_keeps_the_y_of_the_click():
    hit = pick(*ray_to((1.2, 0.1, 0.43)), STEP, planar=False)
    assert hit.y == pytest.approx(0.1)


def test_flat_hop_numbers():
    # vz 3 m/s on flat ground: T = 2 vz / g; 0.5 m away needs vx = 0.5 / T.
    p = plan_hop((0.0, 0.0), (0.5, 0.0), 3.0)
    t = 2 * 3.0 / G
    assert p.reachable and p.flight_time == pytest.approx(t)
    assert p.vx == pytest.approx(0.5 / t)
    # Scatter: sensitivity at 3 m/s (linear through 0.13 @ 2.4 and 0.35 @ 4.0) x 0.58 deg x T.
    s = 0.13 + (0.35 - 0.13) * (3.0 - 2.4) / 1.6
    assert sensitivity(3.0) == pytest.approx(s)
    assert p.scatter == pytest.approx(s * 0.58 * t)
    assert p.arc[0] == (0.0, 0.0) and p.arc[-1] == pytest.approx((0.5, 0.0))


def test_step_up_onto_the_box():
    # 0.43 m up with vz 3.5: lands on the way down at T = (vz + sqrt(vz^2 - 2 g dz)) / g.
    p = plan_hop((0.3, 0.0), (1.0, 0.43), 3.5, landing_extent=(0.6, 3.0))
    t = (3.5 + math.sqrt(3.5**2 - 2 * G * 0.43)) / G
    assert p.ok and p.flight_time == pytest.approx(t) and p.vx == pytest.approx(0.7 / t)


def test_unreachable_footholds_say_why():
    too_high = plan_hop((0.0, 0.0), (0.5, 0.71), 3.0)
    assert not too_high.reachable and "too high" in too_high.reason
    too_far = plan_hop((0.0, 0.0), (1.5, 0.0), 2.0)  # T = 0.41 s: 3.7 m/s needed
    assert not too_far.reachable and "|vx|" in too_far.reason
    bad_vz = plan_hop((0.0, 0.0), (0.1, 0.0), 4.6)
    assert not bad_vz.reachable and "outside 1.9..4.4" in bad_vz.reason
    # Slippery ground (mu 0.1): starting and braking 1 m/s need more grip than that.
    slip = plan_hop((0.0, 0.0), (0.6, 0.0), 3.0, mu=0.1)
    assert not slip.reachable and "landing stance outside the friction cone" in slip.reason
    # From a run at -1 m/s, reversing to +1.2 m/s at takeoff on mu 0.3 ground.
    turn = plan_hop((0.0, 0.0), (0.6, 0.0), 2.0, mu=0.3, v_in=(-1.0, -2.0))
    assert "takeoff stance outside the friction cone" in turn.reason


def test_scatter_that_leaves_a_narrow_seat_is_marked():
    # The 0.37 m chair seat from the floor at vz 4.0: sigma ~ 0.35 * 0.58 * T.
    p = plan_hop((0.0, 0.0), (0.5, 0.43), 4.0, landing_extent=(0.4, 0.77))
    assert p.reachable and not p.scatter_ok and "scatter" in p.reason
    centred = plan_hop((0.0, 0.0), (0.585, 0.42), 3.2, landing_extent=(0.4, 0.77))
    assert centred.ok, centred.reason


def test_free_ground_stops_at_the_blocks_and_default_vz_clears_steps():
    ground = pick(*ray_to((0.2, 0.0, 0.0)), STEP).surface
    assert free_extent(ground, 0.2, STEP) == (-20.0, 0.6)  # the drawn ground strip's end
    assert default_vz(0.0, 0.0, 3.0, 4.4) == 3.0
    assert default_vz(0.0, 0.71, 3.0, 4.4) == pytest.approx(math.sqrt(2 * G * 0.81), abs=0.01)


def test_a_leap_scatters_by_the_lean_error_not_the_touchdown_angle_error():
    from groundstation._footholds import LEAN_SIGMA_RAD

    hop = plan_hop((0.0, 0.0), (0.4, 0.0), 3.0)
    leap = plan_hop((0.0, 0.0), (0.4, 0.0), 3.0, v_in=(0.0, 0.0), leap=True)
    t = leap.flight_time
    assert t == pytest.approx(2 * 3.0 / 9.81, abs=0.01)  # about the hop's, not exactly
    # eq. 4.15: d vx / d lean = vz; the lean error std 0.023 rad (Fig. 4.6)
    assert leap.scatter == pytest.approx(3.0 * LEAN_SIGMA_RAD * t)
    assert leap.scatter < 0.6 * hop.scatter  # stance control is the more precise (section 4.2)


def test_a_leap_is_drawn_as_the_robot_plans_it():
    """The leap's arc is the CG's flight of the robot's own plan (onboard.plan_leap):
    it leaves ~0.22 m above the foot leaning toward the target, and ends where the leg, at eq.
    4.12's touchdown angle, puts the foot on the target; the plan's vx is slower than a
    foot-to-foot parabola's because the CG starts ahead of the foot."""
    from onboard import FirmwareParams, plan_leap

    leap = plan_hop((0.0, 0.0), (0.4, 0.0), 3.0, v_in=(0.0, 0.0), leap=True)
    theta_c, _, flight = plan_leap(FirmwareParams(), (0.0, 0.0), (0.4, 0.0), 3.0)
    assert leap.reachable and leap.vx == pytest.approx(flight.velocity[0])
    assert flight.foot_x == pytest.approx(0.4, abs=1e-5)
    (x0, z0), (x1, z1) = leap.arc[0], leap.arc[-1]
    assert x0 == pytest.approx(0.223 * math.sin(theta_c)) and 0.21 < z0 < 0.23
    assert x1 - flight.touchdown_leg * math.sin(flight.touchdown_angle) == pytest.approx(0.4)
    assert z1 == pytest.approx(flight.touchdown_leg * math.cos(flight.touchdown_angle), abs=1e-3)
    assert leap.vx < 0.9 * plan_hop((0.0, 0.0), (0.4, 0.0), 3.0).vx


def _board_at(t):
    """The moving-platform scenario's terrain and its board's (x_min, x_max, z_top) at t."""
    from robot_link.terrain_path import platform_offset
    from sim2d import terrain_geometry

    terrain = terrain_geometry("moving-platform")
    board = next(p for p in terrain if p["kind"] == "platform")
    dx, dz = platform_offset(board, t)
    return terrain, (board["x_min"] + dx, board["x_max"] + dx, board["z_top"] + dz)


def test_a_click_on_the_moving_board_lands_on_its_top_where_it_is_now():
    # t = 1 s (a quarter period): the board has moved from 0.40..0.80 m, top 0.10 m,
    # to 0.55..0.95 m, top 0.15 m.
    terrain, (x0, x1, top) = _board_at(1.0)
    assert (x0, x1, top) == pytest.approx((0.55, 0.95, 0.15))
    hit = pick(*ray_to((0.88, 0.0, top)), terrain, t=1.0)
    assert hit is not None and hit.surface.kind == "platform"
    assert hit.x == pytest.approx(0.88) and hit.z == pytest.approx(0.15)
    # The landing extent is the board as it is now (the scatter check).
    assert free_extent(hit.surface, hit.x, terrain, 1.0) == pytest.approx((0.55, 0.95))
    # Seen from the side: its front face, below the top, means the top above it.
    side = pick(*ray_to((0.9, -0.2, top - 0.01)), terrain, t=1.0)
    assert side.surface.kind == "platform" and side.z == pytest.approx(0.15)


def test_a_click_where_the_board_was_at_t0_no_longer_hits_it():
    terrain, (x0, _, _) = _board_at(1.0)
    assert x0 > 0.5  # the board has left x = 0.45
    # At t = 0 this click is on the board ...
    then = pick(*ray_to((0.45, 0.0, 0.10)), terrain, t=0.0)
    assert then.surface.kind == "platform" and then.z == pytest.approx(0.10)
    # ... at t = 1 s the ray passes where the board was, over the ground strip, and meets
    # nothing: not the board where it was.
    assert pick(*ray_to((0.45, 0.0, 0.10)), terrain, t=1.0) is None
    # Aimed at the floor there, the floor.
    floor = pick(*ray_to((0.45, 0.0, 0.0)), terrain, t=1.0)
    assert floor.surface.kind == "ground" and floor.z == 0.0
