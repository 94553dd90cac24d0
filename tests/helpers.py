"""Test helpers: free loopback ports, `hopper` subprocesses (``start_station``), process-tree
checks, and the small stand-ins and terrain data unit tests share. Fixtures, and what starts
simulators, stations and browsers for them: tests/fixtures.py."""

from __future__ import annotations

import collections
import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def hopper(*args: str, timeout: float = 60.0, nice: int = 0) -> subprocess.CompletedProcess:
    """Run the `hopper` command to completion (as the console script would); ``nice``: at
    that scheduling niceness (coreutils' ``nice``), for batch computations."""
    prefix = ["nice", "-n", str(nice)] if nice else []
    return subprocess.run(
        [*prefix, sys.executable, "-m", "hopper", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def child_pids(pid: int) -> list[int]:
    """Direct children of ``pid`` (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except FileNotFoundError:
        return []


def pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@dataclass
class Demo:
    """A running `hopper demo --headless` on its own ports."""

    proc: subprocess.Popen
    endpoint: str
    url: str

    def hopper(self, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
        return hopper(*args, "--connect", self.endpoint, timeout=timeout)


def start_demo(extra: tuple[str, ...] = ()) -> Demo:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper",
            "demo",
            "--headless",
            "--port",
            str(port),
            "--listen",
            endpoint,
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    url = None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("Ground station: "):
            url = line.split(": ", 1)[1].strip()
            break
    if url is None:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"demo printed no URL; stderr:\n{err}")
    return Demo(proc, endpoint, url)


def stop_process_tree(proc: subprocess.Popen) -> None:
    kids = child_pids(proc.pid)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    for k in kids:
        if pid_alive(k):
            os.kill(k, signal.SIGKILL)


def start_station(
    *args: str, stderr: int | Path | None = None, printed: list[str] | None = None
) -> tuple[subprocess.Popen, str]:
    """`hopper station --port <a free port> *args` from this checkout, read up to the URL it
    prints: the process and that URL. ``stderr`` as subprocess.Popen's (``subprocess.PIPE``:
    read into the failure), or a file the station's stderr is written to; ``printed``, if
    given, collects what the station printed up to its URL line (included). A station that
    prints no URL is stopped, and an AssertionError says so (with its stderr if kept)."""
    cmd = [sys.executable, "-m", "hopper", "station", "--port", str(free_port()), *args]
    if isinstance(stderr, Path):
        with open(stderr, "w") as err_file:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err_file, text=True)
    else:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=stderr, text=True)
    lines = [] if printed is None else printed
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("Ground station: "):
            return proc, line.split(": ", 1)[1].strip()
    stop_process_tree(proc)
    if isinstance(stderr, Path):
        err = stderr.read_text()
    else:
        err = proc.stderr.read() if proc.stderr is not None else "(not kept)"
    raise AssertionError(f"station printed no URL; stderr:\n{err}")


class RecordingLine:
    """Stands in for ``hopper xbee``'s serial link in unit tests of the adapter's logic: what
    the adapter writes is decoded and kept, what it reads is queued in ``inbox`` (the real
    link on a pty: tests/test_xbee_link.py)."""

    connected = True
    problem = ""

    def __init__(self) -> None:
        self.inbox: collections.deque[bytes] = collections.deque()
        self.written: list[dict] = []

    def write(self, payload: bytes) -> bool:
        from robot_link.radio import decode_radio

        self.written.append(decode_radio(payload)[1] | {"type": payload[1]})
        return True


def listening_ports(pid: int) -> set[int]:
    """The TCP ports that process ``pid`` listens on (Linux /proc: its socket inodes matched
    against /proc/net/tcp and tcp6)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(table) as f:
                rows = f.read().splitlines()[1:]
        except FileNotFoundError:
            continue
        for row in rows:
            fields = row.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


class LocalLease:
    """The lease view the driver reads (groundstation._lease.LeaseView), granted at once as
    the robot side would: the first asking browser holds it, ``take`` moves it, ``release``
    frees it; each grant a new token."""

    def __init__(self) -> None:
        self.holder: int | None = None
        self.token = 0
        self._listeners = []

    def is_pilot(self, client_id):
        return client_id is not None and client_id == self.holder

    def credentials(self, client_id):
        token = self.token if self.is_pilot(client_id) else 0
        return {"lease": token, "sender": f"browser {client_id}"}

    def on_change(self, listener):
        self._listeners.append(listener)

    def _set(self, new):
        old, self.holder = self.holder, new
        self.token += 1
        for listener in self._listeners:
            listener(old, new)

    def acquire_if_free(self, client_id):
        if self.holder is None:
            self._set(client_id)
        return self.holder == client_id

    def take(self, client_id):
        old = self.holder
        if old != client_id:
            self._set(client_id)
        return old

    def release(self, client_id):
        if self.holder == client_id:
            self._set(None)
            return True
        return False


# Terrain of the foothold tests: the step scenario, and rays from the station's first view.
STEP = [
    {"kind": "ground", "z": 0.0},
    {"kind": "box", "x_min": 0.6, "x_max": 3.0, "z_top": 0.43, "z_top_at_x_max": 0.43},
]
CAMERA = (0.5, -3.5, 1.0)  # the station's initial side view


def ray_to(point, origin=CAMERA):
    return origin, tuple(p - o for p, o in zip(point, origin, strict=True))


JOBS = "1"
"""Seed sweeps run in this test's own process tree, one at a time: the suite already runs on
two pytest-xdist workers, and a sweep over two more processes starved the browser tests'
pages on the 2-core CI machine (a click waited 30 s)."""


EXPERIMENT_NICENESS = 10
"""Seed sweeps are batch computations, judged on the simulator's truth and not on the clock:
they run at a lower priority, so that the tests that are judged on the clock beside them (a
page's pad, a robot side's 200 Hz, a link's timeouts) get the cores first and the sweeps take
the rest."""


def experiment_json(*args: str) -> dict:
    result = hopper("experiment", *args, "--json", timeout=900, nice=EXPERIMENT_NICENESS)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def per_seed(walks: dict, seed: int) -> dict:
    """The result of one seed of a ``--seeds`` experiment's JSON."""
    (walk,) = [w for w in walks["per_seed"] if w["seed"] == seed]
    return walk
