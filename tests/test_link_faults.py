"""A station on an operator laptop, its link to the robot host's router through the fault
proxy (tests/faults.py), its page in a real headless Chromium: what the operator sees and what
the robot does when that link is slow, stalls or is cut.

Layout (tests/netns.py): `hopper router` and `hopper sim` in the robot namespace; `hopper
station` in the ops namespace, a Zenoh client of the router through the proxy in the root
namespace; a `hopper echo` of everything the robot side publishes, in the robot namespace on
the simulator's own listener (what the robot really did, whatever the station's link).
Numbers are printed (`pytest -s`); bounds are loose (CI is loaded).
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Iterator

import pytest

from groundstation._link import QUALITY_WINDOW_S
from tests.faults import FaultProxy, Lines
from tests.fixtures import open_page
from tests.lab import ROUTER_PORT, Procs, start_router, start_sim, station_url
from tests.netns import Lab

pytestmark = pytest.mark.browser


class RobotSide:
    """What the robot side publishes, as JSON lines with their arrival times: RobotStates
    (they have ``estop``) and LeaseStates (they have ``holder``)."""

    def __init__(self, lab: Lab, procs: Procs) -> None:
        self.proc = procs.add(
            lab.robot.hopper(
                "echo", "hopper/salto/**", "--json", "--connect", "tcp/127.0.0.1:7447"
            )  # the simulator's own loopback listener: a peer of the simulator itself
        )
        self.lines = Lines(self.proc)

    def _messages(self, field: str, since: float) -> list[tuple[float, dict]]:
        out = []
        for t, line in self.lines.items:
            if t <= since:
                continue
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if isinstance(msg, dict) and field in msg:
                out.append((t, msg))
        return out

    def states(self, since: float = 0.0) -> list[tuple[float, dict]]:
        return self._messages("estop", since)

    def leases(self, since: float = 0.0) -> list[tuple[float, dict]]:
        return self._messages("holder", since)

    def wait(
        self, kind: str, match: Callable[[dict], bool], timeout: float, since: float = 0.0
    ) -> tuple[float, dict] | None:
        """The first state or lease (``kind``) after SINCE that MATCHes, waiting up to
        TIMEOUT s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, msg in getattr(self, kind)(since):
                if match(msg):
                    return t, msg
            time.sleep(0.05)
        return None


@pytest.fixture
def rig(lab, procs) -> Iterator[tuple[Lab, Procs, FaultProxy, RobotSide, str]]:
    """Router, simulator and the robot-side echo in the robot namespace; the proxy (no fault
    yet) and a station in the ops namespace connected through it; the station's URL."""
    start_router(lab, procs)
    start_sim(lab, procs)
    robot = RobotSide(lab, procs)
    assert robot.wait("states", lambda s: True, timeout=30), robot.proc.stderr
    with FaultProxy((lab.ops.gateway, 0), (lab.robot.addr, ROUTER_PORT)) as proxy:
        station = procs.add(
            lab.ops.hopper(
                "station",
                "--host",
                lab.ops.addr,
                "--robot",
                "salto",
                "--no-record",
                "--connect",
                f"tcp/{lab.ops.gateway}:{proxy.port}",
            )
        )
        yield lab, procs, proxy, robot, station_url(station)


def hud(page) -> str:
    """The Status folder's text (the HUD: link, robot, lease lines)."""
    return page.get_by_text(re.compile(r"^Link: ")).first.inner_text()


def hud_number(page, pattern: str, timeout: float, accept: Callable[[float], bool]) -> float:
    """Poll the HUD until PATTERN's first group is a number ACCEPT likes; that number."""
    deadline = time.monotonic() + timeout
    seen = None
    while time.monotonic() < deadline:
        m = re.search(pattern, hud(page))
        if m:
            seen = float(m.group(1))
            if accept(seen):
                return seen
        time.sleep(0.2)
    raise AssertionError(f"HUD: {pattern!r} last {seen}, not accepted in {timeout} s:\n{hud(page)}")


def drive_switch_on(page) -> None:
    """The on-screen Drive switch on: the pilot's station sends its slider's vx (0) at 20 Hz."""
    drive = page.get_by_label("Drive", exact=True)
    drive.check()
    page.get_by_text("Commanding (screen)").wait_for(timeout=10_000)


def test_an_estop_lost_on_a_cut_jittery_link_is_resent_until_the_robot_latches(rig, browser):
    """Through 50 ms + U(0, 200) ms of jitter, with the link cut when the operator presses
    E-STOP: the first E-stop cannot arrive; the page says it waits for the robot (never
    "LATCHED" before the robot says so), and the station re-sends until, after the link is
    restored, one arrives and the robot's state says latched."""
    _, _, proxy, robot, url = rig
    proxy.set_delay(latency_ms=50, jitter_ms=200)
    page = open_page(browser, url, pad=False)
    proxy.cut()
    time.sleep(2.0)  # beyond the 1 s transport lease: the station's session is down
    pressed = time.monotonic()
    page.get_by_role("button", name="E-STOP", exact=True).click()
    page.get_by_text("sent, waiting for the robot...").wait_for(timeout=5_000)
    time.sleep(1.5)
    text = hud(page)
    assert "LATCHED" not in text, text
    assert not any(s["estop"] for _, s in robot.states(pressed)), "robot latched while cut"
    sends = int(re.search(r"waiting for the robot\.\.\. \((\d+)x\)", text).group(1))
    assert sends >= 3, text  # re-sent every 0.2 s meanwhile
    proxy.restore()
    restored = time.monotonic()
    page.get_by_text("E-stop: LATCHED").wait_for(timeout=30_000)
    shown = time.monotonic()
    latched = robot.wait("states", lambda s: s["estop"], timeout=5, since=pressed)
    assert latched is not None, "the page says LATCHED but the robot never did"
    t_latched = latched[0]
    assert t_latched > restored  # it was a re-sent E-stop that arrived
    assert "waiting for the robot" not in hud(page)
    print(
        f"E-stop pressed while cut, sent {sends}x in 1.5 s; restored: robot latched after "
        f"{t_latched - restored:.2f} s, page showed LATCHED after {shown - restored:.2f} s"
    )


def test_a_station_cut_from_the_router_loses_the_lease_and_the_robot_keeps_its_station(
    rig,
    browser,
):
    """The pilot's station drives at 0.5 m/s (W held); its link to the router is cut. The robot side
    lets the silent pilot's lease lapse (no heartbeat for the 1 s lease) and, with no fresh
    command, hops in place over the spot it was on."""
    _, _, proxy, robot, url = rig
    page = open_page(browser, url)
    page.get_by_text("You are the pilot").wait_for(timeout=30_000)
    page.evaluate("window.__setPad(null, [])")  # no pad: the keyboard drives
    page.keyboard.down("w")  # half the max vx: 0.5 m/s
    assert robot.wait("states", lambda s: abs(s["cmd_vx"] - 0.5) < 1e-3, timeout=15)
    held = robot.wait("leases", lambda m: m["holder"] != "", timeout=5)
    assert held is not None and "browser" in held[1]["holder_name"]
    cut = time.monotonic()
    proxy.cut()
    lapsed = robot.wait("leases", lambda m: m["holder"] == "", timeout=10, since=cut)
    assert lapsed is not None, "the cut station still holds the lease"
    t_lapsed, lease = lapsed
    assert lease["change"] == "lapsed" and lease["previous_name"] == held[1]["holder_name"]
    stopped = robot.wait("states", lambda s: s["cmd_vx"] == 0.0, timeout=5, since=cut)
    assert stopped is not None
    print(
        f"cut: the robot stopped the command after {stopped[0] - cut:.2f} s, the lease lapsed "
        f"after {t_lapsed - cut:.2f} s (lease 1 s, heartbeats every 0.25 s)"
    )
    # the lease's 1 s, a 0.5 s LeaseState period and a loaded machine: not 10 s
    assert t_lapsed - cut < 4.0
    settled = t_lapsed + 1.0
    time.sleep(max(0.0, settled + 3.0 - time.monotonic()))
    after = [s for t, s in robot.states(settled) if t < settled + 3.0]
    assert len(after) > 50
    assert all(s["mode"] == "hop" and s["cmd_vx"] == 0.0 for s in after)
    xs = [s["x"] for s in after]
    print(f"hopping in place: x within {max(xs) - min(xs):.3f} m over 3 s")
    assert max(xs) - min(xs) < 0.25  # it keeps its station, no 0.5 m/s drift (1.5 m)


def test_the_hud_shows_what_the_proxy_adds_to_the_round_trip_and_the_staleness(rig, browser):
    """The pilot holds the Drive switch (commands at 20 Hz, each echoed in the robot's
    state). The HUD's command round trip grows by the 2 x 100 ms the proxy adds (one way
    each), and a stall shows as the state's age and then as the longest gap."""
    _, _, proxy, _, url = rig
    page = open_page(browser, url, pad=False, width=1280, height=800)
    page.get_by_text("You are the pilot").wait_for(timeout=30_000)
    drive_switch_on(page)
    p50 = r"Round trip: p50 (\d+) ms"
    hud_number(page, r"\((\d+) commands in 10 s\)", 20, lambda n: n >= 40)
    base = hud_number(page, p50, 5, lambda ms: True)
    proxy.set_delay(latency_ms=100)
    time.sleep(QUALITY_WINDOW_S + 1.0)  # the whole window is through the slow link now
    slow = hud_number(page, p50, 5, lambda ms: True)
    p99 = hud_number(page, r"p99 (\d+) ms", 5, lambda ms: True)
    print(
        f"round trip p50 {base:.0f} ms direct, {slow:.0f} ms (p99 {p99:.0f}) with 100 ms each way"
    )
    assert base + 150 <= slow <= base + 200 + 400
    # Staleness: while the proxy holds every byte the HUD's state age grows (the station's
    # session ends after the 1 s transport lease and comes back after the resume), and the
    # longest gap of the last 10 s keeps it afterwards.
    age = r"State age: (\d+) ms"
    hud_number(page, age, 10, lambda ms: ms < 500)
    proxy.stall()
    stale = hud_number(page, age, 10, lambda ms: ms >= 800)
    proxy.resume()
    hud_number(page, age, 30, lambda ms: ms < 500)  # fresh again
    gap = hud_number(page, r"longest gap (\d+) ms", 5, lambda ms: True)
    print(f"stalled: state age {stale:.0f} ms seen; afterwards longest gap {gap:.0f} ms")
    assert gap >= stale
