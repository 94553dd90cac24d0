"""A leap beyond the envelope in real headless Chromium: the station marks it unreachable,
says why, and sends no leap (the robot side's own refusal: tests/test_leap_envelope.py)."""

from __future__ import annotations

import threading

import zenoh

from robot_link import ModeCommand, ModeRequest, Topics, decode, open_session, zenoh_config
from tests.fixtures import click_world, fit_scene, open_page


def test_a_leap_beyond_the_envelope_is_marked_unreachable_and_not_sent(rig, browser, watch):
    modes: list[ModeRequest] = []
    lock = threading.Lock()

    def on_mode(sample: zenoh.Sample) -> None:
        with lock:
            modes.append(decode(sample.payload.to_bytes(), ModeCommand).mode)

    with open_session(zenoh_config(connect=[rig.sim_endpoint, rig.station_endpoint])) as session:
        sub = session.declare_subscriber(Topics("salto").cmd_mode, on_mode)
        page = open_page(browser, rig.url, pad=False, width=1280, height=700)
        page.get_by_text("You are the pilot").wait_for(timeout=15_000)
        page.wait_for_function(
            """() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()
                     && window.__viserSceneTree
                     && "/terrain/0" in window.__viserSceneTree.getState()""",
            timeout=30_000,
        )
        page.get_by_role("button", name="Stand", exact=True).click()
        assert watch.wait_for(lambda: ModeRequest.STAND in modes, 10.0)
        # standing: the first foothold is a leap, 0.95 m ahead on the floor
        assert watch.wait_for(lambda: watch.truth is not None and watch.truth.in_stance, 10.0)
        page.wait_for_timeout(1500)
        fit_scene(page)  # a still camera: the following one would move between aim and click
        click_world(page, (0.95, 0.0, 0.0))
        page.get_by_text("(1) leap, x 0.9").wait_for(timeout=30_000)
        page.get_by_text("UNREACHABLE").wait_for(timeout=15_000)
        page.get_by_text("too far for a leap").wait_for(timeout=5_000)
        page.get_by_role("button", name="Leap", exact=True).click()
        page.get_by_text("Leap not sent: unreachable").wait_for(timeout=10_000)
        page.wait_for_timeout(500)
        with lock:
            assert ModeRequest.LEAP not in modes, modes
        assert not watch.truth.fallen
        sub.undeclare()
