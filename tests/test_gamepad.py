"""Gamepad mapping, input-frame validation and hold buttons (pure code). The pilot lease, now
kept by the robot side: tests/test_lease.py."""

from __future__ import annotations

import json
import math

import pytest

from groundstation._gamepad import (
    InputError,
    Limits,
    PadInterpreter,
    PadSettings,
    command_from,
    parse_frame,
    shape_axis,
)


def frame(axes=(0, 0, 0, 0), pressed=(), t_ms=1000.0, visible=True, keys=(), values=None):
    buttons = [0.0] * 17
    for b in pressed:
        buttons[b] = 1.0
    for b, v in (values or {}).items():
        buttons[b] = v
    return json.dumps(
        {
            "t_ms": t_ms,
            "visible": visible,
            "keys": list(keys),
            "pad": {"id": "Fake pad", "axes": list(axes), "buttons": buttons},
        }
    )


def test_shape_axis_deadzone_expo_and_sign():
    assert shape_axis(0.05, 0.08, 0.3) == 0.0
    assert shape_axis(0.08, 0.08, 0.0) == 0.0  # continuous at the deadzone edge
    assert shape_axis(1.0, 0.08, 0.3) == pytest.approx(1.0)
    assert shape_axis(-1.0, 0.08, 0.3) == pytest.approx(-1.0)
    # Half way out of the deadzone: s = 0.5, out = 0.7 * 0.5 + 0.3 * 0.125.
    assert shape_axis(0.54, 0.08, 0.3) == pytest.approx(0.3875)
    assert shape_axis(-0.54, 0.08, 1.0) == pytest.approx(-0.125)


def test_deadman_gates_the_stick_and_up_is_forward():
    lim, s = Limits(), PadSettings(vx_max=1.2)
    assert command_from(parse_frame(frame(axes=(0, -1, 0, 0))), s, lim, 3.0) is None
    cmd = command_from(parse_frame(frame(axes=(0.7, -1, 0.9, 0), pressed=[4])), s, lim, 3.0)
    assert cmd.vx == pytest.approx(1.2) and cmd.source == "pad"
    assert cmd.vy == 0.0 and cmd.yaw_rate == 0.0  # planar robot: no sideways, no yaw
    back = command_from(parse_frame(frame(axes=(0, 1, 0, 0), pressed=[4])), s, lim, 3.0)
    assert back.vx == pytest.approx(-1.2)
    # A 3D robot gets vy (stick left = +y) and yaw rate (stick left = +yaw).
    cmd3 = command_from(
        parse_frame(frame(axes=(-1, 0, -1, 0), pressed=[4])), s, Limits(planar=False), 3.0
    )
    assert cmd3.vy == pytest.approx(s.vy_max) and cmd3.yaw_rate == pytest.approx(s.yaw_rate_max)


def test_triggers_move_vz_between_the_limits_around_nominal():
    lim, s = Limits(vz_min=1.9, vz_max=4.4), PadSettings()
    full_rt = command_from(parse_frame(frame(pressed=[4], values={7: 1.0})), s, lim, 3.0)
    half_lt = command_from(parse_frame(frame(pressed=[4], values={6: 0.5})), s, lim, 3.0)
    assert full_rt.vz == pytest.approx(4.4)
    assert half_lt.vz == pytest.approx(3.0 - 0.5 * 1.1)


def test_hidden_page_and_keyboard():
    lim, s = Limits(), PadSettings(vx_max=1.0, keyboard_fraction=0.5)
    assert command_from(parse_frame(frame(pressed=[4], visible=False)), s, lim, 3.0) is None
    kb = parse_frame(json.dumps({"t_ms": 1, "keys": ["w"], "pad": None}))
    assert command_from(kb, s, lim, 3.0).vx == pytest.approx(0.5)
    ad = parse_frame(json.dumps({"t_ms": 1, "keys": ["a"], "pad": None}))
    assert command_from(ad, s, lim, 3.0) is None  # A/D mean nothing to a planar robot


@pytest.mark.parametrize(
    ("raw", "field"),
    [
        ("{not json", "not JSON"),
        ("[]", "object"),
        (json.dumps({"t_ms": "x"}), "t_ms"),
        (json.dumps({"t_ms": 1, "pad": {"id": "p", "axes": [None], "buttons": []}}), "axes[0]"),
        (json.dumps({"t_ms": 1, "pad": {"id": "p", "axes": [0, 3.0], "buttons": []}}), "axes[1]"),
        (json.dumps({"t_ms": 1, "pad": {"id": "p", "axes": [], "buttons": [True]}}), "buttons"),
        (json.dumps({"t_ms": 1, "visible": "yes"}), "visible"),
        (json.dumps({"t_ms": 1, "pad": {"id": "p", "axes": [0] * 99}}), "axes"),
    ],
)
def test_bad_frames_name_the_field(raw, field):
    with pytest.raises(InputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_frame(raw)


def test_nan_from_a_pad_is_an_error_not_zero():
    # gamepad.js turns NaN into null (JSON has no NaN); Python's json would also read NaN.
    with pytest.raises(InputError, match="not finite"):
        parse_frame('{"t_ms": 1, "pad": {"id": "p", "axes": [NaN], "buttons": []}}')


def test_b_held_half_a_second_estops_once_and_start_held_a_second_clears():
    interp, lim = PadInterpreter(), Limits()
    actions = []
    for t in range(0, 1001, 16):  # B held for a second, polled at ~60 Hz
        actions += interp.feed(parse_frame(frame(pressed=[1], t_ms=t)), lim, 3.0)[1]
    assert actions == ["estop"]
    # A short press does nothing; releasing re-arms.
    interp.feed(parse_frame(frame(t_ms=1100)), lim, 3.0)
    assert interp.feed(parse_frame(frame(pressed=[1], t_ms=1200)), lim, 3.0)[1] == []
    assert interp.feed(parse_frame(frame(pressed=[1], t_ms=1690)), lim, 3.0)[1] == []
    assert interp.feed(parse_frame(frame(pressed=[1], t_ms=1700)), lim, 3.0)[1] == ["estop"]
    clear = [interp.feed(parse_frame(frame(pressed=[9], t_ms=t)), lim, 3.0)[1] for t in (0, 999)]
    assert clear == [[], []]
    assert interp.feed(parse_frame(frame(pressed=[9], t_ms=1000)), lim, 3.0)[1] == ["clear_estop"]


def test_settings_are_checked():
    with pytest.raises(ValueError, match="deadzone"):
        PadSettings(deadzone=1.0)
    with pytest.raises(ValueError, match="vx_max"):
        PadSettings(vx_max=math.nan)


def test_limits_from_info_ignore_bad_fields():
    info = {"planar": False, "limits": {"vx_max": 1.2, "vz_min": "x", "vz_max": math.inf}}
    assert Limits.from_info(info) == Limits(vx_max=1.2, planar=False)
    assert Limits.from_info(None) == Limits()


def test_a_frame_that_is_not_text_is_an_error():
    with pytest.raises(InputError, match="JSON string"):
        parse_frame(5)
