"""The page's Parameters folder (docs/parameters.md) in a real headless Chromium: the pilot
changes a SHOVE gain while the robot hops, the page shows the robot's answer, every page
follows, the hops carry the new parameter version, and ``hopper param diff`` against a file
saved before lists exactly that change."""

from __future__ import annotations

import time

from tests.fixtures import open_page
from tests.helpers import hopper


def _number(page, label: str):
    return page.locator(
        f'xpath=//label[starts-with(normalize-space(.), "{label}")]'
        '/following::input[@inputmode="decimal"][1]'
    )


def test_the_pilot_sets_a_gain_from_the_page_and_sees_the_robot_apply_it(rig, browser, watch,
                                                                         tmp_path):  # fmt: skip
    connect = ("--connect", rig.sim_endpoint)
    saved = tmp_path / "before.yaml"
    assert hopper("param", "save", str(saved), *connect).returncode == 0
    page = open_page(browser, rig.url, pad=False)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    watcher = open_page(browser, rig.url, pad=False)
    for p in (page, watcher):
        p.get_by_text("Parameters", exact=True).click()  # the folder starts collapsed
        _number(p, "shove.k_x").wait_for(timeout=15_000)
    assert _number(watcher, "shove.k_x").is_disabled()  # watchers see, do not set
    assert not _number(page, "shove.k_x").is_disabled()

    k_x = _number(page, "shove.k_x")
    k_x.fill("0.03")
    k_x.press("Enter")
    t_set = time.time()
    page.get_by_text("shove.k_x = 0.03: applied at t=").wait_for(timeout=10_000)
    # the other page follows the change, and marks it changed since the robot started
    watcher.locator('xpath=//label[normalize-space(.)="shove.k_x *"]').wait_for(timeout=10_000)
    assert float(_number(watcher, "shove.k_x").input_value()) == 0.03

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the next hops ran with the new gains
        versions = [h.params_version for h in watch.hops if h.t > 0]
        if versions and versions[-1] >= 1:
            break
        time.sleep(0.1)
    assert versions[-1] == 1, versions[-5:]
    # the hop timeline marks the first hop with the new gains (P), on every page
    for p in (page, watcher):
        p.locator(".hopper-hop", has_text="P").first.wait_for(timeout=10_000)
    assert time.time() - t_set < 10
    diff = hopper("param", "diff", str(saved), *connect).stdout.splitlines()
    assert diff[0].endswith(": 1 differ") and diff[1].startswith("  shove.k_x: 0.03 -> ")

    # out of range: the page's input stops at the range's end (the robot side's own clamp,
    # for other clients, is tests/test_params.py's), and that is what the robot applies
    k_x.fill("1")
    k_x.press("Enter")
    page.get_by_text("shove.k_x = 0.0872665: applied").wait_for(timeout=10_000)
    assert float(k_x.input_value()) == 0.0872665
