"""Invariants 2 and 4 (docs/safety.md) against a real simulator's robot side on loopback: a
process that records every published byte while a pilot drives cannot command the robot
with what it saw (forged, replayed, re-signed), cannot release the pilot's lease or clear its
E-stop; and a flood of lease requests never starves an E-stop."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from robot_link import (
    LeaseAction,
    LeaseGrant,
    LeaseRequest,
    LeaseState,
    ModeCommand,
    ModeRequest,
    Topics,
    VelocityCommand,
    decode,
    encode,
    open_session,
    operator_side_config,
    robot_side_config,
)
from robot_link.lease_auth import sign
from robot_link.lease_link import LeaseClient
from robot_link.router import router_config
from sim2d.node import NodeOptions, SimNode
from tests.helpers import free_port

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def robot():
    """A SimNode connected to a Zenoh router on loopback, as in the lab, and the router's
    endpoint: every client connects there, so every publication passes the router and any
    process connected to it can see all of them."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    own = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_session(router_config(listen=[endpoint], config_file=None)),
        open_session(robot_side_config(listen=own, connect=endpoint)) as session,
    ):
        node = SimNode(session, NodeOptions(sensors="ideal"))
        thread = threading.Thread(target=node.run, daemon=True)
        thread.start()
        try:
            yield node, endpoint
        finally:
            node.stop()
            thread.join(timeout=5)
            node.close()


def _adversary(*args: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.adversary", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = proc.stdout.readline()
    assert first.strip() in ("SNIFFING", "FLOODING"), (first, proc.stderr.read())
    return proc


def _wait(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def test_a_process_that_sees_every_byte_cannot_drive_release_or_clear(robot, tmp_path):
    node, endpoint = robot
    topics = Topics("salto")
    capture = tmp_path / "sniffed.jsonl"
    with (
        open_session(operator_side_config(connect=endpoint)) as station,
        open_session(operator_side_config(connect=endpoint)) as attacker,
    ):
        sniffer = _adversary(
            "sniff", "--connect", endpoint, "--seconds", "3", "--out", str(capture)
        )
        pilot = LeaseClient(station, "salto", name="the pilot")
        vel = station.declare_publisher(topics.cmd_velocity)
        try:
            assert pilot.acquire() is not None and pilot.held
            # the pilot drives in place (vx 0) at 20 Hz while everything is recorded
            for i in range(40):
                vel.put(encode(pilot.sign(VelocityCommand(seq=i + 1, t_sent=time.time(), vx=0.0))))
                time.sleep(0.05)
            assert sniffer.wait(timeout=10) == 0, sniffer.stderr.read()
            seen = [json.loads(line) for line in capture.read_text().splitlines()]
            key_hex = pilot._key.hex()
            # the grant's key was never published, on any key, in any form
            assert not any(key_hex in s["hex"] or key_hex.encode().hex() in s["hex"] for s in seen)
            commands = [
                decode(bytes.fromhex(s["hex"]), VelocityCommand)
                for s in seen
                if s["key"] == topics.cmd_velocity
            ]
            assert len(commands) >= 20 and all(c.lease == pilot.token and c.auth for c in commands)
            holder = [
                decode(bytes.fromhex(s["hex"]), LeaseState)
                for s in seen
                if s["key"] == topics.lease
            ][-1]
            assert holder.holder == pilot.client_id  # the holder's id is public

            # the attack, while the pilot keeps holding the spot
            lease = node.supervisor.lease
            before = dict(lease.rejected_by_reason)
            x0 = node.sim.truth().x
            forge = attacker.declare_publisher(topics.cmd_velocity)
            newest = commands[-1]
            sent = {"replayed": 0, "bad signature": 0}
            end = time.monotonic() + 2.0
            k = 0
            while time.monotonic() < end:
                now = time.time()
                replay = dataclasses.replace(commands[k % len(commands)])
                forge.put(encode(replay))  # verbatim
                sent["replayed"] += 1
                forged = dataclasses.replace(newest, t_sent=now, vx=1.5, seq=newest.seq + k + 1)
                forge.put(encode(forged))  # the pilot's token and signature, a new content
                resigned = sign(
                    dataclasses.replace(forged, auth_seq=newest.auth_seq + k + 1),
                    b"\x5a" * 16,
                    lease=pilot.token,
                    auth_seq=newest.auth_seq + k + 1,
                )
                forge.put(encode(resigned))  # signed, with a key of its own
                sent["bad signature"] += 2
                vel.put(encode(pilot.sign(VelocityCommand(t_sent=now, vx=0.0))))
                k += 1
                time.sleep(0.05)
            time.sleep(0.3)
            drift = abs(node.sim.truth().x - x0)
            after = lease.rejected_by_reason
            # 2 s of vx 1.5 would have moved it ~3 m; held, it stays near the spot
            assert drift < 0.3, drift
            for why, n in sent.items():
                assert after[why] - before.get(why, 0) >= n * 0.9, (why, after, sent)
            # a release and a heartbeat with the holder's public id and token, unsigned
            for action in (LeaseAction.RELEASE, LeaseAction.HEARTBEAT):
                req = LeaseRequest(
                    seq=900 + action,
                    t_sent=time.time(),
                    action=action,
                    client=pilot.client_id,
                    name="the pilot",
                    lease=pilot.token,
                )
                replies = list(attacker.get(topics.cmd_lease, payload=encode(req), timeout=2.0))
                grant = decode(replies[0].ok.payload.to_bytes(), LeaseGrant)
                assert not grant.accepted and grant.key == ""
            assert lease.holder is not None and lease.holder.client == pilot.client_id
            assert pilot.held
            # anyone may stop the robot; only the pilot may clear it
            stop = attacker.declare_publisher(topics.cmd_estop)
            stop.put(encode(ModeCommand(seq=1, t_sent=time.time(), mode=ModeRequest.ESTOP)))
            _wait(lambda: node.supervisor.estop, 3, "the attacker's E-stop latches")
            epoch = node.supervisor.estop_epoch
            clear = ModeCommand(
                seq=2,
                t_sent=time.time(),
                mode=ModeRequest.CLEAR_ESTOP,
                lease=pilot.token,
                sender="the pilot",
                estop_epoch=epoch,
            )
            attacker.declare_publisher(topics.cmd_mode).put(encode(clear))
            time.sleep(0.5)
            assert node.supervisor.estop
            mode = station.declare_publisher(topics.cmd_mode)
            mode.put(encode(pilot.sign(dataclasses.replace(clear, seq=3))))
            _wait(lambda: not node.supervisor.estop, 3, "the pilot's clear unlatches")
        finally:
            pilot.close()
            if sniffer.poll() is None:
                sniffer.kill()


def test_a_lease_flood_never_starves_an_estop(robot):
    """Invariant 4: another process sends lease requests as fast as it can; E-stops from the
    station still latch at once, the E-stop lane drops nothing, and what the lease inbox
    dropped is counted."""
    node, endpoint = robot
    topics = Topics("salto")
    with open_session(operator_side_config(connect=endpoint)) as station:
        pilot = LeaseClient(station, "salto", name="the pilot")
        try:
            assert pilot.acquire() is not None
            stop = station.declare_publisher(topics.cmd_estop)
            mode = station.declare_publisher(topics.cmd_mode)
            flood = subprocess.Popen(
                [sys.executable, "-m", "benches.safety", "flood", "--connect", endpoint]
                + ["--seconds", "6"],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            assert flood.stdout.readline().strip() == "FLOODING"
            try:
                time.sleep(1.0)  # the flood is on
                latencies = []
                for i in range(10):
                    t0 = time.monotonic()
                    stop.put(encode(ModeCommand(seq=i, t_sent=time.time(), mode=ModeRequest.ESTOP)))
                    _wait(lambda: node.supervisor.estop, 2.0, f"E-stop {i} latched under the flood")
                    latencies.append(time.monotonic() - t0)
                    clear = ModeCommand(
                        t_sent=time.time(),
                        mode=ModeRequest.CLEAR_ESTOP,
                        estop_epoch=node.supervisor.estop_epoch,
                    )
                    mode.put(encode(pilot.sign(clear)))
                    _wait(
                        lambda: not node.supervisor.estop,
                        2.0,
                        f"cleared under the flood: {node.side.inbox.dropped}, "
                        f"holder {node.supervisor.lease.holder}, {pilot.lost}, "
                        f"{node.supervisor.lease.rejected_by_reason}, sim t {node.sim.t}",
                    )
                assert flood.wait(timeout=20) == 0
                sent = int(flood.stdout.read().split()[1])
            finally:
                if flood.poll() is None:
                    flood.kill()
            inbox = node.side.inbox
            assert inbox.dropped["estop"] == 0
            assert node.supervisor.estop_epoch == 10
            # the flood reached the robot: each request answered or, its inbox full, counted
            answered, dropped = node.lease.answered, inbox.dropped["lease"]
            assert sent > 1000 and answered + dropped > 1000, (sent, answered, dropped)
            assert pilot.held  # and the pilot's own heartbeats still got through
            print(
                f"E-stop under the flood: max {max(latencies) * 1e3:.1f} ms; {sent} lease "
                f"requests sent, {answered} answered, {dropped} dropped at the inbox"
            )
        finally:
            pilot.close()


def test_watchers_estop_key_carries_only_estops(robot):
    """cmd/estop is open to watchers at the router: anything but an E-stop on it is dropped
    and counted, never applied."""
    node, endpoint = robot
    topics = Topics("salto")
    with open_session(operator_side_config(connect=endpoint)) as watcher:
        pub = watcher.declare_publisher(topics.cmd_estop)
        _wait(lambda: pub.matching_status.matching, 3, "the robot subscribes to cmd/estop")
        bad = node.bad_messages
        for req in (ModeRequest.HOP, ModeRequest.CLEAR_ESTOP, ModeRequest.STAND):
            pub.put(encode(ModeCommand(t_sent=time.time(), mode=req)))
        _wait(lambda: node.bad_messages >= bad + 3, 3, "the three are counted")
        assert not node.supervisor.estop and node.supervisor.mode.name == "HOP"
        pub.put(encode(ModeCommand(t_sent=time.time(), mode=ModeRequest.ESTOP)))
        _wait(lambda: node.supervisor.estop, 3, "an E-stop on cmd/estop latches")
