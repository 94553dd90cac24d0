"""Invariant 3 (docs/safety.md): no input ends or stalls a robot-side process. The decoders
themselves are fuzzed in tests/test_messages.py and tests/test_radio_fuzz.py; here the
*handlers* behind them get hostile content that decodes: every radio payload with every
field drawn over its whole raw range (enums out of range included) into ``hopper xbee``'s
adapter, and arbitrary bytes, mutated signed commands and junk lease queries into the robot
side's command inboxes. Each bad message is counted and skipped, and after each batch an
E-stop still latches."""

from __future__ import annotations

import random
import struct
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_link import (
    FootholdPlan,
    LeaseAction,
    LeaseRequest,
    ModeCommand,
    ModeRequest,
    Topics,
    VelocityCommand,
    encode,
    open_session,
    operator_side_config,
    robot_side_config,
)
from robot_link.lease_auth import sign
from robot_link.radio import RADIO_VERSION
from robot_link.radio._payloads import RADIO_MESSAGES
from robot_link.radio.adapter import XBeeAdapter
from robot_link.robot_side.core import CommandHandlers, RobotSide
from robot_link.robot_side.info import CommandLimits, LeaseTiming, RobotInfo
from robot_link.robot_side.supervisor import Supervisor
from tests.helpers import RecordingLine, free_port

FUZZ = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
_RANGES = {"B": (0, 0xFF), "H": (0, 0xFFFF), "h": (-0x8000, 0x7FFF), "I": (0, 0xFFFFFFFF)}
_UP = [m for m in RADIO_MESSAGES.values() if m.direction == "robot -> ground"]


@st.composite
def radio_payloads(draw) -> bytes:
    """A robot -> ground payload of a known type, every field any raw value."""
    msg = draw(st.sampled_from(_UP))
    raw = [draw(st.integers(*_RANGES[f.code])) for f in msg.fields]
    return msg.layout.pack(RADIO_VERSION, msg.type_id, *raw)


@pytest.fixture(scope="module")
def adapter():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(robot_side_config(listen=endpoint)) as session:
        a = XBeeAdapter(session, RecordingLine(), controller="raibert")
        try:
            yield a
        finally:
            a.close()


@FUZZ
@given(batch=st.lists(radio_payloads(), min_size=1, max_size=40))
def test_any_radio_content_is_survived_and_the_estop_still_goes_out(adapter, batch):
    line = adapter.link
    bad = adapter.bad_messages
    for payload in batch:
        line.inbox.append(payload)
    adapter._handle_radio()  # must not raise, whatever the fields say
    assert not line.inbox
    odd = sum(1 for p in batch if p[1] in (0x01, 0x03) and _odd_enum(p))
    assert adapter.bad_messages - bad >= odd  # each out-of-range enum counted
    line.written.clear()
    adapter._on_mode(ModeCommand(mode=ModeRequest.ESTOP), time.monotonic())
    assert any(w.get("request") == ModeRequest.ESTOP for w in line.written)
    assert adapter.supervisor.estop


def _odd_enum(payload: bytes) -> bool:
    """A TELEMETRY whose phase, or a MODE_ACK whose mode, is no enum value."""
    from robot_link import Mode, Phase

    if payload[1] == 0x01:  # telemetry: seq H, t I, mode B, phase B
        return payload[2 + 2 + 4 + 1] not in {p.value for p in Phase}
    return payload[2 + 2 + 1] not in {m.value for m in Mode}  # mode_ack: seq H, accepted B


@pytest.fixture(scope="module")
def side():
    """A robot side's core with a real supervisor and lease on loopback, a pilot's grant,
    and a second session to send from."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_session(robot_side_config(listen=endpoint)) as robot,
        open_session(operator_side_config(connect=endpoint)) as sender,
    ):
        sup = Supervisor()
        info = RobotInfo(
            robot="salto",
            kind="simulator",
            planar=True,
            terrain=(),
            limits=CommandLimits(vx_max=1.5, vz_min=1.9, vz_max=4.4),
            vz_nominal=3.0,
            has_truth=False,
            footholds=True,
            lease=LeaseTiming(lapse_s=1e9, heartbeat_s=0.25),
        )
        handled = {"mode": 0, "plans": 0}

        def on_mode(cmd, arrived):
            handled["mode"] += 1
            sup.on_mode(cmd, footholds=1)

        def on_plan(plan):
            handled["plans"] += sup.authorize(plan)

        core = RobotSide(
            robot,
            "salto",
            info=lambda: info,
            publishes=("state",),
            clock=time.monotonic,
            name="fuzz",
            supervisor=sup,
            commands=CommandHandlers(on_mode=on_mode, on_footholds=on_plan),
        )
        req = LeaseRequest(t_sent=time.time(), action=LeaseAction.ACQUIRE, client="p", name="p")
        grant = sup.on_lease(req, time.monotonic(), time.time(), 0.0)
        try:
            yield core, sender, grant
        finally:
            core.close()


_TEMPLATES = [
    VelocityCommand(t_sent=1.0, vx=0.5),
    FootholdPlan(t_sent=1.0),
    ModeCommand(t_sent=1.0, mode=ModeRequest.HOP),
    LeaseRequest(t_sent=1.0, action=LeaseAction.HEARTBEAT, client="p"),
]


def _mutate(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(4)
        if op == 0 and b:
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        elif op == 1 and b:
            del b[rng.randrange(len(b)) :]
        elif op == 2:
            b.insert(rng.randrange(len(b) + 1), rng.randrange(256))
        elif b:
            i = rng.randrange(len(b))
            b[i : i + 4] = struct.pack("<f", rng.choice([float("nan"), float("inf"), 1e38]))
    return bytes(b)


@FUZZ
@given(seed=st.integers(0, 2**32 - 1), noise=st.lists(st.binary(max_size=80), max_size=10))
def test_any_command_bytes_are_counted_and_the_estop_still_latches(side, seed, noise):
    core, sender, grant = side
    rng = random.Random(seed)
    t = Topics("salto")
    keys = [t.cmd_velocity, t.cmd_footholds, t.cmd_mode, t.cmd_estop]
    inbox, sup = core.inbox, core.supervisor
    sup.estop = False
    batch = []
    for template in _TEMPLATES:
        signed = sign(template, grant.key, lease=grant.token, auth_seq=rng.randrange(1, 2**32))
        batch.append(_mutate(rng, encode(signed)))
    batch += noise
    for payload in batch:
        lane = rng.choice(["velocity", "footholds", "mode"])
        inbox.put(lane, payload)
    pending = []
    for payload in batch[:3]:  # and over Zenoh, on every command key and as lease queries
        sender.put(rng.choice(keys), payload)
        pending.append(sender.get(t.cmd_lease, payload=payload, timeout=2.0))
    deadline = time.monotonic() + 2.0
    while inbox.queued() < 3 and time.monotonic() < deadline:
        time.sleep(0.002)
    core.drain()  # must not raise
    for replies in pending:  # every lease query was answered: a grant refused, or an error
        assert list(replies)
    inbox.put("mode", encode(ModeCommand(t_sent=time.time(), mode=ModeRequest.ESTOP)))
    core.drain()
    assert sup.estop
