"""The shared fixtures, registered for every test by tests/conftest.py (``pytest_plugins``),
and what they start and drive: Debian's Chromium, headless (``launch_chromium``, ``browser``,
``open_page``); a real `hopper sim` + `hopper station` on their own ports (``start_rig``,
``rig``) and the robot side's view of them (``Watch``, ``watch``); an in-process SimNode with
a station session (``node_and_station``) holding its pilot lease (``pilot``); and the page
helpers the browser tests share (``PROJECT``, ``settled``, ``fit_scene``, ``click_world``).

Helpers that start nothing a fixture owns (``start_station``, ``free_port``, ...):
tests/helpers.py. No test module imports another: tests/test_layout.py checks."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from benches.soak import CHROMIUM, CHROMIUM_ARGS

# ---- headless Chromium
# Chromium's path ($HOPPER_CHROMIUM, else Debian's) and its flags for a closed network as root
# (no sandbox, no background connections the machine would refuse): CHROMIUM and
# CHROMIUM_ARGS, imported above from the soak bench, which drives the same browser.
from robot_link import (
    Ack,
    Answered,
    FootholdPlan,
    HopEvent,
    Topics,
    Truth,
    VelocityCommand,
    decode,
    open_session,
    operator_side_config,
    robot_side_config,
    zenoh_config,
)
from robot_link.lease_link import LeaseClient
from tests.helpers import free_port, start_station, stop_process_tree
from web_assets import read_asset

_playwright: object | None = None
"""This process's one Playwright (its sync API cannot run twice at once in one thread), from
the first launch to the end of that test module (``_playwright_ends_with_its_module``)."""

_shared_chromium: object | None = None
"""The Chromium the ``browser`` fixture hands each test of a module (each test opens its own
contexts, closed after it)."""


def _the_playwright():
    global _playwright
    if _playwright is None:
        from playwright.sync_api import sync_playwright

        _playwright = sync_playwright().start()
    return _playwright


@pytest.fixture(scope="module", autouse=True)
def _playwright_ends_with_its_module() -> Iterator[None]:
    """Chromium and Playwright live for one test module at most: the next module may drive a
    Playwright of its own (the soak bench does)."""
    yield
    global _playwright, _shared_chromium
    if _shared_chromium is not None:
        with contextlib.suppress(Exception):
            _shared_chromium.close()
        _shared_chromium = None
    if _playwright is not None:
        with contextlib.suppress(Exception):
            _playwright.stop()
        _playwright = None


def _launch(args: list[str]):
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: install Debian's chromium (apt-get install chromium)")
    return _the_playwright().chromium.launch(executable_path=CHROMIUM, headless=True, args=args)


@contextlib.contextmanager
def launch_chromium(*, args: list[str] | None = None) -> Iterator[object]:
    """A headless Chromium of its own (Debian's, with ``args``, by default CHROMIUM_ARGS),
    closed afterwards: the browser tests' one launcher besides the ``browser`` fixture."""
    browser = _launch(list(CHROMIUM_ARGS) if args is None else args)
    try:
        yield browser
    finally:
        with contextlib.suppress(Exception):
            browser.close()


@pytest.fixture
def browser() -> Iterator[object]:
    """The module's headless Chromium (started once per test module: ~1.3 s a test saved);
    the contexts and pages this test opened are closed after it, so that no test sees
    another's page, cookies or storage."""
    global _shared_chromium
    if _shared_chromium is None or not _shared_chromium.is_connected():
        _shared_chromium = _launch(list(CHROMIUM_ARGS))
    b = _shared_chromium
    before = set(b.contexts)
    try:
        yield b
    finally:
        for context in b.contexts:
            if context not in before:
                with contextlib.suppress(Exception):
                    context.close()


FAKE_PAD = read_asset("fake_gamepad.js")

DEADMAN = 4


def open_page(browser, url: str, *, pad: bool = True, width: int = 900, height: int = 640):
    """A page in its own context (its own viser client), with the fake pad installed."""
    # Small: headless Chromium renders WebGL in software (SwiftShader), and a big canvas
    # starves the page's main thread, where gamepad.js polls.
    page = browser.new_context(viewport={"width": width, "height": height}).new_page()
    if pad:
        page.add_init_script(FAKE_PAD)
    page.goto(url)
    page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
    return page


# ---- the page's scene (the page's own three.js camera, as viser draws it)

# World point -> page pixel, with the page's own three.js camera and viser's root transform
# (the z-up world is rotated into three.js' y-up one).
PROJECT = """([x, y, z]) => {
    const m = window.__viserMutable;
    const cam = m.camera;
    cam.updateMatrixWorld();
    const root = window.__viserSceneTree.getState()[""];
    const w = root && root.wxyz ? root.wxyz : [1, 0, 0, 0];
    const V = cam.position.constructor, Q = cam.quaternion.constructor;
    const p = new V(x, y, z).applyQuaternion(new Q(w[1], w[2], w[3], w[0])).project(cam);
    const r = m.canvas.getBoundingClientRect();
    return [r.left + (p.x + 1) / 2 * r.width, r.top + (1 - p.y) / 2 * r.height];
}"""


CAMERA = "() => window.__viserMutable.camera.position.toArray()"


def settled(page) -> None:
    """Wait until the page's camera stays put for 0.4 s."""
    for _ in range(50):
        before = page.evaluate(CAMERA)
        page.wait_for_timeout(400)
        if page.evaluate(CAMERA) == pytest.approx(before, abs=1e-6):
            return
    pytest.fail("the camera never settled")


def fit_scene(page) -> None:
    """The whole terrain in view, and the camera free and still: the following camera would
    move between aiming and clicking (it pans to keep each new foothold in view)."""
    page.get_by_role("button", name="Fit scene").click()
    settled(page)


def click_world(page, point) -> None:
    x, y = page.evaluate(PROJECT, list(point))
    page.mouse.click(x, y)


# ---- `hopper sim` + `hopper station` on their own ports, as the robot side sees them


class Watch:
    """Velocity commands and truth as the robot side receives them (arrival Unix time)."""

    def __init__(self, session: zenoh.Session) -> None:
        t = Topics("salto")
        self.commands: list[tuple[float, VelocityCommand]] = []
        self.truth: Truth | None = None
        self.plans: list[FootholdPlan] = []
        self.hops: list[HopEvent] = []
        self._lock = threading.Lock()
        self._subs = [
            session.declare_subscriber(t.cmd_velocity, self._on_cmd),
            session.declare_subscriber(t.truth, self._on_truth),
            session.declare_subscriber(
                t.cmd_footholds,
                lambda s: self.plans.append(decode(s.payload.to_bytes(), FootholdPlan)),
            ),
            session.declare_subscriber(
                t.hop, lambda s: self.hops.append(decode(s.payload.to_bytes(), HopEvent))
            ),
        ]

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        arrived = time.time()
        with self._lock:
            self.commands.append((arrived, decode(sample.payload.to_bytes(), VelocityCommand)))

    def _on_truth(self, sample: zenoh.Sample) -> None:
        self.truth = decode(sample.payload.to_bytes(), Truth)

    def since(self, t: float) -> list[tuple[float, VelocityCommand]]:
        with self._lock:
            return [(a, c) for a, c in self.commands if a >= t]

    def wait_for(self, cond, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.01)
        return cond()

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


@dataclass
class Rig:
    """`hopper sim` + `hopper station` on their own ports."""

    url: str
    sim_endpoint: str
    station_endpoint: str
    station: subprocess.Popen
    printed: list[str]
    """What the station printed up to its URL line (included)."""
    sim: subprocess.Popen | None = None


def start_rig(scenario: str = "flat", station_args: tuple[str, ...] = ()) -> tuple[Rig, list]:
    sim_ep = f"tcp/127.0.0.1:{free_port()}"
    st_ep = f"tcp/127.0.0.1:{free_port()}"
    hopper = [sys.executable, "-m", "hopper"]
    sim = subprocess.Popen([*hopper, "sim", "--listen", sim_ep, "--scenario", scenario])
    printed: list[str] = []
    try:
        station, url = start_station(
            "--connect", sim_ep, "--listen", st_ep, *station_args, printed=printed
        )
    except AssertionError:
        stop_process_tree(sim)
        raise
    return Rig(url, sim_ep, st_ep, station, printed, sim), [sim, station]


@pytest.fixture
def rig(request) -> Iterator[Rig]:
    # A test picks the simulator's scenario with @pytest.mark.parametrize("rig", [...],
    # indirect=True); flat by default.
    r, procs = start_rig(getattr(request, "param", "flat"))
    try:
        yield r
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


@pytest.fixture
def watch(rig) -> Iterator[Watch]:
    cfg = zenoh_config(connect=[rig.sim_endpoint, rig.station_endpoint])
    with open_session(cfg) as session:
        w = Watch(session)
        try:
            yield w
        finally:
            w.close()


# ---- an in-process SimNode and a station session


@pytest.fixture
def node_and_station(request):
    """A SimNode (NodeOptions(), or the test's ``indirect`` parameter) and a station session."""
    from sim2d.node import NodeOptions, SimNode  # here: a second's import most tests never need

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_session(robot_side_config(listen=endpoint)) as robot,
        open_session(operator_side_config(connect=endpoint)) as station,
    ):
        node = SimNode(robot, getattr(request, "param", NodeOptions()))
        thread = threading.Thread(target=node.run, daemon=True)
        thread.start()
        try:
            yield node, station
        finally:
            node.stop()
            thread.join(timeout=5)
            node.close()


@pytest.fixture
def pilot(node_and_station):
    """The station session holding the robot's pilot lease (commands carry its token)."""
    _, station = node_and_station
    lease = LeaseClient(station, "salto", name="test station")
    assert lease.acquire() is not None and lease.held
    try:
        yield lease
    finally:
        lease.close()


def mode_ack(acks) -> Ack:
    """The next Ack of a ModeCommand (lease requests are answered on the same key)."""
    while True:
        ack = decode(acks.recv().payload.to_bytes(), Ack)
        if ack.answers is Answered.MODE:
            return ack


def wait_until_matched(*publishers, timeout: float = 3.0) -> None:
    """Wait until the node has subscribed to every one of ``publishers`` (else fail)."""
    deadline = time.monotonic() + timeout
    while not all(p.matching_status.matching for p in publishers):
        assert time.monotonic() < deadline, "the node never subscribed"
        time.sleep(0.01)
