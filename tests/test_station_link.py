"""The station's link: telemetry in (with loss and bad-byte counts), commands out."""

from __future__ import annotations

import time

import zenoh

from groundstation import RobotLink
from robot_link import (
    RobotState,
    Topics,
    VelocityCommand,
    decode,
    encode,
    open_session,
    operator_side_config,
    robot_side_config,
)
from tests.helpers import free_port


def _wait(cond, timeout=3.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.01)
    return cond()


def test_link_counts_losses_and_bad_bytes_and_sends_commands():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    topics = Topics("salto")
    with (
        open_session(robot_side_config(listen=endpoint)) as robot,
        open_session(operator_side_config(connect=endpoint)) as station,
    ):
        link = RobotLink(station, "salto")
        token = robot.liveliness().declare_token(topics.alive)
        cmds = robot.declare_subscriber(topics.cmd_velocity, zenoh.handlers.FifoChannel(8))
        pub = robot.declare_publisher(topics.state)
        assert _wait(lambda: pub.matching_status.matching and link.alive)
        for seq in (1, 2, 5):  # 3 and 4 lost on the way
            pub.put(encode(RobotState(seq=seq, t=seq * 0.005)))
        pub.put(b"\x01\x01 truncated")
        assert _wait(lambda: link.status().bad_messages == 1 and link.state.seq == 5)
        status = link.status()
        assert status.lost == 2 and status.alive and status.state_age_s < 1.0
        token.undeclare()
        assert _wait(lambda: not link.alive)
        sent = link.send_velocity(0.4, 3.1)
        got = decode(cmds.recv().payload.to_bytes(), VelocityCommand)
        assert got == decode(encode(sent)) and abs(got.t_sent - time.time()) < 1.0
        link.close()
