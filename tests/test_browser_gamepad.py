"""Gamepad driving and the pilot lease in real headless Chromium, against a real `hopper sim`
and a real `hopper station` (two processes, as `hopper demo` runs them).

The gamepad is faked by an init script overriding ``navigator.getGamepads``; the page's own
gamepad.js polls it. Commands are watched as a robot would receive them: a Zenoh subscriber
on ``hopper/salto/cmd/velocity`` in a session connected to the station's own listen endpoint
(Zenoh peers do not relay for each other with gossip off, so a session connected to the
simulator only would never see the station's commands).
"""

from __future__ import annotations

import time

from tests.fixtures import DEADMAN, Watch, open_page

B = 1


def test_deadman_and_stick_drive_forward_and_release_commands_zero_at_once(rig, browser, watch):
    page = open_page(browser, rig.url)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    assert watch.wait_for(lambda: watch.truth is not None)
    x0 = watch.truth.x
    # Stick up without the deadman: nothing is commanded.
    t_stick = time.time()
    page.evaluate("window.__setPad([0, -1, 0, 0], [])")
    page.wait_for_timeout(600)
    assert watch.since(t_stick) == []
    # Deadman held: full forward (default max vx 1.0 m/s).
    page.evaluate(f"window.__setPad([0, -1, 0, 0], [{DEADMAN}])")
    assert watch.wait_for(lambda: any(c.vx > 0.9 for _, c in watch.since(t_stick)), 15.0)
    page.get_by_text("deadman HELD").wait_for(timeout=15_000)
    page.wait_for_timeout(3000)
    x1 = watch.truth.x
    assert x1 - x0 > 1.0, f"robot moved {x1 - x0:.2f} m in 3 s at vx 1 m/s"
    assert not watch.truth.fallen
    # Release the deadman (stick still up): a zero command arrives within 0.3 s.
    t_release = page.evaluate("window.__setPad(null, [])") / 1000.0
    assert watch.wait_for(lambda: any(c.vx == 0.0 for _, c in watch.since(t_release)), 2.0)
    arrival = next(a for a, c in watch.since(t_release) if c.vx == 0.0)
    assert arrival - t_release < 0.3, f"zero command {1000 * (arrival - t_release):.0f} ms late"
    # ... and nothing but zero after it, though the stick is still up.
    page.wait_for_timeout(500)
    later = [c for a, c in watch.since(arrival + 0.001)]
    assert all(c.vx == 0.0 for c in later), later
    seqs = [c.seq for _, c in watch.since(t_stick)]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert all(abs(c.t_sent - a) < 0.2 for a, c in watch.since(t_stick))


def assert_stopped_by(watch: Watch, t: float) -> None:
    """By Unix time ``t`` the robot's newest command is a zero, and nothing else follows.
    (On a starved machine the page may go silent first: then the station's staleness zero
    reaches the robot before the event, and the event has nothing left to stop.)"""
    time.sleep(max(0.0, t - time.time()) + 0.5)
    upto = [(a, c) for a, c in watch.since(0.0) if a <= t]
    after = watch.since(t)
    seen = [(round(a - t, 3), c.vx) for a, c in watch.since(t - 1.0)]
    assert upto and upto[-1][1].vx == 0.0, f"no zero by the deadline: {seen}"
    assert all(c.vx == 0.0 for _, c in after), f"driving again: {seen}"


def test_a_hidden_tab_and_a_lost_pad_stop_commanding_at_once(rig, browser, watch):
    page = open_page(browser, rig.url)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    t0 = page.evaluate(f"window.__setPad([0, -0.6, 0, 0], [{DEADMAN}])") / 1000.0
    assert watch.wait_for(lambda: any(c.vx > 0.2 for _, c in watch.since(t0)), 15.0)
    t_hidden = page.evaluate(
        """() => {
            Object.defineProperty(document, "visibilityState", {value: "hidden",
                                                                configurable: true});
            document.dispatchEvent(new Event("visibilitychange"));
            return Date.now();
        }"""
    )
    t_hidden /= 1000.0
    assert_stopped_by(watch, t_hidden + 0.3)
    # Visible again, then the pad disappears (unplugged) while the deadman is held.
    page.evaluate(
        """() => {
            Object.defineProperty(document, "visibilityState", {value: "visible",
                                                                configurable: true});
            document.dispatchEvent(new Event("visibilitychange"));
        }"""
    )
    t1 = time.time()
    assert watch.wait_for(lambda: any(c.vx > 0.2 for _, c in watch.since(t1)), 15.0)
    t_lost = page.evaluate(
        """() => {
            Object.defineProperty(navigator, "getGamepads", {value: () => [null, null],
                                                              configurable: true});
            return Date.now();
        }"""
    )
    t_lost /= 1000.0
    assert_stopped_by(watch, t_lost + 0.3)
    page.get_by_text("Pad: no gamepad").wait_for(timeout=15_000)


def test_second_browser_cannot_command_until_it_takes_the_lease(rig, browser, watch):
    pilot = open_page(browser, rig.url)
    pilot.get_by_text("You are the pilot").wait_for(timeout=15_000)
    viewer = open_page(browser, rig.url)
    viewer.get_by_text("View only").first.wait_for(timeout=15_000)
    # The viewer holds its deadman and pushes forward: nothing reaches the robot.
    t0 = viewer.evaluate(f"window.__setPad([0, -1, 0, 0], [{DEADMAN}])") / 1000.0
    viewer.get_by_text("deadman HELD").wait_for(timeout=15_000)
    viewer.wait_for_timeout(1000)
    assert watch.since(t0) == []
    # Its on-screen controls are disabled too.
    assert viewer.get_by_label("Drive", exact=True).is_disabled()
    # A malformed frame and a NaN stick from the viewer: counted, the station carries on.
    viewer.evaluate(
        """() => window.__viserMutable.sendMessage(
               {type: "HopperInputMessage", data: "{not json"})"""
    )
    viewer.get_by_text("Bad input frames: 1").wait_for(timeout=15_000)
    # Fields viser does not know, and a number for the text: counted too, and the page
    # stays connected (its HUD keeps updating).
    viewer.evaluate(
        """() => window.__viserMutable.sendMessage(
               {type: "HopperInputMessage", data: 5, junk: [1, 2]})"""
    )
    viewer.get_by_text("Bad input frames: 2").wait_for(timeout=15_000)
    # Take control: the viewer's held pad now drives, and the old pilot is told.
    t_take = time.time()
    viewer.get_by_role("button", name="Take control").click()
    viewer.get_by_text("You are the pilot").wait_for(timeout=15_000)
    pilot.get_by_text("Control taken").wait_for(timeout=15_000)
    pilot.get_by_text("View only").first.wait_for(timeout=15_000)
    # Its deadman was already held when it took control: that does not drive off at once;
    # the deadman must be released and pressed again.
    viewer.wait_for_timeout(600)
    assert all(c.vx == 0.0 for _, c in watch.since(t_take))
    viewer.evaluate("window.__setPad(null, [])")
    viewer.get_by_text("deadman released").wait_for(timeout=15_000)
    viewer.evaluate(f"window.__setPad(null, [{DEADMAN}])")
    assert watch.wait_for(lambda: any(c.vx > 0.9 for _, c in watch.since(t_take)), 15.0)
    # The old pilot's pad no longer commands: its half stick never shows up. (A zero may:
    # the station's staleness stop, if this loaded machine starves the new pilot's page.)
    pilot.evaluate(f"window.__setPad([0, -0.5, 0, 0], [{DEADMAN}])")
    pilot.get_by_text("deadman HELD").first.wait_for(timeout=15_000)
    t_after = time.time()
    viewer.wait_for_timeout(500)
    assert {c.vx for _, c in watch.since(t_after)} <= {1.0, 0.0}
    assert any(c.vx == 1.0 for _, c in watch.since(t_after))
    # ... nor does a NaN from it (a bad frame, counted).
    pilot.evaluate(f"window.__setPad([0, NaN, 0, 0], [{DEADMAN}])")
    pilot.get_by_text("Bad input frames:").wait_for(timeout=15_000)
    # The new pilot closes its page: the lease frees and zero goes out at once.
    t_close = time.time()
    viewer.context.close()
    assert watch.wait_for(lambda: any(c.vx == 0.0 for _, c in watch.since(t_close)), 3.0)
    pilot.get_by_text("the pilot is nobody").first.wait_for(timeout=15_000)


def test_pad_b_held_estops_start_held_clears_and_keyboard_drives(rig, browser, watch):
    page = open_page(browser, rig.url)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    page.evaluate(f"window.__setPad([0, 0, 0, 0], [{B}])")  # B held: E-stop after 0.5 s
    page.get_by_text("E-stop: LATCHED").wait_for(timeout=15_000)
    page.evaluate("window.__setPad(null, [])")
    page.get_by_text("Last ack: accepted to estop").wait_for(timeout=15_000)
    page.evaluate("window.__setPad(null, [9])")  # Start held 1 s: clear
    page.get_by_text("E-stop: off").wait_for(timeout=15_000)
    page.evaluate("window.__setPad(null, [])")
    page.get_by_role("button", name="Hop", exact=True).click()
    page.get_by_text("Mode: hop").wait_for(timeout=15_000)
    # Keyboard: W held drives forward at half the max speed; releasing gives zero at once.
    t0 = time.time()
    page.keyboard.down("w")
    assert watch.wait_for(lambda: any(c.vx == 0.5 for _, c in watch.since(t0)), 15.0)
    t_up = time.time()
    page.keyboard.up("w")
    assert watch.wait_for(lambda: any(c.vx == 0.0 for _, c in watch.since(t_up)), 2.0)
    assert next(a for a, c in watch.since(t_up) if c.vx == 0.0) - t_up < 0.3
    # Space: hop in place, no deadman needed (a Stand first, so the Hop request shows).
    page.get_by_role("button", name="Stand", exact=True).click()
    page.get_by_text("Mode: stand").wait_for(timeout=15_000)
    page.keyboard.press(" ")
    page.get_by_text("Last ack: accepted to hop").wait_for(timeout=15_000)
    page.get_by_text("Mode: hop").wait_for(timeout=15_000)


def test_software_renderer_gets_a_render_budget_and_polls_the_pad_as_frames_start(
    rig, browser, watch
):
    # Headless Chromium here has no GPU: render.js must see SwiftShader, draw at half
    # resolution, hide viser's (image-less) background quad, and have gamepad.js read the pad
    # as each 3D frame starts, before the frame holds the main thread.
    page = open_page(browser, rig.url)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    page.wait_for_function(
        "window.__hopperRender && window.__hopperRender.backgroundMesh !== null", timeout=15_000
    )
    render = page.evaluate(
        "(() => { const r = window.__hopperRender; return {software: r.software,"
        " renderer: r.renderer, pixelRatio: r.pixelRatio,"
        " background: r.backgroundMesh.visible}; })()"
    )
    assert render["software"], render["renderer"]
    assert render["pixelRatio"] == 0.5
    assert render["background"] is False
    assert "software rendering" in page.locator("#hopper-pad-overlay").inner_text()
    # A change queued at a set time, as a real pad changes (the bench's latency origin).
    t0 = time.time()
    at = page.evaluate(
        f"window.__schedulePad([{{in_ms: 300, axes: [0, -1, 0, 0], pressed: [{DEADMAN}]}}])"
    )[0]
    assert watch.wait_for(lambda: any(c.vx > 0.9 for _, c in watch.since(t0)), 15.0)
    assert page.evaluate("window.__fakePad.timestamp + performance.timeOrigin") == at
    ticks = page.evaluate("window.__hopperGamepad.frameTicks")
    page.wait_for_timeout(1000)  # the robot hops: viser keeps drawing frames
    assert page.evaluate("window.__hopperGamepad.frameTicks") > ticks
