"""Foothold clicking in real headless Chromium: the click ray meets the real terrain."""

from __future__ import annotations

import pytest

from tests.test_browser_gamepad import browser, open_page, rig, watch  # noqa: F401 (fixtures)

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


def click_world(page, point) -> None:
    x, y = page.evaluate(PROJECT, list(point))
    page.mouse.click(x, y)


@pytest.mark.parametrize("rig", ["step"], indirect=True)
def test_a_click_on_the_box_top_adds_a_foothold_at_its_height_that_reaches_the_robot(
    rig,  # noqa: F811
    browser,  # noqa: F811
    watch,  # noqa: F811
):
    page = open_page(browser, rig.url, pad=False, width=1280, height=700)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    # The terrain is drawn (info fetched) and the scene-click filter has reached the page.
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && window.__viserSceneTree
                 && "/terrain/1" in window.__viserSceneTree.getState()""",
        timeout=15_000,
    )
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


def test_the_robot_follows_the_sent_queue_in_foothold_mode(rig, browser, watch):  # noqa: F811
    page = open_page(browser, rig.url, pad=False, width=1280, height=700)
    page.wait_for_function(
        """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                 && window.__viserSceneTree
                 && "/terrain/0" in window.__viserSceneTree.getState()""",
        timeout=15_000,
    )
    click_world(page, (0.3, 0.0, 0.0))
    page.get_by_text("(1) x 0.30 z 0.00").wait_for(timeout=15_000)
    # Foothold mode without a plan is refused by the robot, and the page shows why.
    page.get_by_role("button", name="Start foothold mode").click()
    page.get_by_text("Last ack: REFUSED to footholds").wait_for(timeout=15_000)
    page.get_by_role("button", name="Send footholds").click()
    page.get_by_text("sent (plan").wait_for(timeout=15_000)
    t0 = max(h.t for h in watch.hops) if watch.hops else 0.0
    page.get_by_role("button", name="Start foothold mode").click()
    page.get_by_text("Last ack: accepted to footholds").wait_for(timeout=15_000)
    assert watch.wait_for(lambda: any(h.has_target and h.t > t0 for h in watch.hops), 15.0), (
        "no touchdown reported a target"
    )
    hop = next(h for h in watch.hops if h.has_target and h.t > t0)
    assert hop.target_x == pytest.approx(0.3, abs=0.01)
    # The first targeted touchdown may end a flight launched before the mode changed: some
    # touchdown within the next few lands on the target.
    assert watch.wait_for(
        lambda: any(
            h.has_target and h.t > t0 and abs(h.foot_x - h.target_x) < 0.15 for h in watch.hops
        ),
        15.0,
    ), [(round(h.foot_x, 2), round(h.target_x, 2)) for h in watch.hops if h.has_target]
    # The achieved footfall is drawn (coloured by its error).
    page.wait_for_function(
        """() => "/footfalls" in window.__viserSceneTree.getState()""", timeout=15_000
    )
