"""Foothold clicking in real headless Chromium: the click ray meets the real terrain."""

from __future__ import annotations

import re

import pytest

from tests.fixtures import click_world, fit_scene, open_page


def open_pilot_page_with_terrain(chromium, url: str):
    """A pilot's page once the terrain is drawn (info fetched) and the scene-click filter has
    reached it, showing the whole terrain."""
    page = open_page(chromium, url, pad=False, width=1280, height=700)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && window.__viserSceneTree
                 && "/terrain/1" in window.__viserSceneTree.getState()""",
        timeout=30_000,  # a software renderer on a loaded machine starts slowly
    )
    fit_scene(page)
    return page


@pytest.mark.parametrize("rig", ["step"], indirect=True)
def test_a_click_on_the_box_top_adds_a_foothold_at_its_height_that_reaches_the_robot(
    rig,
    browser,
    watch,
):
    page = open_pilot_page_with_terrain(browser, rig.url)
    click_world(page, (0.35, 0.0, 0.0))  # the floor before the step
    page.get_by_text("(1) x 0.35 z 0.00").wait_for(timeout=15_000)
    click_world(page, (0.95, 0.0, 0.43))  # the top of the 0.43 m step
    item = page.get_by_text("(2) x 0.95 z 0.43")
    item.wait_for(timeout=15_000)
    page.get_by_text("UNSENT CHANGES").wait_for()
    assert watch.plans == []  # nothing leaves before Send
    page.get_by_role("button", name="Send footholds").click()
    assert watch.wait_for(lambda: watch.plans, 10.0)
    plan = watch.plans[-1]
    assert len(plan.footholds) == 2
    top = plan.footholds[1]
    assert top.z == pytest.approx(0.43, abs=1e-6) and top.x == pytest.approx(0.95, abs=0.01)
    assert top.y == 0.0  # snapped to the planar robot's plane
    assert plan.footholds[0].z == 0.0
    page.get_by_text("sent (plan").wait_for(timeout=10_000)


# The board's centre (x, z) as the page draws it now: its three.js object's position (in
# the z-up world: its parent /terrain sits at the origin), or null before it is drawn.
BOARD = """() => {
    const o = window.__viserMutable.nodeRefFromName["/terrain/1"];
    return o ? [o.position.x, o.position.z] : null;
}"""


@pytest.mark.parametrize("rig", ["moving-platform"], indirect=True)
def test_a_click_on_the_moving_board_where_it_is_drawn_lands_on_its_top(
    rig,
    browser,
):
    page = open_pilot_page_with_terrain(browser, rig.url)
    # The 0.40 m board (0.02 m thick, top 0.10 m at x 0.40..0.80 at t = 0) sways +-0.15 m
    # in x and +-0.05 m in z (period 4 s). Where the page draws it when the click happens:
    page.evaluate(
        f"""() => window.addEventListener("pointerup", () => {{
                window.__boardAtClick = ({BOARD})();
            }}, {{capture: true}})"""
    )
    entry = re.compile(r"\(1\) x (-?[0-9.]+) z (-?[0-9.]+)")
    tries = []
    for _attempt in range(4):
        # Near the end of a sway (|dx| > 0.13 m: slow, <= 0.12 m/s), well away from t = 0.
        page.wait_for_function(
            f"() => {{ const b = ({BOARD})(); return b && Math.abs(b[0] - 0.6) > 0.13; }}",
            timeout=15_000,
        )
        cx, cz = page.evaluate(BOARD)
        click_world(page, (cx, 0.0, cz + 0.01))
        bx, bz = page.evaluate("window.__boardAtClick")
        item = page.get_by_text(entry)
        item.wait_for(timeout=15_000)
        top = bz + 0.01
        x, z = (float(v) for v in entry.search(item.inner_text()).groups())
        where = {"aimed": (cx, cz + 0.01), "drawn at click": (bx, top), "foothold": (x, z)}
        tries.append(where)
        # The page stalled between aiming and clicking (software WebGL starting up) and the
        # board had moved on, so the click was not on it; or the station took the click late
        # and resolved it against a board that had moved on (a CI run at load 8-10: 0.44 s
        # late, the board 3 cm lower). Undo and aim again.
        if abs(bx - cx) < 0.05 and abs(z - top) <= 0.02:
            break
        page.get_by_role("button", name="Undo", exact=True).click()
        item.wait_for(state="detached", timeout=15_000)
    else:
        pytest.fail(f"no click landed on the board where it was drawn: {tries}")
    # On the board's top where it was drawn when clicked (the station may have moved it a
    # little further by the time the click arrives), not on the t = 0 board or the floor.
    assert z == pytest.approx(top, abs=0.02), where
    assert abs(z - 0.10) > 0.02 and z > 0.03, where
    assert bx - 0.2 <= x <= bx + 0.2, where


def test_the_robot_follows_the_sent_queue_in_foothold_mode(rig, browser, watch):
    page = open_page(browser, rig.url, pad=False, width=1280, height=700)
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && window.__viserSceneTree
                 && "/terrain/0" in window.__viserSceneTree.getState()""",
        timeout=30_000,
    )
    fit_scene(page)
    click_world(page, (0.3, 0.0, 0.0))
    page.get_by_text("(1) x 0.30 z 0.00").wait_for(timeout=15_000)
    # Foothold mode without a plan is refused by the robot, and the page shows why.
    page.get_by_role("button", name="Footholds", exact=True).click()
    page.get_by_text("Last ack: REFUSED to footholds").wait_for(timeout=15_000)
    page.get_by_role("button", name="Send footholds").click()
    page.get_by_text("sent (plan").wait_for(timeout=15_000)
    t0 = max(h.t for h in watch.hops) if watch.hops else 0.0
    page.get_by_role("button", name="Footholds", exact=True).click()
    page.get_by_text("Last ack: accepted to footholds").wait_for(timeout=15_000)

    # Before the mode changed, touchdowns reported the spot the idle robot held (station-
    # keeping); the clicked foothold becomes the target within a few hops.
    def aimed(h) -> bool:
        return h.has_target and h.t > t0 and h.target_x == pytest.approx(0.3, abs=0.01)

    assert watch.wait_for(lambda: any(aimed(h) for h in watch.hops), 15.0), [
        round(h.target_x, 2) for h in watch.hops if h.has_target
    ]
    # The first targeted touchdown may end a flight launched before the mode changed: some
    # touchdown within the next few lands on the target.
    assert watch.wait_for(
        lambda: any(aimed(h) and abs(h.foot_x - h.target_x) < 0.15 for h in watch.hops),
        15.0,
    ), [(round(h.foot_x, 2), round(h.target_x, 2)) for h in watch.hops if h.has_target]
    # The achieved footfall is drawn (coloured by its error).
    page.wait_for_function(
        """() => "/footfalls" in window.__viserSceneTree.getState()""", timeout=15_000
    )
