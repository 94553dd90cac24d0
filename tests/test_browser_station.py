"""Station features in real headless Chromium: live plots, HUD modes with acks, TLS."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest
from playwright.sync_api import Error as PlaywrightError

from groundstation.tls import exposure_warning
from tests.fixtures import click_world, fit_scene, open_page
from tests.helpers import free_port, start_station, stop_process_tree


def test_plots_receive_data_and_pause(rig, browser):
    page = open_page(browser, rig.url, pad=False)
    page.get_by_text("Plots", exact=True).click()  # the folder starts collapsed
    plots = page.locator(".uplot")
    plots.first.wait_for(timeout=15_000)
    assert plots.count() == 6  # height, pitch, vx, momentum, foot error, SHOVE
    height = plots.nth(0)
    # viser may remount a plot when its first data arrives (the station sends data only once
    # the page reports its plots shown): find it again if it went away under us.
    for _ in range(50):
        try:
            height.scroll_into_view_if_needed(timeout=2_000)
            box = height.locator("canvas").bounding_box(timeout=2_000)
            break
        except PlaywrightError:
            page.wait_for_timeout(100)
    else:
        raise AssertionError("the height plot never stayed on the page")

    def legend() -> str:
        # Hovering makes uPlot's legend show the values under the cursor: numbers only
        # once data has arrived in the browser. The legend follows mouse moves only.
        page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
        page.mouse.move(box["x"] + box["width"] * 0.9, box["y"] + box["height"] * 0.5)
        return height.locator(".u-legend").inner_text()

    def t_under_cursor() -> float | None:
        m = re.search(r"t \(s\):?\s*(-?\d+(?:\.\d+)?)", legend())
        return float(m.group(1)) if m else None

    text = ""
    for _ in range(100):
        text = legend()
        if re.search(r"CG height \(m\):?\s*0\.\d+", text):
            break
        page.wait_for_timeout(150)
    assert re.search(r"CG height \(m\):?\s*0\.\d+", text), text
    # Live: the time under a fixed cursor moves on; paused: it stays.
    t0 = t_under_cursor()
    page.wait_for_timeout(1000)
    assert t_under_cursor() > t0
    page.get_by_label("Pause plots").check()
    page.wait_for_timeout(500)  # an update already on its way may still land
    t1 = t_under_cursor()
    page.wait_for_timeout(1000)
    assert t_under_cursor() == t1


def test_mode_buttons_show_the_robots_ack(rig, browser):
    page = open_page(browser, rig.url, pad=False)
    page.get_by_role("button", name="Stand", exact=True).click()
    page.get_by_text("Last ack: accepted to stand").wait_for(timeout=15_000)
    page.get_by_text("Mode: stand").wait_for(timeout=15_000)
    page.get_by_role("button", name="Hop", exact=True).click()
    page.get_by_text("Last ack: accepted to hop").wait_for(timeout=15_000)


def test_exposure_warning_names_the_gamepad_secure_context_rule():
    assert exposure_warning("127.0.0.1", tls=False) is None
    assert exposure_warning("localhost", tls=False) is None
    text = exposure_warning("0.0.0.0", tls=False)
    assert "0.0.0.0" in text and "secure contexts" in text and "--cert/--key" in text
    assert "secure contexts" not in exposure_warning("192.168.1.5", tls=True)


@pytest.fixture
def cert(tmp_path):
    key, crt = tmp_path / "key.pem", tmp_path / "cert.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
        + ["-keyout", str(key), "-out", str(crt), "-subj", "/CN=127.0.0.1"],
        check=True,
        capture_output=True,
    )
    return crt, key


def test_tls_serves_the_page_as_a_secure_context(browser, cert):
    crt, key = cert
    station, url = start_station(
        "--connect", f"tcp/127.0.0.1:{free_port()}", "--cert", str(crt), "--key", str(key)
    )
    try:
        assert url.startswith("https://127.0.0.1:")
        context = browser.new_context(ignore_https_errors=True)
        page = context.new_page()
        page.goto(url)
        # The websocket (wss through the relay) works: the panel arrives from the server.
        page.get_by_role("button", name="E-STOP", exact=True).wait_for(timeout=30_000)
        assert page.evaluate("window.isSecureContext") is True
        assert page.evaluate("typeof navigator.getGamepads") == "function"
    finally:
        stop_process_tree(station)


@pytest.mark.parametrize("rig", ["step"], indirect=True)
def test_screenshot_for_the_readme(rig, browser, tmp_path):
    """The README's picture: driven a little, two footholds queued (one unreachable, red).
    Saved to docs/station.png with HOPPER_UPDATE_DOCS=1, else under the test's tmp dir."""
    page = open_page(browser, rig.url, width=1280, height=720)
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && "/terrain/1" in window.__viserSceneTree.getState()""",
        timeout=30_000,
    )
    fit_scene(page)  # aim at a still view
    # Back a little, for a trail; not so far that the first foothold needs |vx| > 1.5 m/s.
    page.evaluate("window.__setPad([0, 0.3, 0, 0], [4])")
    page.wait_for_timeout(1000)
    page.evaluate("window.__setPad([0, 0, 0, 0], [])")
    click_world(page, (0.35, 0.0, 0.0))
    page.get_by_text(re.compile(r"\(1\) x 0\.3\d .*, ok$")).wait_for(timeout=15_000)
    click_world(page, (0.95, 0.0, 0.43))
    page.get_by_text(re.compile(r"\(2\) x 0\.9\d .*, ok$")).wait_for(timeout=15_000)
    click_world(page, (2.2, 0.0, 0.43))
    page.get_by_text(re.compile(r"\(3\) x 2\.\d+ .*UNREACHABLE")).wait_for(timeout=15_000)
    # The robot, its CG trail and (Truth is published) the estimate's ghost are in the scene.
    page.wait_for_function(
        """() => { const s = window.__viserSceneTree.getState();
                   return ["/robot", "/robot/leg", "/trail", "/ghost"].every((n) => n in s); }""",
        timeout=15_000,
    )
    # The following camera again: the robot and its next footholds, readable.
    page.get_by_label("Follow robot").check()
    page.wait_for_timeout(2000)  # the follow's smoothing: ~0.35 s time constant
    # Close the browser's own notices (e.g. "Software WebGL rendering detected").
    for close in page.locator(".mantine-Notification-root button").all():
        close.click()
    page.wait_for_timeout(1000)
    out = tmp_path / "station.png"
    if os.environ.get("HOPPER_UPDATE_DOCS") == "1":
        out = Path(__file__).resolve().parent.parent / "docs" / "station.png"
        out.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(out))
    assert out.stat().st_size > 10_000
