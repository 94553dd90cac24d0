"""The robot host and operator laptop of the multi-machine tests (tests/netns.py): the
processes a test starts in them (`hopper router`, `hopper sim`, `hopper echo`, `hopper
station`), stopped however the test ends. Fixtures ``lab`` and ``procs``: tests/conftest.py."""

from __future__ import annotations

import json
import subprocess

from tests.faults import Lines
from tests.helpers import stop_process_tree
from tests.netns import Lab

ROUTER_PORT = 7446


class Procs:
    """Processes a test started, stopped (SIGINT, then SIGKILL) however it ends."""

    def __init__(self) -> None:
        self.all: list[subprocess.Popen] = []

    def add(self, proc: subprocess.Popen) -> subprocess.Popen:
        self.all.append(proc)
        return proc

    def stop(self) -> None:
        for p in reversed(self.all):
            stop_process_tree(p)


def start_router(lab: Lab, procs: Procs) -> subprocess.Popen:
    """`hopper router` in the robot namespace: on its loopback (for the robot side), on the
    direct link to the ops namespace, and on its root-side address (for a proxy)."""
    router = procs.add(
        lab.robot.hopper(
            "router",
            "--listen",
            f"tcp/127.0.0.1:{ROUTER_PORT}",
            "--listen",
            f"tcp/{lab.robot.direct}:{ROUTER_PORT}",
            "--listen",
            f"tcp/{lab.robot.addr}:{ROUTER_PORT}",
        )
    )
    line = router.stdout.readline()
    assert line.startswith("Router: listening on tcp/127.0.0.1:7446"), line + router.stderr.read()
    return router


def start_sim(lab: Lab, procs: Procs) -> subprocess.Popen:
    """`hopper sim` in the robot namespace, connected to the router on its loopback (a peer;
    it listens on its own loopback too). 50 Hz of state is plenty here and light on CI."""
    sim = procs.add(
        lab.robot.hopper("sim", "--rate", "50", "--connect", f"tcp/127.0.0.1:{ROUTER_PORT}")
    )
    assert sim.stdout.readline().startswith("Simulator:")
    return sim


def echo_states(lab: Lab, procs: Procs, endpoint: str) -> tuple[subprocess.Popen, Lines]:
    """`hopper echo --json` of the robot's state in the ops namespace, running."""
    proc = procs.add(lab.ops.hopper("echo", "hopper/salto/state", "--json", "--connect", endpoint))
    return proc, Lines(proc)


def station_url(station: subprocess.Popen) -> str:
    """The URL a starting `hopper station` prints (its stderr in the failure if none)."""
    line = next((x for x in station.stdout if x.startswith("Ground station: ")), None)
    if line is None:
        station.wait(timeout=10)
        raise AssertionError(f"station printed no URL: {station.stderr.read()}")
    return line.split(": ", 1)[1].strip()


def seq(line: str) -> int | None:
    try:
        return json.loads(line)["seq"]
    except (ValueError, KeyError, TypeError):
        return None
