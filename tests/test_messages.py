"""The message catalogue: codec round trips, JSON form, bad bytes, frames built by hand."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_link import (
    CATALOGUE,
    PROTOCOL_VERSION,
    Ack,
    Answered,
    DecodeError,
    Foothold,
    FootholdPlan,
    LeaseAction,
    LeaseGrant,
    LeaseRequest,
    LeaseState,
    MessageError,
    Mode,
    ModeCommand,
    ModeRequest,
    RobotState,
    VelocityCommand,
    decode,
    encode,
    from_json_dict,
    peek_seq,
    to_json_dict,
)

MESSAGES = sorted(CATALOGUE, key=lambda c: CATALOGUE[c].type_id)


def _scalar_strategy(kind: str, enum_type):
    if kind == "f32":
        return st.floats(width=32, allow_nan=False, allow_infinity=False)
    if kind == "f64":
        return st.floats(allow_nan=False, allow_infinity=False)
    if kind == "u8":
        return st.integers(0, 0xFF)
    if kind == "u16":
        return st.integers(0, 0xFFFF)
    if kind == "u32":
        return st.integers(0, 0xFFFFFFFF)
    if kind == "bool":
        return st.booleans()
    if kind == "enum":
        return st.sampled_from(list(enum_type))
    raise AssertionError(kind)


def _strategy_for(cls):
    """Any valid instance of a declared message, built from its own declaration."""
    fields = {}
    for f in CATALOGUE[cls].fields:
        if f.kind == "str":
            fields[f.name] = st.text(max_size=60)
        elif f.kind == "list":
            item_fields = {
                g.name: _scalar_strategy(g.metadata["kind"], g.metadata["enum"])
                for g in dataclasses.fields(f.item)
            }
            fields[f.name] = st.lists(st.builds(f.item, **item_fields), max_size=20).map(tuple)
        else:
            fields[f.name] = _scalar_strategy(f.kind, f.enum_type)
    return st.builds(cls, **fields)


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _sample(cls):
    """A valid instance with defaults (ModeCommand's mode and LeaseRequest's action have
    none)."""
    if cls is ModeCommand:
        return cls(mode=ModeRequest.HOP)
    if cls is LeaseRequest:
        return cls(action=LeaseAction.ACQUIRE)
    return cls()


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_binary_round_trip(cls, data):
    msg = data.draw(_strategy_for(cls))
    assert decode(encode(msg)) == msg
    assert decode(encode(msg), cls) == msg


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_json_round_trip(cls, data):
    msg = data.draw(_strategy_for(cls))
    assert from_json_dict(cls, to_json_dict(msg)) == msg


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
def test_every_truncation_and_extension_is_a_decode_error(cls):
    raw = encode(_sample(cls))
    for n in range(len(raw)):
        with pytest.raises(DecodeError):
            decode(raw[:n])
    with pytest.raises(DecodeError, match="trailing"):
        decode(raw + b"\x00")


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
def test_bad_header_is_a_decode_error(cls):
    raw = encode(_sample(cls))
    with pytest.raises(DecodeError, match="version"):
        decode(bytes([PROTOCOL_VERSION + 1]) + raw[1:])
    with pytest.raises(DecodeError, match="unknown message type"):
        decode(raw[:1] + bytes([250]) + raw[2:])
    other = next(c for c in MESSAGES if c is not cls)
    with pytest.raises(DecodeError, match="expected"):
        decode(raw, other)


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
@settings(max_examples=300, deadline=None)
@given(junk=st.binary(max_size=120))
def test_random_bytes_raise_only_decode_error(cls, junk):
    # Half the inputs get a valid header so the field decoders are exercised too.
    header = bytes([PROTOCOL_VERSION, CATALOGUE[cls].type_id])
    for payload in (junk, header + junk):
        with contextlib.suppress(DecodeError):  # anything else fails the test
            decode(payload)


def test_peek_seq_reads_type_and_seq_from_the_header_alone():
    """What the flight recorder reads in its Zenoh callback: a frame built by hand, then
    bytes it must give up on without raising."""
    frame = bytes([PROTOCOL_VERSION, CATALOGUE[RobotState].type_id]) + struct.pack("<I", 209)
    assert peek_seq(frame) == (RobotState, 209)  # the rest of the frame is not read
    assert peek_seq(encode(LeaseState(seq=70_000))) == (LeaseState, 70_000)
    assert peek_seq(frame[:5]) is None  # too short to hold a seq
    assert peek_seq(bytes([PROTOCOL_VERSION + 1]) + frame[1:]) is None  # another version
    assert peek_seq(frame[:1] + bytes([250]) + frame[2:]) is None  # unknown type


def test_velocity_command_frame_built_byte_by_byte():
    frame = (
        bytes([6, 10])  # protocol version 6, VelocityCommand
        + struct.pack("<I", 7)  # seq
        + struct.pack("<d", 1700000000.25)  # t_sent, Unix s
        + struct.pack("<ffff", 0.5, 0.0, 3.0, 0.0)  # vx, vy, vz, yaw_rate
        + struct.pack("<I", 0xC0FFEE)  # lease token
        + bytes([3])
        + b"pub"  # sender
        + struct.pack("<I", 12)  # auth_seq
        + bytes([4])
        + b"ab01"  # auth (a real one is 32 hex digits: robot_link.lease_auth)
    )
    msg = VelocityCommand(
        seq=7, t_sent=1700000000.25, vx=0.5, vz=3.0, lease=0xC0FFEE, sender="pub", auth_seq=12,
        auth="ab01",
    )  # fmt: skip
    assert decode(frame) == msg
    assert encode(msg) == frame


def test_foothold_plan_frame_built_byte_by_byte():
    frame = (
        bytes([6, 11])  # protocol version 6, FootholdPlan
        + struct.pack("<Id", 3, 2.0)
        + bytes([2])  # two footholds
        + struct.pack("<fffff", 0.5, 0.0, 0.0, 0.0, 3.0)
        + struct.pack("<fffff", 1.0, 0.0, 0.43, 0.0, 3.5)
        + struct.pack("<I", 9)  # lease token
        + bytes([0])  # no sender name
        + struct.pack("<I", 0)  # auth_seq
        + bytes([0])  # no auth
    )
    plan = decode(frame)
    assert plan == FootholdPlan(
        seq=3,
        t_sent=2.0,
        footholds=(
            Foothold(x=0.5),
            Foothold(x=1.0, z=struct.unpack("<f", struct.pack("<f", 0.43))[0], vz=3.5),
        ),
        lease=9,
    )


def test_mode_command_ack_and_lease_frames_built_byte_by_byte():
    mode = (
        bytes([6, 12])  # protocol version 6, ModeCommand
        + struct.pack("<Id", 5, 2.5)  # seq, t_sent
        + bytes([ModeRequest.ESTOP])  # byte 14: the inbox's E-stop lane reads it there
        + struct.pack("<I", 0)  # no lease: E-stop needs none
        + bytes([1])
        + b"w"
        + struct.pack("<I", 0)  # estop_epoch (a clear names the latch it clears)
        + struct.pack("<I", 0)  # auth_seq
        + bytes([0])  # no auth: an E-stop is not signed
    )
    assert mode[14] == ModeRequest.ESTOP
    assert decode(mode) == ModeCommand(seq=5, t_sent=2.5, mode=ModeRequest.ESTOP, sender="w")
    ack = Ack(
        seq=1,
        t=0.5,
        command_seq=4,
        accepted=True,
        mode=Mode.HOP,
        reason="",
        answers=Answered.MODE,
        client="c",
        lease=0,
    )
    assert encode(ack) == (
        bytes([6, 13])
        + struct.pack("<IdI?B", 1, 0.5, 4, True, Mode.HOP)
        + bytes([0])  # reason
        + bytes([Answered.MODE, 1])
        + b"c"
        + struct.pack("<I", 0)
    )
    req = LeaseRequest(seq=2, t_sent=1.0, action=LeaseAction.TAKE, client="id", name="me")
    assert encode(req) == (
        bytes([6, 14]) + struct.pack("<Id", 2, 1.0) + bytes([LeaseAction.TAKE, 2]) + b"id"
        + bytes([2]) + b"me" + struct.pack("<II", 0, 0) + bytes([0])  # lease, auth_seq, auth
    )  # fmt: skip
    grant = LeaseGrant(seq=3, t=1.5, command_seq=2, accepted=True, client="id", lease=8, key="0f")
    assert encode(grant) == (
        bytes([6, 16]) + struct.pack("<IdI?", 3, 1.5, 2, True) + bytes([0]) + bytes([2]) + b"id"
        + struct.pack("<I", 8) + bytes([2]) + b"0f"
    )  # fmt: skip
    state = LeaseState(seq=1, holder="id", holder_name="me", rejected=3, last_rejected="x")
    raw = encode(state)
    assert raw[:2] == bytes([6, 15]) and decode(raw) == state


def test_nan_and_bad_enum_in_bytes_are_decode_errors():
    good = encode(RobotState(mode=Mode.HOP))
    # RobotState: header(2) seq(4) t(8) mode(1) phase(1) x(4)...
    nan_x = good[:16] + struct.pack("<f", math.nan) + good[20:]
    with pytest.raises(DecodeError, match="non-finite"):
        decode(nan_x)
    bad_mode = good[:14] + bytes([99]) + good[15:]
    with pytest.raises(DecodeError, match="not a Mode"):
        decode(bad_mode)


def test_state_fits_one_xbee_frame():
    # 100-byte XBee Series 1 payload (docs/robot.md).
    assert len(encode(RobotState())) <= 100


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"vx": 0.5, "speed": 1}, "unknown field"),
        ({"vx": "fast"}, "expected a number"),
        ({"vx": True}, "expected a number"),
        ({"seq": -1}, "outside"),
        ({"seq": 1.5}, "expected an integer"),
    ],
)
def test_json_errors_name_the_field(data, match):
    with pytest.raises(MessageError, match=match):
        from_json_dict(VelocityCommand, data)


def test_non_finite_values_are_refused_on_encode():
    with pytest.raises(MessageError, match="finite"):
        encode(VelocityCommand(vx=math.nan))
    with pytest.raises(MessageError, match="finite"):
        encode(VelocityCommand(vz=math.inf))


def test_enum_json_uses_names():
    assert to_json_dict(ModeCommand(mode=ModeRequest.ESTOP))["mode"] == "estop"
    assert from_json_dict(ModeCommand, {"mode": "clear_estop"}).mode is ModeRequest.CLEAR_ESTOP
    with pytest.raises(MessageError, match="one of"):
        from_json_dict(ModeCommand, {"mode": "fly"})
    with pytest.raises(MessageError, match="mode"):
        from_json_dict(ModeCommand, {})


def test_json_schemas_come_from_the_catalogue_and_hold_its_json_form():
    import jsonschema

    from robot_link import json_schema

    for cls in CATALOGUE:
        schema = json_schema(cls)
        jsonschema.Draft202012Validator.check_schema(schema)
        assert set(schema["properties"]) == set(cls.__dataclass_fields__)
    state = to_json_dict(RobotState(seq=3, t=1.5, x=0.25, mode=Mode.HOP))
    jsonschema.validate(state, json_schema(RobotState))
    assert "[m]" in json_schema(RobotState)["properties"]["x"]["description"]  # units shown
    for bad in ({**state, "mode": "fly"}, {**state, "seq": -1}, {**state, "extra": 1}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, json_schema(RobotState))
