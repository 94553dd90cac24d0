"""The operator's view in real headless Chromium, against one real `hopper sim` (the step
scenario: floor, then a 0.43 m box from x 0.6 to 3.0 m) and one real `hopper station` shared
by the module: the following camera, the state banner, clicks on the terrain.

The banner test ends by stopping the simulator (LINK LOST), so it runs last.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.fixtures import DEADMAN, PROJECT, Rig, open_page, settled, start_rig
from tests.helpers import stop_process_tree

ROBOT = "() => window.__viserMutable.nodeRefFromName['/robot'].position.toArray()"
NODE = (
    "(name) => { const o = window.__viserMutable.nodeRefFromName[name];"
    " return o ? o.position.toArray() : null; }"
)


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    r, procs = start_rig("step")
    try:
        yield r
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


def pilot_page(browser, rig: Rig, *, pad: bool = False):
    page = open_page(browser, rig.url, pad=pad, width=1280, height=700)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && window.__viserSceneTree
                 && "/terrain/1" in window.__viserSceneTree.getState()""",
        timeout=30_000,  # a software renderer on a loaded machine starts slowly
    )
    # One queue per station, shared by the module's tests: start from an empty one. (The
    # previous test's page may still hold the lease for a moment after it closed.)
    clear = page.get_by_role("button", name="Clear queue")
    clear.wait_for(timeout=30_000)
    if clear.is_disabled():
        page.get_by_role("button", name="Take control").click()
        page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    clear.click(timeout=30_000)
    page.get_by_text("Queue: empty").wait_for(timeout=10_000)
    return page


def pixel(page, point) -> tuple[float, float]:
    x, y = page.evaluate(PROJECT, list(point))
    return x, y


def visible_area(page) -> tuple[float, float, float]:
    """(left, right, bottom) px of the canvas not under the control panel."""
    canvas = page.evaluate("() => window.__viserMutable.canvas.getBoundingClientRect().toJSON()")
    panel_left = page.get_by_role("button", name="Clear E-stop").bounding_box()["x"]
    return canvas["left"], min(canvas["right"], panel_left - 10), canvas["bottom"]


def free_camera(page) -> None:
    """Follow off, and the camera settled where it is (clicks then meet a still view)."""
    page.get_by_label("Follow robot").uncheck()
    settled(page)


def test_the_page_is_titled_after_the_robot_and_the_console_has_no_viser_banner(
    rig,
    browser,
):
    page = open_page(browser, rig.url, pad=False)
    assert page.title() == "Hopper: salto"
    printed = "".join(rig.printed)
    assert "Ground station: " in printed
    assert "viser" not in printed.lower() and "Websocket" not in printed, printed


def foothold_pixels(page, index: int) -> tuple[float, float]:
    """Where the page draws foothold ``index`` (its mark, projected): once the mark exists
    and has been moved to its place (a new node starts at the origin for a frame)."""
    name = f"/footholds/{index}/mark"
    page.get_by_text(f"({index + 1}) ").wait_for(timeout=10_000)
    page.wait_for_function(
        f"() => {{ const p = ({NODE})({name!r}); return p !== null && p.some((v) => v !== 0); }}",
        timeout=10_000,
    )
    return pixel(page, page.evaluate(NODE, name))


def test_a_foothold_lands_under_the_clicked_pixel(rig, browser):
    page = pilot_page(browser, rig)
    # The whole step in view (the default view keeps the robot left of the panel, and the
    # box behind it); the camera is then free and still.
    page.get_by_role("button", name="Fit scene").click()
    settled(page)
    # The floor and the box top, aimed in the robot's plane: the foothold is drawn where
    # the cursor was (the projected foothold and the clicked pixel within 5 px).
    for i, point in enumerate([(0.35, 0.0, 0.0), (1.2, 0.0, 0.43)]):
        cx, cy = pixel(page, point)
        page.mouse.click(cx, cy)
        fx, fy = foothold_pixels(page, i)
        assert abs(fx - cx) <= 5 and abs(fy - cy) <= 5, (point, (cx, cy), (fx, fy))
    # The near edge of the floor strip's top and the box's front face (seen from the side):
    # the foothold is on the top, straight above the cursor (same screen x within 5 px).
    for i, point in enumerate([(0.2, -0.18, 0.0), (1.6, -0.2, 0.2)], start=2):
        cx, cy = pixel(page, point)
        page.mouse.click(cx, cy)
        fx, fy = foothold_pixels(page, i)
        assert abs(fx - cx) <= 5 and fy <= cy + 1, (point, (cx, cy), (fx, fy))
    page.get_by_text("(3) x 0.").wait_for(timeout=5_000)
    page.get_by_text(" z 0.43 m").first.wait_for(timeout=5_000)


def test_a_click_on_nothing_adds_nothing_and_says_so(rig, browser):
    page = pilot_page(browser, rig)
    free_camera(page)
    # Below the ground strip (an infinite ground plane would take this click) and the sky.
    for point in [(-0.4, -0.2, -0.12), (-0.4, 0.0, 1.0)]:
        page.mouse.click(*pixel(page, point))
        page.get_by_text("No surface there").first.wait_for(timeout=10_000)
        page.wait_for_timeout(300)
        assert page.get_by_text("Queue: empty").is_visible()
        assert page.evaluate(NODE, "/footholds/0/mark") is None


def test_the_camera_follows_the_robot_over_6_m_and_frees_and_fits_on_request(
    rig,
    browser,
):
    page = pilot_page(browser, rig, pad=True)
    left, right, bottom = visible_area(page)
    x0 = page.evaluate(ROBOT)[0]
    # Readable at the default zoom: body top to foot (~0.3 m) is well over 15 px tall.
    body = page.evaluate(ROBOT)
    top, foot = pixel(page, (body[0], 0, body[2] + 0.08)), pixel(page, (body[0], 0, 0.0))
    assert foot[1] - top[1] > 100, (top, foot)
    # Drive backward (away from the step) with the deadman held, full stick: 1 m/s.
    page.evaluate(f"window.__setPad([0, 1, 0, 0], [{DEADMAN}])")
    seen = []
    for _ in range(200):
        page.wait_for_timeout(250)
        robot = page.evaluate(ROBOT)
        px, py = pixel(page, robot)
        seen.append((round(robot[0], 2), round(px), round(py)))
        assert left <= px <= right and 0 <= py <= bottom, seen
        if robot[0] < x0 - 6.0:
            break
    else:
        pytest.fail(f"the robot did not drive 6 m: {seen[-5:]}")
    page.evaluate("window.__setPad(null, [])")
    # Follow off: the camera stays where it is while the robot goes on hopping.
    free_camera(page)
    # Fit scene: the whole step (and the robot) in view, and the camera still free.
    page.get_by_role("button", name="Fit scene").click()
    page.wait_for_function(
        f"""() => {{ const p = ({PROJECT})([3.0, 0, 0.43]); return p[0] < {right}; }}""",
        timeout=10_000,
    )
    for point in ((0.6, 0, 0.43), (3.0, 0, 0.43), page.evaluate(ROBOT)):
        px, py = pixel(page, point)
        assert left <= px <= right and 0 <= py <= bottom, (point, px, py)
    assert not page.get_by_label("Follow robot").is_checked()


def gizmo_box(png: bytes) -> tuple[int, int, int, int] | None:
    """(left, top, right, bottom) px of the saturated red, green and blue pixels in a
    screenshot of the canvas' bottom-left corner: the axes gizmo's three arrows (viser draws
    it inside the 3D canvas, so the page's DOM does not know where it is). None unless all
    three colours are there."""
    import io

    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    hi, lo = rgb.max(axis=2), rgb.min(axis=2)
    mask = (hi > 150) & (hi - lo > 110)  # a strong primary colour, not the grey scene
    for channel in range(3):  # red, green and blue arrows each
        if ((rgb.argmax(axis=2) == channel) & mask).sum() < 10:
            return None
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def test_the_pad_overlay_leaves_the_axes_gizmo_clear(
    rig,
    browser,
):
    page = open_page(browser, rig.url, pad=True, width=1280, height=700)
    overlay = page.locator("#hopper-pad-overlay")
    overlay.wait_for(timeout=15_000)
    settled(page)
    box = overlay.bounding_box()
    canvas = page.evaluate("() => window.__viserMutable.canvas.getBoundingClientRect().toJSON()")
    corner = {"x": canvas["left"], "y": canvas["bottom"] - 200, "width": 200, "height": 200}
    # The gizmo with the overlay hidden (so it cannot be mistaken for the gizmo), then shown.
    page.evaluate("document.getElementById('hopper-pad-overlay').style.visibility = 'hidden'")
    page.wait_for_timeout(300)
    png = page.screenshot(clip=corner)
    page.evaluate("document.getElementById('hopper-pad-overlay').style.visibility = ''")
    found = gizmo_box(png)
    assert found is not None, "no axes gizmo drawn in the bottom-left corner"
    left, top, right, bottom = (
        found[0] + corner["x"],
        found[1] + corner["y"],
        found[2] + corner["x"],
        found[3] + corner["y"],
    )
    apart = (
        box["x"] > right
        or box["x"] + box["width"] < left
        or box["y"] > bottom
        or box["y"] + box["height"] < top
    )
    assert apart, ("overlay", box, "gizmo", (left, top, right, bottom))


def banner_shows(page, title: str, timeout: float = 30_000) -> None:
    # 30 s: a new page on a software renderer of a loaded 2-core machine starts slowly
    item = page.locator(f"#hopper-banner [data-title='{title}']")
    item.wait_for(timeout=timeout)
    # Over the 3D view, not in the side panel. Measured in the page in one step, since the
    # banner is redrawn when its items change (another item may come or go meanwhile).
    box = page.wait_for_function(
        """(title) => {
            const row = [...document.querySelectorAll('#hopper-banner [data-title]')]
                .find((r) => r.dataset.title === title);
            return row ? row.getBoundingClientRect().toJSON() : null;
        }""",
        arg=title,
        timeout=timeout,
    ).json_value()
    _, right, bottom = visible_area(page)
    assert box["x"] + box["width"] <= right + 1 and box["y"] + box["height"] < bottom


def test_the_banner_shows_each_state_and_the_hud_tells_the_truth(
    rig,
    browser,
):
    page = pilot_page(browser, rig)
    watcher = open_page(browser, rig.url, pad=False, width=1280, height=700)
    banner_shows(watcher, "NOT PILOT")
    assert page.locator("#hopper-banner [data-title]").count() == 0  # hopping, piloted
    page.get_by_text("Commanding: nothing (robot holds its spot)").wait_for(timeout=10_000)
    # The estimate's ghost is drawn beside the truth while the estimate is valid.
    ghost = "() => window.__viserMutable.nodeRefFromName['/ghost'].visible"
    page.wait_for_function(ghost, timeout=10_000)

    page.get_by_role("button", name="Stand", exact=True).click()
    banner_shows(page, "STANDING")
    page.get_by_text("Commanding: nothing (robot stands").wait_for(timeout=10_000)
    # A refusal is a notification, not only the small "Last ack" line.
    page.get_by_role("button", name="Footholds", exact=True).click()
    page.get_by_text("Refused: footholds").wait_for(timeout=10_000)
    # A leap to a foothold 0.25 m ahead on the floor.
    free_camera(page)
    robot = page.evaluate(ROBOT)
    page.mouse.click(*pixel(page, (robot[0] + 0.25, 0.0, 0.0)))
    page.get_by_text("(1) leap,").wait_for(timeout=10_000)
    page.get_by_role("button", name="Send footholds").click()
    page.get_by_text("sent (plan").wait_for(timeout=10_000)
    page.get_by_role("button", name="Leap", exact=True).click()
    banner_shows(page, "LEAPING")
    page.get_by_text("Commanding: nothing (robot leaps").wait_for(timeout=10_000)

    page.get_by_role("button", name="E-STOP", exact=True).click()
    banner_shows(page, "E-STOP LATCHED")
    page.get_by_role("button", name="E-STOP LATCHED", exact=True).wait_for(timeout=10_000)
    page.get_by_text("Commanding: nothing (E-stop latched").wait_for(timeout=10_000)
    banner_shows(watcher, "E-STOP LATCHED")  # every browser
    # Actuators off: the robot falls over, and the frozen estimate is no longer drawn.
    banner_shows(page, "FALLEN")
    page.wait_for_function(f"() => !({ghost})()", timeout=10_000)

    stop_process_tree(rig.sim)
    banner_shows(page, "LINK LOST")
    banner_shows(watcher, "LINK LOST")
