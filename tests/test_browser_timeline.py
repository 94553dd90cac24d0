"""The hop timeline and the plots view in real headless Chromium, against one real `hopper
sim` and `hopper station` shared by the module (the tests leave the robot hopping)."""

from __future__ import annotations

import contextlib
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from groundstation._overlays import footfall_color
from groundstation._plots import PLOTS
from groundstation._timeline import HopCell, cell_html
from robot_link import HopEvent, open_session, zenoh_config
from tests.fixtures import PROJECT, Rig, Watch, launch_chromium, open_page, start_rig
from tests.helpers import stop_process_tree


@pytest.fixture(scope="module")
def station() -> Iterator[Rig]:
    rig, procs = start_rig("flat")
    try:
        yield rig
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


@pytest.fixture(scope="module")
def hops(station) -> Iterator[Watch]:
    """The robot's HopEvents as it publishes them."""
    with open_session(zenoh_config(connect=[station.sim_endpoint])) as session:
        w = Watch(session)
        try:
            yield w
        finally:
            w.close()


@pytest.fixture(scope="module")
def chromium() -> Iterator[object]:
    with launch_chromium() as b:
        yield b


@contextlib.contextmanager
def station_page(
    chromium, url: str, *, width: int, height: int, pilot: bool = False, pad: bool = False
):
    """A page of the module's station, closed whatever the test did (a page left open keeps
    the lease from the next test's); ``pilot``: it takes control if another page has it."""
    page = open_page(chromium, url, pad=pad, width=width, height=height)
    try:
        if pilot:  # the last test's page may still be giving its lease back: take it
            take = page.get_by_role("button", name="Take control")
            pilot_text = page.get_by_text("You are the pilot")
            for _ in range(10):
                if pilot_text.is_visible():
                    break
                if take.is_visible() and take.is_enabled():
                    take.click()
                page.wait_for_timeout(3000)
            pilot_text.wait_for(timeout=15_000)
        yield page
    finally:
        page.context.close()


def press(page, cell) -> None:
    """Press the middle of a timeline cell with the mouse (the strip is redrawn at each hop:
    find the cell again until its box is read)."""
    box = None
    for _ in range(50):
        try:
            box = cell.bounding_box(timeout=2_000)
        except PlaywrightTimeoutError:  # redrawn while it was being read: find it again
            continue
        if box is not None:
            break
    assert box is not None, "the cell never stayed on the page"
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


FOOTFALL = """() => { const o = window.__viserMutable.nodeRefFromName["/timeline/footfall"];
                      return o && o.visible ? [o.position.x, o.position.z] : null; }"""


def test_the_strip_shows_the_last_hops_and_a_click_rings_that_footfall(station, hops, chromium):
    # A small page: software WebGL on a big canvas starves the page (see open_page).
    with station_page(chromium, station.url, width=900, height=640) as page:
        cells = page.locator(".hopper-hop")
        page.wait_for_function(
            "document.querySelectorAll('.hopper-hop').length >= 6", timeout=30_000
        )
        shown = [int(n) for n in cells.evaluate_all("els => els.map(e => e.dataset.hop)")]
        assert shown == list(range(shown[0], shown[0] + len(shown)))  # consecutive, oldest left
        assert len(shown) <= 30
        # Press on the newest hop, as a user would. A page starved by its software renderer may
        # be catching up, or redraw the strip between finding the cell and pressing: the page
        # notes which cell the press met, and that one must be selected.
        page.evaluate(
            """() => document.addEventListener("pointerdown", (e) => {
                   window.__pressedHop = e.target.dataset ? e.target.dataset.hop : null; },
                   {capture: true})"""
        )
        press(page, cells.last)
        pressed = int(page.evaluate("window.__pressedHop"))
        selected = page.locator("strong", has_text=re.compile(rf"^Hop {pressed}$"))
        selected.wait_for(timeout=10_000)
        hop = pressed
        assert hops.wait_for(lambda: any(h.hop == hop for h in hops.hops), 10.0)
        event = next(h for h in hops.hops if h.hop == hop)
        details = page.locator("p").filter(has_text="Achieved: x").inner_text()
        assert f"Achieved: x {event.foot_x:.3f}, z {event.foot_z:.3f} m" in details
        assert f"Takeoff vx: {event.vx_cmd:+.2f} commanded, {event.vx_lo:+.2f} achieved" in details
        assert f"Takeoff vz: {event.vz_cmd:.2f} commanded, {event.vz_lo:.2f} achieved" in details
        assert f"SHOVE: {math.degrees(event.shove_correction):+.2f} deg" in details
        assert f"Stance: {event.stance_time * 1000:.0f} ms" in details
        assert 0.04 <= event.stance_time <= 0.1  # the thesis' ~70 ms stance (section 3.1)
        assert abs(event.vz_cmd - 3.0) < 0.2  # hopping in place at the default takeoff vz
        # The selected cell is outlined; the footfall is ringed where the robot put its foot.
        assert "2px solid" in page.locator(f'.hopper-hop[data-hop="{hop}"]').get_attribute("style")
        # (the node may exist a frame before its pose is applied)
        page.wait_for_function(
            f"(() => {{ const p = ({FOOTFALL})();"
            f" return p !== null && Math.abs(p[0] - {event.foot_x}) < 1e-3; }})()",
            timeout=10_000,
        )
        x, z = page.evaluate(FOOTFALL)
        assert x == pytest.approx(event.foot_x, abs=1e-3)
        assert z == pytest.approx(event.foot_z, abs=1e-3)
        px, py = page.evaluate(PROJECT, [event.foot_x, 0.0, event.foot_z])
        canvas = page.evaluate(
            "(() => { const r = window.__viserMutable.canvas"
            ".getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom];"
            " })()"
        )
        assert canvas[0] <= px <= canvas[2] and canvas[1] <= py <= canvas[3]  # on screen
        # Another browser has its own selection: nothing ringed there.
        with station_page(chromium, station.url, width=900, height=640) as other:
            other.locator(".hopper-hop").first.wait_for(timeout=30_000)
            other.wait_for_timeout(1000)
            assert other.evaluate(FOOTFALL) is None


def test_screenshots_for_the_readme(station, chromium, tmp_path):
    """The README's pictures: the scene with the timeline (a short drive, then the spot
    held, one hop selected) and the plots view. Saved to docs/ with HOPPER_UPDATE_DOCS=1,
    else under the test's tmp dir."""
    out = tmp_path
    if os.environ.get("HOPPER_UPDATE_DOCS") == "1":
        out = Path(__file__).resolve().parent.parent / "docs"
    with station_page(chromium, station.url, width=1280, height=720, pilot=True) as page:
        # Drive a little with the on-screen controls (a starved page answers slowly).
        vx = page.locator(
            'xpath=//label[starts-with(normalize-space(.), "vx")]'
            '/following::input[@inputmode="decimal"][1]'
        )
        vx.fill("0.4", timeout=90_000)
        vx.press("Enter", timeout=90_000)
        drive = page.get_by_label("Drive", exact=True)
        drive.check(timeout=90_000)
        page.wait_for_timeout(2500)
        drive.uncheck(timeout=90_000)
        page.wait_for_timeout(3000)  # a few held hops after the drive
        press(page, page.locator(".hopper-hop").last)
        page.wait_for_function(f"({FOOTFALL})() !== null", timeout=10_000)
        for close in page.locator(".mantine-Notification-root button").all():
            close.click()
        page.wait_for_timeout(1000)
        page.screenshot(path=str(out / "timeline.png"))
        page.get_by_text("Plots", exact=True).click()
        page.locator(".hopper-plots-view .uplot").first.wait_for(timeout=15_000)
        page.wait_for_timeout(2500)  # a few plot updates
        page.screenshot(path=str(out / "plots.png"))
        assert (out / "timeline.png").stat().st_size > 10_000
        assert (out / "plots.png").stat().st_size > 10_000


def test_an_estop_while_hopping_marks_the_fall_on_the_last_hop(station, hops, chromium):
    with station_page(chromium, station.url, width=900, height=640, pilot=True) as page:
        page.locator(".hopper-hop").first.wait_for(timeout=30_000)
        page.get_by_role("button", name="E-STOP", exact=True).click()
        page.get_by_text("E-stop: LATCHED").wait_for(timeout=10_000)
        fell = page.locator(".hopper-hop", has_text="X")
        fell.first.wait_for(timeout=15_000)
        assert fell.count() == 1
        last = page.locator(".hopper-hop").last
        assert last.get_attribute("data-hop") == fell.first.get_attribute("data-hop")
        press(page, last)  # nothing hops after a fall: the strip stays still
        page.get_by_text("FELL").wait_for(timeout=10_000)
        page.get_by_role("button", name="Clear E-stop").click()
        page.get_by_text("E-stop: off").wait_for(timeout=10_000)


def test_cells_are_coloured_by_foot_error_and_marked_for_shove_and_slip():
    def cell(**kw) -> str:
        return cell_html(HopCell(HopEvent(hop=7, **kw)), selected=False)

    def rgb(c: tuple[int, int, int]) -> str:
        return "background:rgb({},{},{})".format(*c)

    assert rgb(footfall_color(False, 0.0)) in cell()  # no target: grey
    assert rgb(footfall_color(True, 0.01)) in cell(has_target=True, error_x=0.01)
    far = cell(has_target=True, error_x=-0.12)
    assert rgb(footfall_color(True, 0.12)) in far and "-12.0 cm" in far
    assert rgb(footfall_color(True, 0.01)) != rgb(footfall_color(True, 0.12))
    assert re.search(r">S</div>$", cell(shove_correction=math.radians(0.5)))
    assert re.search(r">~</div>$", cell(slip=0.005))
    assert re.search(r"></div>$", cell(shove_correction=math.radians(0.05), slip=0.001))
    assert re.search(r">X</div>$", cell_html(HopCell(HopEvent(hop=7), fell=True), selected=False))
    changed = HopCell(HopEvent(hop=7, params_version=2), params_changed=True)
    assert re.search(r">P</div>$", cell_html(changed, selected=False))


def test_the_plots_view_gives_each_plot_room_and_one_unit(station, chromium):
    with station_page(chromium, station.url, width=1280, height=800) as page:
        page.locator(".hopper-hop").first.wait_for(timeout=30_000)
        panel_plots = page.locator(".uplot")
        page.get_by_text("Plots", exact=True).click()  # the folder opens the view
        panel_plots.first.wait_for(timeout=15_000)
        page.wait_for_function(
            "document.querySelector('.hopper-plots-view .uplot') !== null", timeout=10_000
        )
        page.wait_for_timeout(1000)  # uPlot follows its container's size
        plots = page.locator(".uplot-container")
        assert plots.count() == len(PLOTS) == 6
        estop_button = page.get_by_role("button", name="E-STOP", exact=True)
        estop_button.scroll_into_view_if_needed()  # the panel scrolled to the Plots folder
        estop = estop_button.bounding_box()
        for i in range(plots.count()):
            box = plots.nth(i).locator(".uplot").bounding_box()
            assert box["width"] >= 380, box  # the panel gave them 345 px
            assert box["x"] + box["width"] <= estop["x"]  # left of the panel, beside it
            title = plots.nth(i).locator(".u-title").inner_text()
            legend = plots.nth(i).locator(".u-legend").inner_text()
            units = set(re.findall(r"\(([^)]+)\)", legend)) - {"s"} - {"hop"}
            title_units = re.findall(r"\(([^()]+)\)$", title)
            assert len(units) == 1 and units == set(title_units), (title, legend)
        # The panel stays usable over the view: the E-STOP button is what a click there meets.
        hit = page.evaluate(
            "([x, y]) => document.elementFromPoint(x, y).closest('button')?.innerText",
            [estop["x"] + estop["width"] / 2, estop["y"] + estop["height"] / 2],
        )
        assert hit == "E-STOP"
        # Closing the folder closes the view.
        page.get_by_text("Plots", exact=True).click()
        page.locator(".uplot").first.wait_for(state="hidden", timeout=10_000)
