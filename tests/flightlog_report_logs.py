"""Flight logs for the report tests: real recordings of a real simulated flight.

``record_sim_flight(path)`` runs the simulator node (``sim2d.node.SimNode``, real time) on one
Zenoh session and, on another over loopback, an operator with the flight recorder
(``flightlog.record.Recorder``, what ``hopper record`` runs); the operator drives the robot
(velocity commands, a foothold plan and foothold mode, an E-stop, clear, hop again) and the
recorder writes everything of ``hopper/salto/**`` and the robot's info to ``path``.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from flightlog.record import Recorder
from robot_link import (
    Foothold,
    FootholdPlan,
    ModeCommand,
    ModeRequest,
    Topics,
    VelocityCommand,
    encode,
    open_session,
    operator_side_config,
    robot_side_config,
)
from robot_link.lease_link import LeaseClient
from tests.helpers import free_port


def record_sim_flight(path: Path, *, scenario: str = "flat", estimator: str = "ours") -> None:
    """Fly the simulator for about 9 s, recording to ``path``; ``estimator``: the onboard
    estimator's preset (its SHOVE gains are the run's parameters)."""
    from sim2d.node import NodeOptions, SimNode

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    topics = Topics("salto")
    with (
        open_session(robot_side_config(listen=endpoint)) as robot,
        open_session(operator_side_config(connect=endpoint)) as station,
    ):
        node = SimNode(robot, NodeOptions(scenario=scenario, estimator=estimator))
        recorder = Recorder(station, path, robot="salto", name="tests")
        vel = station.declare_publisher(topics.cmd_velocity)
        mode = station.declare_publisher(topics.cmd_mode)
        plan = station.declare_publisher(topics.cmd_footholds)
        deadline = time.monotonic() + 3
        while not all(p.matching_status.matching for p in (vel, mode, plan)):
            assert time.monotonic() < deadline, "the node never subscribed"
            time.sleep(0.01)
        deadline = time.monotonic() + 5
        while not recorder.status().info:  # the info is asked for until it answers
            assert time.monotonic() < deadline, "the recorder never got the info"
            time.sleep(0.02)
        thread = threading.Thread(target=node.run, daemon=True)
        thread.start()
        lease = LeaseClient(station, "salto", name="tests")  # commands need the pilot lease
        assert lease.acquire() is not None and lease.held, "no pilot lease"
        seq = {"v": 0, "m": 0}

        def send_mode(request: ModeRequest) -> None:
            seq["m"] += 1
            epoch = node.supervisor.estop_epoch  # a clear names the latch it clears
            cmd = ModeCommand(seq=seq["m"], t_sent=time.time(), mode=request, estop_epoch=epoch)
            mode.put(encode(lease.sign(cmd)))

        try:
            end = time.monotonic() + 2.5  # drive forward at 0.4 m/s, 20 Hz commands
            while time.monotonic() < end:
                seq["v"] += 1
                vel.put(
                    encode(lease.sign(VelocityCommand(seq=seq["v"], t_sent=time.time(), vx=0.4)))
                )
                time.sleep(0.05)
            x = node.sim.truth().x
            footholds = tuple(Foothold(x=x + 0.25 * (i + 1)) for i in range(4))
            plan.put(
                encode(lease.sign(FootholdPlan(seq=1, t_sent=time.time(), footholds=footholds)))
            )
            time.sleep(0.1)
            send_mode(ModeRequest.FOOTHOLDS)
            time.sleep(3.0)
            send_mode(ModeRequest.ESTOP)
            time.sleep(1.2)
            send_mode(ModeRequest.CLEAR_ESTOP)
            time.sleep(0.1)
            send_mode(ModeRequest.HOP)
            time.sleep(1.5)
        finally:
            lease.close()
            node.stop()
            thread.join(timeout=5)
            time.sleep(0.2)  # the last samples reach the recorder
            recorder.close()
            node.close()
