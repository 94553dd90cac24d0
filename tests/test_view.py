"""The operator's view without a browser: what the banner and the Commanding line say in each
state, and where the following camera puts the robot and its footholds."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from groundstation._banner import banner_items
from groundstation._camera import Framing, ViewParams, fit_framing, follow_framing, side_view
from groundstation._hud import commanding_line
from groundstation._overlays import estimate_valid
from robot_link import Mode, Phase, RobotState, Truth

DRIVE = SimpleNamespace(source="gamepad", vx=0.5, vz=3.0)


def titles(**kw) -> list[str]:
    base = dict(alive=True, state=RobotState(mode=Mode.HOP), fallen=False, is_pilot=True)
    return [i.title for i in banner_items(**{**base, "pilot": "me", "replay": False, **kw})]


def test_the_banner_names_each_state_most_urgent_first():
    assert titles() == []  # hopping, piloted here
    assert titles(state=RobotState(mode=Mode.ESTOP, estop=True, phase=Phase.FALLEN)) == [
        "E-STOP LATCHED",
        "FALLEN",
    ]
    assert titles(fallen=True) == ["FALLEN"]
    assert titles(state=RobotState(mode=Mode.STAND)) == ["STANDING"]
    assert titles(state=RobotState(mode=Mode.LEAP)) == ["LEAPING"]
    assert titles(is_pilot=False) == ["NOT PILOT"]
    # A lost link: the last state is stale, so nothing is said from it.
    assert titles(alive=False, state=RobotState(mode=Mode.STAND, estop=True)) == ["LINK LOST"]
    # A replay: nobody pilots a recording, so no NOT PILOT.
    assert titles(replay=True, is_pilot=False) == ["REPLAY"]
    (item,) = banner_items(
        alive=True, state=RobotState(), fallen=False, is_pilot=False, pilot=None, replay=False
    )
    assert item.detail == "view only: the pilot is nobody"


def test_the_commanding_line_is_true_in_every_mode():
    def line(active=None, **state):
        return commanding_line(active, RobotState(**state))

    assert line(mode=Mode.HOP) == "Commanding: nothing (robot holds its spot)"
    assert commanding_line(None, RobotState(mode=Mode.HOP), holds_station=False) == (
        "Commanding: nothing (robot hops in place)"
    )
    assert line(DRIVE, mode=Mode.HOP) == "Commanding (gamepad): vx 0.50, vz 3.00 m/s"
    assert "E-stop latched" in line(mode=Mode.ESTOP, estop=True)
    assert "E-stop latched" in line(DRIVE, mode=Mode.HOP, estop=True)
    assert "robot fallen" in line(mode=Mode.HOP, phase=Phase.FALLEN)
    assert "robot fallen" in commanding_line(None, RobotState(mode=Mode.HOP), fallen=True)
    assert line(mode=Mode.STAND).startswith("Commanding: nothing (robot stands")
    assert line(mode=Mode.LEAP).startswith("Commanding: nothing (robot leaps")
    assert line(mode=Mode.FOOTHOLDS).startswith("Commanding: nothing (robot follows")
    assert line(mode=Mode.IDLE).startswith("Commanding: nothing (robot idle")
    # A stick moved while the robot stands is sent, and the line says it does nothing.
    assert line(DRIVE, mode=Mode.STAND).endswith("; gamepad input ignored)")
    assert commanding_line(None, None) == "Commanding: nothing (no state from the robot)"


def test_the_ghost_is_hidden_once_the_estimate_is_invalid():
    assert estimate_valid(RobotState(mode=Mode.HOP, phase=Phase.FLIGHT), Truth())
    assert not estimate_valid(RobotState(phase=Phase.FALLEN), Truth())
    assert not estimate_valid(RobotState(estop=True), Truth())
    assert not estimate_valid(RobotState(), Truth(fallen=True))


def screen_u(framing: Framing, x: float, aspect: float) -> float:
    """Fraction of the canvas width, from its left, of world x in the robot's plane."""
    return 0.5 + (x - framing.x) / (framing.height * aspect)


def test_the_follow_keeps_the_robot_and_its_next_footholds_left_of_the_panel():
    p = ViewParams()
    aspect = 1280 / 700
    alone = follow_framing((2.0, 0.3), 0.0, [], aspect=aspect, params=p)
    assert alone.height == p.view_height_m  # the default zoom
    assert p.screen_span[0] < screen_u(alone, 2.0, aspect) < p.screen_span[1]
    # Footholds 3 m ahead: zoomed out until robot and both footholds fit the span.
    far = follow_framing((2.0, 0.3), 0.0, [(4.0, 0.0), (5.0, 0.43)], aspect=aspect, params=p)
    assert far.height > p.view_height_m
    for x in (2.0, 4.0, 5.0):
        assert p.screen_span[0] <= screen_u(far, x, aspect) <= p.screen_span[1] + 1e-9, x
    # The camera looks down at the centre from the -y side, at the distance that shows it.
    position, look_at = side_view(far, p)
    assert look_at == (far.x, 0.0, far.z)
    d = math.dist(position, look_at)
    assert 2 * d * math.tan(math.radians(p.fov_deg) / 2) == pytest.approx(far.height)
    assert position[1] < 0 and position[2] > look_at[2]


def test_fit_scene_frames_every_terrain_piece():
    terrain = [
        {"kind": "ground", "z": 0.0},
        {"kind": "box", "x_min": 0.6, "x_max": 3.0, "z_top": 0.43},
    ]
    p, aspect = ViewParams(), 16 / 9
    f = fit_framing(terrain, 0.0, aspect=aspect, params=p)
    for x in (-0.4, 0.0, 3.0, 4.0):
        assert p.screen_span[0] - 1e-9 <= screen_u(f, x, aspect) <= p.screen_span[1] + 1e-9, x


def test_bad_view_parameters_are_refused():
    with pytest.raises(ValueError, match="fov_deg"):
        ViewParams(fov_deg=0.0)
    with pytest.raises(ValueError, match="screen_span"):
        ViewParams(screen_span=(0.7, 0.2))
