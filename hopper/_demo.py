"""``hopper demo``: the simulator and the station as two child processes (with ``--robots N``,
N simulators: salto, salto2, ...).

Each child has its own Zenoh session (the simulator listens on 127.0.0.1:7447, the station
connects to it; further simulators listen on the next ports, the station connects to all and
serves a page per robot). Ctrl-C or SIGTERM stops both: they get SIGTERM, then SIGKILL after 2 s.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
import webbrowser


def _child(*argv: str, **kwargs: object) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hopper", *argv], **kwargs)


def _forward_station_output(station: subprocess.Popen, open_browser: bool) -> None:
    """Pass the station's lines through; open the page once it prints its real URL."""
    for line in station.stdout:
        sys.stdout.write(line)
        sys.stdout.flush()
        if open_browser and line.startswith("Ground station: "):
            url = line.split(": ", 1)[1].strip()
            if not _has_display() or not webbrowser.open(url):
                print(f"hopper demo: open {url} in a browser", flush=True)


def _has_display() -> bool:
    """False on a Linux machine without a screen, where a browser would fail to start."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _stop_all(children: list[subprocess.Popen], grace_s: float = 2.0) -> None:
    for c in children:
        if c.poll() is None:
            c.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.kill()
            c.wait()


def robot_endpoints(robot: str, listen: str, n: int) -> list[tuple[str, str]] | str:
    """The simulated robots of ``hopper demo --robots N``: ROBOT on ``listen``, ROBOT2 on the
    next port, ... (or why not: an endpoint without a port)."""
    if n == 1:
        return [(robot, listen)]
    head, sep, port = listen.rpartition(":")
    if not sep or not port.isdigit() or int(port) + n - 1 > 65535:
        return (
            f"--robots {n} needs --listen PROTO/HOST:PORT with room for {n} ports, not {listen!r}"
        )
    names = [robot] + [f"{robot}{k}" for k in range(2, n + 1)]
    return [(name, f"{head}:{int(port) + k}") for k, name in enumerate(names)]


def run_demo(args: argparse.Namespace) -> int:
    """Start sim + station, open the page, wait for Ctrl-C/SIGTERM or a child's exit."""
    from sim2d import SCENARIOS  # validate before starting anything

    if args.scenario not in SCENARIOS:
        known = ", ".join(sorted(SCENARIOS))
        print(
            f"hopper demo: error: unknown scenario {args.scenario!r}; known: {known}",
            file=sys.stderr,
        )
        return 2
    from hopper._run import web_port_problem

    problem = web_port_problem("127.0.0.1", args.port)
    if problem:
        print(f"hopper demo: error: {problem}", file=sys.stderr)
        return 2
    robots = robot_endpoints(args.robot, args.listen, getattr(args, "robots", 1))
    if isinstance(robots, str):
        print(f"hopper demo: error: {robots}", file=sys.stderr)
        return 2
    children = []
    for robot, endpoint in robots:
        sim_args = ["sim", "--robot", robot, "--scenario", args.scenario]
        sim_args += ["--seed", str(args.seed), "--listen", endpoint]
        sim_args += ["--controller", args.controller, "--estimation", args.estimation]
        sim_args += ["--sensors", args.sensors, "--estimator", args.estimator]
        if args.fast:
            sim_args.append("--fast")
        children.append(_child(*sim_args))
        if len(robots) > 1:
            print(f"hopper demo: robot {robot!r} listens on {endpoint}", flush=True)
    # One robot: the station serves it; several: it serves every robot it sees (a picker).
    which = ["--robot", args.robot] if len(robots) == 1 else []
    try:
        station = _child(
            "station",
            *which,
            "--port",
            str(args.port),
            "--connect",
            ",".join(endpoint for _, endpoint in robots),
            *(["--no-record"] if args.no_record else ["--record", args.record]),
            stdout=subprocess.PIPE,
            text=True,
        )
        children.append(station)
        threading.Thread(
            target=_forward_station_output, args=(station, not args.headless), daemon=True
        ).start()
        while all(c.poll() is None for c in children):
            time.sleep(0.2)
        failed = [c for c in children if c.returncode not in (None, 0)]
        if failed:
            code = failed[0].returncode
            print(f"hopper demo: error: a child exited with code {code}; stopping", file=sys.stderr)
            return 2 if code == 2 else 1
        return 0
    except KeyboardInterrupt:
        return 130
    finally:
        # Further Ctrl-C while tearing down is ignored (hopper.cli's handler interrupts
        # once), so no child is orphaned.
        _stop_all(children)
