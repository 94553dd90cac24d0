"""The page in a real headless Chromium (Debian's /usr/bin/chromium, driven by Playwright)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from tests.helpers import free_port, start_station, stop_process_tree


@pytest.fixture
def page(browser) -> object:
    """A page of its own (its own context, closed after the test by ``browser``)."""
    return browser.new_page(viewport={"width": 1280, "height": 800})


def _state(demo) -> dict:
    out = demo.hopper("echo", "hopper/salto/state", "--count", "1", "--json")
    return json.loads(out.stdout.splitlines()[0])


def test_page_shows_live_link_and_estop_stops_the_robot(demo, page, tmp_path):
    page.goto(demo.url)
    estop = page.get_by_role("button", name="E-STOP", exact=True)
    estop.wait_for(timeout=30_000)
    # The HUD reports the live link from the robot's liveliness token and state stream.
    page.get_by_text("Link: ALIVE").wait_for(timeout=15_000)
    page.get_by_text("State rate:").wait_for()
    page.screenshot(path=str(tmp_path / "station.png"))
    assert _state(demo)["estop"] is False
    estop.click()
    page.get_by_text("E-stop: LATCHED").wait_for(timeout=10_000)
    assert _state(demo)["estop"] is True
    page.get_by_text("Last ack: accepted").wait_for(timeout=5_000)


def test_on_screen_drive_moves_the_robot(demo, page):
    page.goto(demo.url)
    page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
    x0 = json.loads(
        demo.hopper("echo", "hopper/salto/truth", "--count", "1", "--json").stdout.splitlines()[0]
    )["x"]
    # Set vx with the slider's number input, then hold the Drive deadman.
    vx_input = page.locator(
        'xpath=//label[starts-with(normalize-space(.), "vx")]'
        '/following::input[@inputmode="decimal"][1]'
    )
    vx_input.fill("0.8")
    vx_input.press("Enter")
    drive = page.get_by_label("Drive", exact=True)
    drive.check()
    page.wait_for_timeout(4000)
    drive.uncheck()
    truth = json.loads(
        demo.hopper("echo", "hopper/salto/truth", "--count", "1", "--json").stdout.splitlines()[0]
    )
    assert truth["x"] - x0 > 1.0
    assert not truth["fallen"]


def test_escape_key_latches_the_estop(demo, page):
    page.goto(demo.url)
    page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
    page.keyboard.press("Escape")
    try:
        page.get_by_text("E-stop: LATCHED").wait_for(timeout=10_000)
    except Exception as exc:  # say which half failed: the press (E-stop: off) or the robot
        status = page.locator("text=/E-stop: /").all_inner_texts()
        raise AssertionError(f"Esc did not latch in 10 s; the page says {status}") from exc
    assert _state(demo)["estop"] is True


ESTOP_DRAWN_PROBE = """
window.__escLiveWhenEstopDrawn = null;
new MutationObserver(() => {
  if (window.__escLiveWhenEstopDrawn !== null) return;
  const b = [...document.querySelectorAll("button")].find((b) => b.textContent.trim() === "E-STOP");
  if (b) window.__escLiveWhenEstopDrawn = Boolean(window.__hopperSafety);
}).observe(document, {subtree: true, childList: true});
"""
"""Records, at the moment the E-STOP button first enters the page, whether Esc is live yet."""


def test_esc_is_live_as_soon_as_the_estop_button_is_drawn(demo, page):
    # viser sends the server's backlog and a page's own messages in parallel: Esc must not
    # wait for the backlog (CI saw Esc do nothing on a page that already said Link: ALIVE).
    page.add_init_script(ESTOP_DRAWN_PROBE)
    page.goto(demo.url)
    page.get_by_role("button", name="E-STOP", exact=True).wait_for(timeout=30_000)
    assert page.evaluate("window.__escLiveWhenEstopDrawn") is True


def test_hidden_tab_releases_the_drive_deadman(demo, page):
    page.goto(demo.url)
    page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
    drive = page.get_by_label("Drive", exact=True)
    drive.check()
    page.get_by_text("Command: vx 0.00, vz 3.00 m/s").wait_for(timeout=5_000)
    # Headless pages are never really hidden: report "hidden" and fire the browser's event.
    page.evaluate(
        """() => {
            Object.defineProperty(document, "visibilityState", {value: "hidden",
                                                                configurable: true});
            document.dispatchEvent(new Event("visibilitychange"));
        }"""
    )
    page.wait_for_timeout(500)
    assert not drive.is_checked()


def test_link_status_follows_the_robot_process(page):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim_cmd = [sys.executable, "-m", "hopper", "sim", "--listen", endpoint]
    sim = subprocess.Popen(sim_cmd)
    station = None
    try:
        station, url = start_station("--connect", endpoint)
        page.goto(url)
        page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
        sim.kill()  # a dead peer
        sim.wait()
        # the station sees the liveliness token go within ~1 s; a loaded page may draw it late
        page.get_by_text("Link: LOST").wait_for(timeout=15_000)
        sim = subprocess.Popen(sim_cmd)  # the robot comes back: no station restart
        page.get_by_text("Link: ALIVE").wait_for(timeout=20_000)
        page.get_by_text(re.compile(r"State rate: (1[5-9]\d|2\d\d) Hz")).wait_for(timeout=10_000)
    finally:
        for proc in (sim, station):
            if proc is not None:
                stop_process_tree(proc)
