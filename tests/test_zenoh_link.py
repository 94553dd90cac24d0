"""Zenoh helpers with real sessions in two processes on loopback."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time

import zenoh

from robot_link import (
    RobotState,
    Topics,
    decode,
    open_session,
    operator_side_config,
    robot_side_config,
    zenoh_config,
)
from tests.helpers import free_port

ROBOT_SIDE = textwrap.dedent(
    """
    import sys, time
    from robot_link import RobotState, Topics, encode, open_session, robot_side_config
    topics = Topics("salto")
    with open_session(robot_side_config(listen=sys.argv[1])) as s:
        token = s.liveliness().declare_token(topics.alive)
        pub = s.declare_publisher(topics.state)
        print("ready", flush=True)
        for i in range(1, 100000):
            pub.put(encode(RobotState(seq=i, t=i * 0.01)))
            time.sleep(0.01)
    """
)


def test_default_configs_stay_on_loopback():
    """Multicast scouting is off everywhere; gossip only among this machine's sessions (a
    peer whose endpoints are all on loopback: docs/safety.md, invariant 11), never for a peer
    connected beyond it, whose 127.0.0.1 is another machine's."""
    for cfg in (robot_side_config(), operator_side_config(), zenoh_config()):
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        for endpoint in json.loads(cfg.get_json("listen/endpoints")):
            assert endpoint.startswith("tcp/127.0.0.1:")
    key = "scouting/gossip/enabled"
    assert json.loads(robot_side_config().get_json(key)) is False  # connects to nothing
    assert json.loads(operator_side_config().get_json(key)) is True  # loopback only
    beyond = zenoh_config(connect=["tcp/127.0.0.1:7446", "tcp/10.0.0.2:7446"])
    assert json.loads(beyond.get_json(key)) is False
    assert json.loads(robot_side_config().get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(operator_side_config().get_json("connect/endpoints")) == [
        "tcp/127.0.0.1:7447"
    ]


def test_config_file_keeps_multicast_off_unless_it_says_so(tmp_path):
    plain = tmp_path / "plain.json5"
    plain.write_text('{ mode: "peer", connect: { endpoints: ["tcp/127.0.0.1:9"] } }')
    cfg = operator_side_config(config_file=str(plain))
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    loud = tmp_path / "loud.json5"
    loud.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } } }')
    cfg = operator_side_config(config_file=str(loud))
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is True


def test_two_processes_exchange_state_and_liveliness():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    topics = Topics("salto")
    robot = subprocess.Popen(
        [sys.executable, "-c", ROBOT_SIDE, endpoint], stdout=subprocess.PIPE, text=True
    )
    try:
        assert robot.stdout.readline().strip() == "ready"
        with open_session(operator_side_config(connect=endpoint)) as s:
            states = s.declare_subscriber(topics.state, zenoh.handlers.RingChannel(64))
            alive = s.liveliness().declare_subscriber(
                topics.alive, zenoh.handlers.FifoChannel(16), history=True
            )
            first = decode(states.recv().payload.to_bytes(), RobotState)
            second = decode(states.recv().payload.to_bytes(), RobotState)
            assert second.seq > first.seq >= 1
            assert alive.recv().kind == zenoh.SampleKind.PUT
            robot.kill()  # a dead peer: its token must vanish quickly
            t0 = time.monotonic()
            gone = alive.recv()
            assert gone.kind == zenoh.SampleKind.DELETE
            assert time.monotonic() - t0 < 2.0
    finally:
        robot.kill()
        robot.wait()
