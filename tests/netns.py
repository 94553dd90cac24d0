"""Network namespaces for multi-machine tests: a "robot host" and an "operator laptop".

``ip netns`` and veth pairs need root (CI runs as root). Each lab gets its own names and a
10.X.0.0/16 block not routed on this machine, and is removed afterwards. Nothing listens
beyond these namespaces' own addresses (and their loopbacks).

Layout of one :class:`Lab` (X picked per lab)::

    root namespace (the test, e.g. tests/faults.py's FaultProxy, a browser)
      10.X.1.1 ── veth ── 10.X.1.2  robot namespace  (+ its own 127.0.0.1)
      10.X.2.1 ── veth ── 10.X.2.2  ops namespace    (+ its own 127.0.0.1)
                          10.X.3.1 (robot) ── veth ── 10.X.3.2 (ops): the direct link

There is no forwarding in the root namespace, so from the ops namespace the robot host is
reachable only over the direct link (10.X.3.1) or through something the test runs in the
root namespace (a proxy on 10.X.2.1 relaying to 10.X.1.2).

API::

    reason = netns_unavailable()      # None, or why a test should skip
    with make_lab() as lab:           # or lab = make_lab(); ...; lab.close()
        lab.robot.name, lab.robot.addr       # "hl1234r", "10.X.1.2" (seen from root)
        lab.robot.direct, lab.ops.direct     # "10.X.3.1", "10.X.3.2"
        lab.ops.addr, lab.ops.gateway        # "10.X.2.2", "10.X.2.1" (root's side)
        proc = lab.robot.hopper("router", "--listen", f"tcp/{lab.robot.direct}:7446")
        lab.ops.run(["python", "-c", "..."])  # any command inside, to completion
        lab.ops.popen([...])                  # any command inside, running
"""

from __future__ import annotations

import contextlib
import itertools
import os
import random
import shutil
import subprocess
import sys
from dataclasses import dataclass, field

_counter = itertools.count()


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def netns_unavailable() -> str | None:
    """Why network-namespace tests cannot run here (None when they can)."""
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    name = f"hcheck{os.getpid() % 100000}"
    try:
        _ip("netns", "add", name)
    except subprocess.CalledProcessError as exc:
        return f"`ip netns add` fails here: {exc.stderr.strip()}"
    with contextlib.suppress(subprocess.CalledProcessError):
        _ip("netns", "delete", name)
    return None


@dataclass
class Namespace:
    """One namespace of a lab: its name and addresses, and ways to run things inside."""

    name: str
    addr: str
    gateway: str
    direct: str
    env: dict[str, str] = field(default_factory=lambda: dict(os.environ), repr=False)

    def _wrap(self, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.name, *argv]

    def popen(self, argv: list[str], **kwargs: object) -> subprocess.Popen:
        """Start ARGV inside (stdout/stderr piped as text unless given)."""
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("text", True)
        kwargs.setdefault("env", self.env)
        return subprocess.Popen(self._wrap(argv), **kwargs)  # type: ignore[call-overload]

    def run(self, argv: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
        """Run ARGV inside to completion, output captured as text."""
        return subprocess.run(
            self._wrap(argv), capture_output=True, text=True, timeout=timeout, env=self.env
        )

    def hopper(self, *args: str, **kwargs: object) -> subprocess.Popen:
        """Start ``hopper ARGS`` inside (as ``python -m hopper``), running."""
        return self.popen([sys.executable, "-m", "hopper", *args], **kwargs)


@dataclass
class Lab:
    """Two namespaces wired as in the module docstring; :meth:`close` removes them."""

    robot: Namespace
    ops: Namespace
    links: list[str]

    def close(self) -> None:
        for ns in (self.robot, self.ops):
            with contextlib.suppress(subprocess.CalledProcessError):
                _ip("netns", "delete", ns.name)
        for link in self.links:  # the root ends; deleting a namespace removes its ends
            with contextlib.suppress(subprocess.CalledProcessError):
                _ip("link", "delete", link)

    def __enter__(self) -> Lab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _free_block() -> int:
    """A second octet X such that 10.X.0.0/16 is not on any route of this machine."""
    routes = subprocess.run(["ip", "-4", "route"], capture_output=True, text=True).stdout
    routes += subprocess.run(["ip", "-4", "addr"], capture_output=True, text=True).stdout
    for x in random.sample(range(100, 250), 150):
        if f"10.{x}." not in routes:
            return x
    raise RuntimeError("no free 10.X.0.0/16 block for a test lab")


def make_lab() -> Lab:
    """Create the two namespaces and three veth pairs (see the module docstring)."""
    tag = f"{os.getpid() % 10000}{next(_counter)}"
    x = _free_block()
    robot, ops = f"hl{tag}r", f"hl{tag}o"
    links = [f"hl{tag}a", f"hl{tag}b"]
    lab = Lab(
        Namespace(robot, f"10.{x}.1.2", f"10.{x}.1.1", f"10.{x}.3.1"),
        Namespace(ops, f"10.{x}.2.2", f"10.{x}.2.1", f"10.{x}.3.2"),
        links,
    )
    try:
        for ns in (robot, ops):
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        for root_end, ns, inner in ((links[0], lab.robot, "eth0"), (links[1], lab.ops, "eth0")):
            _ip("link", "add", root_end, "type", "veth", "peer", "name", inner, "netns", ns.name)
            _ip("addr", "add", f"{ns.gateway}/24", "dev", root_end)
            _ip("link", "set", root_end, "up")
            _ip("-n", ns.name, "addr", "add", f"{ns.addr}/24", "dev", inner)
            _ip("-n", ns.name, "link", "set", inner, "up")
        _ip("-n", robot, "link", "add", "direct", "type", "veth", "peer", "name", "direct",
            "netns", ops)  # fmt: skip
        _ip("-n", robot, "addr", "add", f"{lab.robot.direct}/24", "dev", "direct")
        _ip("-n", ops, "addr", "add", f"{lab.ops.direct}/24", "dev", "direct")
        _ip("-n", robot, "link", "set", "direct", "up")
        _ip("-n", ops, "link", "set", "direct", "up")
    except BaseException:
        lab.close()
        raise
    return lab
