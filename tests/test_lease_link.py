"""The pilot lease over real Zenoh sessions on loopback: the simulator's robot side keeps it
(in-process SimNode), clients ask for it (robot_link.lease_link.LeaseClient) and real
`hopper pub` processes take it, are refused it (exit 3) and lose it (exit 4)."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest
import zenoh

from robot_link import (
    LeaseChange,
    LeaseState,
    ModeCommand,
    ModeRequest,
    RobotState,
    Topics,
    VelocityCommand,
    decode,
    encode,
    open_session,
    operator_side_config,
    robot_side_config,
)
from robot_link.lease_link import LeaseClient
from sim2d.node import NodeOptions, SimNode
from tests.helpers import free_port, hopper

TOPICS = Topics("salto")


@dataclass
class Robot:
    node: SimNode
    endpoint: str
    session: zenoh.Session
    """An operator-side session connected to the robot side (the clients' session)."""
    lease_states: list[LeaseState]
    states: list[RobotState]

    def wait(self, cond: Callable[[], object], timeout: float = 5.0, what: str = "") -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f"timed out: {what}"
            time.sleep(0.01)

    @property
    def lease(self) -> LeaseState:
        return self.lease_states[-1]


@pytest.fixture
def robot() -> Iterator[Robot]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_session(robot_side_config(listen=endpoint)) as robot_session,
        open_session(operator_side_config(connect=endpoint)) as session,
    ):
        node = SimNode(robot_session, NodeOptions())
        thread = threading.Thread(target=node.run, daemon=True)
        thread.start()
        r = Robot(node, endpoint, session, [], [])
        subs = [
            session.declare_subscriber(
                TOPICS.lease, lambda s: r.lease_states.append(decode(s.payload.to_bytes()))
            ),
            session.declare_subscriber(
                TOPICS.state, lambda s: r.states.append(decode(s.payload.to_bytes()))
            ),
        ]
        try:
            r.wait(lambda: r.lease_states and r.states, 5, "first LeaseState and RobotState")
            yield r
        finally:
            for sub in subs:
                sub.undeclare()
            node.stop()
            thread.join(timeout=5)
            node.close()


def test_one_pilot_tokens_checked_estop_from_anyone_and_a_silent_holder_lapses(robot):
    assert robot.lease.holder == "" and robot.lease.change is LeaseChange.NONE
    a = LeaseClient(robot.session, "salto", name="client A")
    b = LeaseClient(robot.session, "salto", name="client B")
    vel = robot.session.declare_publisher(TOPICS.cmd_velocity)
    mode = robot.session.declare_publisher(TOPICS.cmd_mode)
    try:
        assert a.acquire().accepted and a.held
        robot.wait(lambda: robot.lease.holder == a.client_id, what="A in LeaseState")
        assert robot.lease.holder_name == "client A" and robot.lease.change is LeaseChange.GRANTED
        refused = b.acquire()
        assert not refused.accepted and refused.reason.startswith("piloted by client A")
        assert not b.held
        # a command without the token: dropped, counted and its sender named, for everyone
        robot.wait(lambda: vel.matching_status.matching, what="node subscribed")
        vel.put(encode(VelocityCommand(t_sent=time.time(), vx=1.0, sender="rogue script")))
        robot.wait(lambda: robot.lease.rejected == 1, what="rejected count")
        assert robot.lease.last_rejected == "rogue script"
        # the holder's commands drive
        for _ in range(10):
            vel.put(encode(a.sign(VelocityCommand(t_sent=time.time(), vx=0.4, **a.credentials()))))
            time.sleep(0.05)
        assert robot.states[-1].cmd_vx == pytest.approx(0.4)
        # B takes control: A is told by whom, A's commands no longer count and the command
        # in force ends at once (not 0.3 s later)
        took = b.take()
        t_take = time.monotonic()
        assert took.accepted and took.reason == "control taken from client A"
        robot.wait(lambda: not a.held, 2, "A notices")
        assert a.lost == "control taken by client B"
        n = len(robot.states)
        robot.wait(lambda: len(robot.states) > n + 2)
        assert robot.states[-1].cmd_vx == 0.0 and time.monotonic() - t_take < 0.3
        vel.put(
            encode(
                VelocityCommand(
                    t_sent=time.time(), vx=1.0, **{**a.credentials(), "lease": took.lease - 1}
                )
            )
        )
        robot.wait(lambda: robot.lease.rejected == 2, what="A's stale token rejected")
        assert robot.lease.last_rejected == "client A"
        assert robot.lease.change is LeaseChange.TAKEN and robot.lease.previous_name == "client A"
        # E-stop from A (no lease), latched; A cannot clear it, B can
        mode.put(encode(ModeCommand(seq=1, mode=ModeRequest.ESTOP, sender="client A")))
        robot.wait(lambda: robot.states[-1].estop, what="estop latched")
        mode.put(encode(ModeCommand(seq=2, mode=ModeRequest.CLEAR_ESTOP, sender="client A")))
        time.sleep(0.3)
        assert robot.states[-1].estop
        epoch = robot.states[-1].estop_epoch
        clear = b.sign(
            ModeCommand(seq=3, mode=ModeRequest.CLEAR_ESTOP, estop_epoch=epoch, **b.credentials())
        )
        mode.put(encode(clear))
        robot.wait(lambda: not robot.states[-1].estop, what="estop cleared by the pilot")
        # B goes silent (no release, no heartbeat): its lease lapses within about a second
        b.close(release=False)
        t_silent = time.monotonic()
        robot.wait(lambda: robot.lease.holder == "", 3, "lapse")
        assert 0.7 < time.monotonic() - t_silent < 2.0
        assert robot.lease.change is LeaseChange.LAPSED and robot.lease.previous_name == "client B"
        assert a.acquire().accepted  # free again
    finally:
        a.close()
        b.close()


def _pub(robot: Robot, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hopper", "pub", *args, "--connect", robot.endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_pub_needs_the_lease_takes_it_with_take_and_stops_when_it_is_taken(robot):
    vel_key = "hopper/salto/cmd/velocity"
    owner = LeaseClient(robot.session, "salto", name="station@lab:8080 browser 1")
    try:
        assert owner.acquire().accepted
        # held by someone else: exit 3, naming the holder and since when
        refused = hopper("pub", vel_key, '{"vx": 0.3}', "--connect", robot.endpoint)
        assert refused.returncode == 3, refused.stderr
        assert re.search(
            r"hopper pub: error: salto is piloted by station@lab:8080 browser 1 since "
            r"\d\d:\d\d:\d\d: use --take to take control",
            refused.stderr,
        ), refused.stderr
        # E-stop needs no lease: it always works
        stop = hopper(
            "pub", "hopper/salto/cmd/mode", '{"mode": "estop"}', "--connect", robot.endpoint
        )
        assert stop.returncode == 0 and stop.stdout.startswith("Ack: estop accepted"), stop
        clear = hopper(
            "pub", "hopper/salto/cmd/mode", '{"mode": "clear_estop"}', "--connect", robot.endpoint
        )
        assert clear.returncode == 3  # clearing it does need the lease
        robot.wait(lambda: robot.states[-1].estop)
        # --take: pub pilots; the old holder is told by whom
        rate = _pub(robot, vel_key, '{"vx": 0.5}', "--rate", "20", "--duration", "20", "--take")
        robot.wait(lambda: not owner.held, 10, "pub took the lease")
        assert re.fullmatch(rf"control taken by pub@\S+ pid {rate.pid}", owner.lost), owner.lost
        assert robot.lease.holder_name == f"{owner.lost.removeprefix('control taken by ')}"
        # taken back while pub --rate runs: pub stops at once, exit 4, saying by whom
        assert owner.take().accepted
        t_take = time.monotonic()
        out, err = rate.communicate(timeout=10)
        assert rate.returncode == 4, err
        assert "hopper pub: error: control taken by station@lab:8080 browser 1" in err
        assert time.monotonic() - t_take < 3.0
        # a free lease: pub takes it for the command and gives it back after
        owner.release()
        robot.wait(lambda: robot.lease.holder == "", what="released")
        done = hopper(
            "pub", "hopper/salto/cmd/mode", '{"mode": "clear_estop"}', "--connect", robot.endpoint
        )
        assert done.returncode == 0 and "clear_estop accepted" in done.stdout, done.stderr
        robot.wait(lambda: not robot.states[-1].estop)
        robot.wait(lambda: robot.lease.holder == "", what="pub released the lease")
        assert robot.lease.change is LeaseChange.RELEASED
    finally:
        owner.close()
