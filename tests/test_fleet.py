"""Many robots: `hopper demo --robots 2` (two `hopper sim`, one `hopper station` serving a
page per robot), driven in headless Chromium through each robot's page, judged on both
simulators' Truth."""

from __future__ import annotations

import re
import threading
import time

import pytest

from hopper._demo import robot_endpoints
from robot_link import LeaseState, Topics, Truth, decode, open_session, zenoh_config
from tests.fixtures import DEADMAN, open_page
from tests.helpers import start_demo, stop_process_tree


def test_demo_robot_endpoints():
    assert robot_endpoints("salto", "tcp/127.0.0.1:7447", 1) == [("salto", "tcp/127.0.0.1:7447")]
    assert robot_endpoints("salto", "tcp/127.0.0.1:7447", 3) == [
        ("salto", "tcp/127.0.0.1:7447"),
        ("salto2", "tcp/127.0.0.1:7448"),
        ("salto3", "tcp/127.0.0.1:7449"),
    ]
    assert "needs --listen" in robot_endpoints("salto", "tcp/127.0.0.1:65535", 2)


class Watch:
    """Both robots' Truth and LeaseState, as their robot sides publish them."""

    def __init__(self, session, robots: list[str]) -> None:
        self.truth: dict[str, Truth] = {}
        self.lease: dict[str, LeaseState] = {}
        self._lock = threading.Lock()
        self._subs = []
        for r in robots:
            t = Topics(r)
            self._subs.append(
                session.declare_subscriber(t.truth, lambda s, r=r: self._put(self.truth, r, s))
            )
            self._subs.append(
                session.declare_subscriber(t.lease, lambda s, r=r: self._put(self.lease, r, s))
            )

    def _put(self, into: dict, robot: str, sample) -> None:
        msg = decode(sample.payload.to_bytes())
        with self._lock:
            into[robot] = msg

    def x(self, robot: str) -> float:
        return self.truth[robot].x

    def wait(self, cond, timeout: float = 15.0) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline
            time.sleep(0.02)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


@pytest.fixture
def demo2():
    d = start_demo(("--robots", "2", "--no-record"))
    try:
        yield d
    finally:
        stop_process_tree(d.proc)


def _drive(page, watch: Watch, robot: str, other: str, seconds: float = 2.0) -> None:
    """Full stick forward for SECONDS on PAGE: ROBOT moves, OTHER holds its spot."""
    watch.wait(lambda: robot in watch.truth and other in watch.truth)
    x0, other0 = watch.x(robot), watch.x(other)
    page.evaluate(f"window.__setPad([0, -1, 0, 0], [{DEADMAN}])")
    page.get_by_text("deadman HELD").wait_for(timeout=15_000)
    time.sleep(seconds)
    # a loaded page may start commanding late: hold the stick until ROBOT has gone 0.6 m
    # (or 10 s more), then let go
    end = time.monotonic() + 10.0
    while watch.x(robot) - x0 <= 0.6 and time.monotonic() < end:
        time.sleep(0.1)
    page.evaluate("window.__setPad(null, [])")
    assert watch.x(robot) - x0 > 0.6, f"{robot} moved {watch.x(robot) - x0:.2f} m"
    assert abs(watch.x(other) - other0) < 0.15, f"{other} moved {watch.x(other) - other0:.2f} m"


def test_demo_of_two_robots_has_a_picker_and_drives_each_on_its_own(demo2, browser):
    host, port = demo2.endpoint.rsplit(":", 1)
    cfg = zenoh_config(connect=[demo2.endpoint, f"{host}:{int(port) + 1}"])
    with open_session(cfg) as session:
        watch = Watch(session, ["salto", "salto2"])
        try:
            page = open_page(browser, demo2.url)
            page.get_by_text("You are the pilot").wait_for(timeout=20_000)
            picker = page.get_by_role("combobox", name="Robot")
            assert picker.input_value() == "salto"
            picker.click()
            assert page.get_by_role("option").all_inner_texts() == ["salto", "salto2"]
            page.get_by_role("option", name="salto", exact=True).click()  # (Esc: the E-stop)
            _drive(page, watch, "salto", "salto2")
            # each robot has its own lease: this page pilots salto, nobody pilots salto2
            watch.wait(lambda: watch.lease["salto"].holder and not watch.lease["salto2"].holder)
            # the picker moves this browser to salto2's page; salto's lease is released
            picker.click()
            page.get_by_role("option", name="salto2").click()
            page.wait_for_url(re.compile(r".*\?robot=salto2$"), timeout=15_000)
            page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
            page.get_by_text("You are the pilot").wait_for(timeout=20_000)
            assert page.get_by_role("combobox", name="Robot").input_value() == "salto2"
            watch.wait(lambda: watch.lease["salto2"].holder and not watch.lease["salto"].holder)
            _drive(page, watch, "salto2", "salto")
            # ?robot=NAME in the first page's URL opens that robot's page
            other = browser.new_context().new_page()
            other.goto(demo2.url + "/?robot=salto2")
            other.wait_for_url(page.url, timeout=15_000)
            other.get_by_text("View only").first.wait_for(timeout=30_000)
        finally:
            watch.close()
