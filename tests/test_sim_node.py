"""The simulator process's Zenoh face, in-process with two real sessions on loopback."""

from __future__ import annotations

import struct
import time

import pytest
import zenoh

from robot_link import (
    Ack,
    ModeCommand,
    ModeRequest,
    RobotState,
    Topics,
    VelocityCommand,
    decode,
    encode,
    open_session,
    robot_side_config,
)
from sim2d.node import NodeOptions, SimNode
from tests.fixtures import mode_ack, wait_until_matched
from tests.helpers import free_port


def _next_state(sub) -> RobotState:
    return decode(sub.recv().payload.to_bytes(), RobotState)


def test_bad_command_bytes_are_dropped_counted_and_survived(node_and_station, capfd):
    node, station = node_and_station
    topics = Topics("salto")
    states = station.declare_subscriber(topics.state, zenoh.handlers.RingChannel(4))
    _next_state(states)
    nan_frame = bytearray(encode(VelocityCommand(t_sent=time.time(), vx=0.5)))
    nan_frame[14:18] = struct.pack("<f", float("nan"))  # vx := NaN on the wire
    for junk in (b"", b"\xff\x00garbage", encode(Ack()), bytes(nan_frame)):
        station.put(topics.cmd_velocity, junk)
    deadline = time.monotonic() + 3
    while node.bad_messages < 4 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert node.bad_messages == 4
    assert "dropped bad message on hopper/salto/cmd/velocity" in capfd.readouterr().err
    # Still hopping in place, still publishing, command unchanged.
    before = _next_state(states)
    time.sleep(0.2)
    after = _next_state(states)
    assert after.seq > before.seq and after.cmd_vx == 0.0 and not after.estop


def test_mode_command_is_acknowledged_with_its_seq(node_and_station, pilot):
    node, station = node_and_station
    topics = Topics("salto")
    acks = station.declare_subscriber(topics.ack, zenoh.handlers.RingChannel(64))
    pub = station.declare_publisher(topics.cmd_mode)
    wait_until_matched(pub)
    pub.put(
        encode(
            pilot.sign(
                ModeCommand(
                    seq=77, t_sent=time.time(), mode=ModeRequest.LEAP, **pilot.credentials()
                )
            )
        )
    )
    ack = mode_ack(acks)
    assert ack.command_seq == 77 and not ack.accepted and "no foothold plan" in ack.reason


def test_foothold_plan_is_followed_and_reported_in_hop_events(node_and_station, pilot):
    from robot_link import Foothold, FootholdPlan, HopEvent

    node, station = node_and_station
    topics = Topics("salto")
    acks = station.declare_subscriber(topics.ack, zenoh.handlers.RingChannel(64))
    hops = station.declare_subscriber(topics.hop, zenoh.handlers.FifoChannel(64))
    mode_pub = station.declare_publisher(topics.cmd_mode)
    plan_pub = station.declare_publisher(topics.cmd_footholds)
    wait_until_matched(mode_pub, plan_pub)
    # no plan yet: refused with a reason
    mode_pub.put(
        encode(
            pilot.sign(
                ModeCommand(
                    seq=1, t_sent=time.time(), mode=ModeRequest.FOOTHOLDS, **pilot.credentials()
                )
            )
        )
    )
    ack = mode_ack(acks)
    assert not ack.accepted and "no foothold plan" in ack.reason
    deadline = time.monotonic() + 8
    while node.sim.hop_count < 3:  # hopping steadily after the initial drop
        assert time.monotonic() < deadline
        time.sleep(0.05)
    plan = pilot.sign(
        FootholdPlan(
            seq=1,
            t_sent=time.time(),
            footholds=(Foothold(x=0.4), Foothold(x=0.4)),
            **pilot.credentials(),
        )
    )
    plan_pub.put(encode(plan))
    # the plan and the mode travel on different keys: like an operator, ask again until the
    # robot has the plan (it answers "no foothold plan received" until then)
    for seq in range(2, 40):
        mode_pub.put(
            encode(
                pilot.sign(
                    ModeCommand(
                        seq=seq,
                        t_sent=time.time(),
                        mode=ModeRequest.FOOTHOLDS,
                        **pilot.credentials(),
                    )
                )
            )
        )
        ack = mode_ack(acks)
        if ack.accepted:
            break
        assert "no foothold plan" in ack.reason
        time.sleep(0.05)
    assert ack.accepted and ack.mode.name == "FOOTHOLDS"
    # within a few hops, touchdowns report the target and land near it (before, while no
    # command came, they reported the spot the robot held: station-keeping)
    deadline = time.monotonic() + 8
    targeted = []
    held = []
    while len(targeted) < 2 and time.monotonic() < deadline:
        sample = hops.try_recv()
        if sample is None:
            time.sleep(0.02)
            continue
        ev = decode(sample.payload.to_bytes(), HopEvent)
        if ev.has_target and ev.target_x == pytest.approx(0.4):
            targeted.append(ev)
        elif ev.has_target:
            held.append(ev)
    assert len(targeted) == 2
    assert held and all(abs(ev.target_x) < 0.1 for ev in held)  # near the start, x = 0
    assert all(abs(ev.error_x) < 0.25 for ev in targeted), targeted
    assert targeted[-1].error_x == pytest.approx(targeted[-1].foot_x - 0.4, abs=1e-5)
    # what the stance before each flight was asked and did (the hop timeline's numbers)
    for ev in targeted:
        assert 0.04 < ev.stance_time < 0.1  # the thesis' ~70 ms stance
        assert ev.vx_cmd == pytest.approx(ev.vx_lo, abs=0.3)
        assert ev.vz_cmd == pytest.approx(ev.vz_lo, abs=0.3)
        assert 0.0 <= ev.slip < 0.003  # a dry floor of friction 1


# Ideal sensors: this is the node's mode handling, held to 3 cm. On the realistic sensors
# (the default) a leap misses as Salto-1P's did: `hopper experiment leap-precision` gives a
# 2.6 cm bias and a 1.3 cm std there (thesis Fig. 4.8: 2.5 cm and 1.6 cm), 0.05 mm on ideal.
@pytest.mark.parametrize("node_and_station", [NodeOptions(sensors="ideal")], indirect=True)
def test_land_then_leap_to_a_foothold(node_and_station, pilot):
    from robot_link import Foothold, FootholdPlan, Truth

    node, station = node_and_station
    topics = Topics("salto")
    acks = station.declare_subscriber(topics.ack, zenoh.handlers.RingChannel(64))
    truths = station.declare_subscriber(topics.truth, zenoh.handlers.RingChannel(1))
    mode_pub = station.declare_publisher(topics.cmd_mode)
    plan_pub = station.declare_publisher(topics.cmd_footholds)
    wait_until_matched(mode_pub, plan_pub)
    while node.sim.hop_count < 2:
        time.sleep(0.05)
    mode_pub.put(
        encode(
            pilot.sign(
                ModeCommand(seq=1, t_sent=time.time(), mode=ModeRequest.LAND, **pilot.credentials())
            )
        )
    )
    assert mode_ack(acks).accepted
    plan_pub.put(
        encode(
            pilot.sign(
                FootholdPlan(
                    seq=1, t_sent=time.time(), footholds=(Foothold(x=0.3),), **pilot.credentials()
                )
            )
        )
    )
    time.sleep(0.1)
    if not node.sim.controller.standing:  # still coming down: a leap is refused, with why
        mode_pub.put(
            encode(
                pilot.sign(
                    ModeCommand(
                        seq=9, t_sent=time.time(), mode=ModeRequest.LEAP, **pilot.credentials()
                    )
                )
            )
        )
        ack = mode_ack(acks)
        assert not ack.accepted and "must stand first" in ack.reason
    deadline = time.monotonic() + 6
    while not node.sim.controller.standing:
        assert time.monotonic() < deadline, "did not land"
        time.sleep(0.05)
    time.sleep(1.0)
    x0 = decode(truths.recv().payload.to_bytes(), Truth).foot_x
    mode_pub.put(
        encode(
            pilot.sign(
                ModeCommand(seq=2, t_sent=time.time(), mode=ModeRequest.LEAP, **pilot.credentials())
            )
        )
    )
    ack = mode_ack(acks)
    assert ack.accepted and ack.mode.name == "LEAP", ack
    time.sleep(3.0)
    tr = decode(truths.recv().payload.to_bytes(), Truth)
    assert tr.in_stance and not tr.fallen and node.sim.controller.standing
    assert abs(tr.foot_x - 0.3) < 0.03 and abs(x0) < 0.25


def test_idle_robot_keeps_its_station():
    """No command for 120 s (simulated, as fast as the machine runs): the robot holds its
    spot within 2 cm, where a zero-velocity command drifted ~1.3 m (station-keeping)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(robot_side_config(listen=endpoint)) as robot:
        node = SimNode(robot, NodeOptions(realtime=False))
        try:
            node.run(duration=2.0)  # the drop and the first hops
            x0 = node.sim.truth().x
            held = node.sim.controller.holding
            node.run(duration=120.0)
            truth = node.sim.truth()
        finally:
            node.close()
    assert held is not None and abs(held.x - x0) < 0.05
    assert not truth.fallen
    assert abs(truth.x - x0) <= 0.02, truth.x - x0


@pytest.mark.parametrize("name", ["ours", "thesis"])
def test_hopper_sim_runs_the_estimator_the_experiments_run(name):
    """`hopper sim --estimator NAME` builds the same firmware and SHOVE as the experiments'
    (every field of the estimator: a node once left out ours' shock median and alignment)."""
    from onboard.estimator import estimator_params
    from sim2d.experiments._common import make_controller

    with open_session(robot_side_config(listen=f"tcp/127.0.0.1:{free_port()}")) as robot:
        node = SimNode(robot, NodeOptions(estimation="onboard", estimator=name))
        try:
            ctl = node.sim.controller
            ref = make_controller(estimation="onboard", estimator=name)
            assert ctl.fw == ref.fw
            assert ctl.brain.params.shove == ref.brain.params.shove == estimator_params(name).shove
            assert node.sim.params.sensors == type(node.sim.params.sensors).realistic()
        finally:
            node.close()
