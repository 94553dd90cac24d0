"""One robot, two stations and a `hopper pub`, all real processes, the pages in headless
Chromium: the robot side's pilot lease decides who commands, across stations and tools
(docs/architecture.md, "Safety rules")."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from robot_link import LeaseState, Topics, VelocityCommand, decode, encode, open_session
from robot_link import zenoh_config as _zenoh_config
from tests.fixtures import open_page
from tests.helpers import free_port, start_station, stop_process_tree

HOPPER = [sys.executable, "-m", "hopper"]


@dataclass
class Rig:
    sim_endpoint: str
    urls: list[str]
    ports: list[int]


@pytest.fixture
def rig() -> Iterator[Rig]:
    sim_ep = f"tcp/127.0.0.1:{free_port()}"
    procs = [subprocess.Popen([*HOPPER, "sim", "--listen", sim_ep])]
    try:
        urls = []
        for _ in range(2):
            proc, url = start_station("--robot", "salto", "--connect", sim_ep, "--no-record")
            procs.append(proc)
            urls.append(url)
        yield Rig(sim_ep, urls, [int(u.rsplit(":", 1)[1]) for u in urls])
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


def test_two_stations_and_pub_share_the_robots_lease(rig, browser):
    seen: list[LeaseState] = []
    with open_session(_zenoh_config(connect=[rig.sim_endpoint])) as session:
        sub = session.declare_subscriber(
            Topics("salto").lease, lambda s: seen.append(decode(s.payload.to_bytes()))
        )
        rogue = session.declare_publisher(Topics("salto").cmd_velocity)
        a = open_page(browser, rig.urls[0], pad=False)
        a.get_by_text("You are the pilot").wait_for(timeout=20_000)
        b = open_page(browser, rig.urls[1], pad=False)
        name_a = f"station@\\S+:{rig.ports[0]} browser \\d+"
        name_b = f"station@\\S+:{rig.ports[1]} browser \\d+"
        # the other station's page watches, and says who pilots since when
        b.get_by_text(
            re.compile(rf"View only: the pilot is {name_a} since \d\d:\d\d")
        ).first.wait_for(timeout=20_000)
        assert b.get_by_role("button", name="Stand", exact=True).is_disabled()

        def pilots() -> int:
            return sum(p.get_by_text("You are the pilot").count() for p in (a, b))

        assert pilots() == 1
        # a command without the lease: dropped by the robot, counted and named on both pages
        for _ in range(3):
            rogue.put(encode(VelocityCommand(t_sent=time.time(), vx=1.0, sender="rogue script")))
        for page in (a, b):
            page.get_by_text(
                re.compile(r"Rejected commands: \d+ \(not the pilot; last from rogue script\)")
            ).wait_for(timeout=20_000)
        # take control from the other station: its page is told by whom
        b.get_by_role("button", name="Take control").click()
        b.get_by_text("You are the pilot").wait_for(timeout=20_000)
        a.get_by_text(re.compile(rf"Control taken by {name_b}")).first.wait_for(timeout=20_000)
        a.get_by_text("View only").first.wait_for(timeout=20_000)
        assert pilots() == 1
        # E-stop from the watcher latches; clearing it is the pilot's
        a.get_by_role("button", name="E-STOP", exact=True).click()
        for page in (a, b):
            page.get_by_text("E-stop: LATCHED").wait_for(timeout=20_000)
        assert a.get_by_role("button", name="Clear E-stop").is_disabled()
        b.get_by_role("button", name="Clear E-stop").click()
        for page in (a, b):
            page.get_by_text("E-stop: off").wait_for(timeout=20_000)
        # hopper pub takes control, then loses it to the first station: exit 4
        pub = subprocess.Popen(
            [*HOPPER, "pub", "hopper/salto/cmd/velocity", '{"vx": 0.3}', "--rate", "20"]
            + ["--duration", "60", "--take", "--connect", rig.sim_endpoint],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            b.get_by_text(re.compile(rf"Control taken by pub@\S+ pid {pub.pid}")).first.wait_for(
                timeout=20_000
            )
            for page in (a, b):
                page.get_by_text(
                    re.compile(rf"View only: the pilot is pub@\S+ pid {pub.pid}")
                ).first.wait_for(timeout=20_000)
            assert pilots() == 0
            # still told who took it (the notice stays) until it pilots again
            assert a.get_by_text(re.compile(rf"Control taken by {name_b}")).count() == 1
            a.get_by_role("button", name="Take control").click()
            a.get_by_text("You are the pilot").wait_for(timeout=20_000)
            a.get_by_text(re.compile(rf"Control taken by {name_b}")).wait_for(
                state="hidden", timeout=20_000
            )
            _, err = pub.communicate(timeout=20)
            assert pub.returncode == 4, err
            assert re.search(rf"hopper pub: error: control taken by {name_a}", err), err
        finally:
            if pub.poll() is None:
                pub.kill()
        assert pilots() == 1
        # the pilot's page closes: its station releases the lease, for everyone to see
        a.context.close()
        b.get_by_text(re.compile(rf"Pilot: nobody \({name_a} released it\)")).first.wait_for(
            timeout=20_000
        )
        sub.undeclare()
    # one holder at a time, as the robot told everyone: A, B, pub, A, then nobody
    holders = [st.holder_name for st in seen]
    changes = [h for i, h in enumerate(holders) if i == 0 or h != holders[i - 1]]
    if changes and changes[0] == "":
        changes.pop(0)  # before the first page connected
    expected = [name_a, name_b, rf"pub@\S+ pid {pub.pid}", name_a, ""]
    assert len(changes) == len(expected), changes
    assert all(re.fullmatch(e, h) for e, h in zip(expected, changes, strict=True)), changes
