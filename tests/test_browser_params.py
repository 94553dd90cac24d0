"""The page's Parameters folder (docs/parameters.md) in a real headless Chromium: the pilot
changes a SHOVE gain while the robot hops, the page shows the robot's answer, every page
follows, the hops carry the new parameter version, the station's flight log holds the set
and its answer, and ``hopper param diff`` against a file saved before lists exactly that
change."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot_link import open_session, operator_side_config, zenoh_config
from robot_link.params_link import list_params
from tests.fixtures import Rig, Watch, open_page, start_rig
from tests.helpers import hopper, stop_process_tree


@pytest.fixture
def recorded(tmp_path) -> Iterator[tuple[Rig, Watch, Path]]:
    """The shared rig (`hopper sim` + `hopper station`), its station recording into a folder
    of the test's own, and the robot side's view of it: (rig, watch, log folder)."""
    logs = tmp_path / "logs"
    rig, procs = start_rig(station_args=("--record", str(logs)))
    try:
        cfg = zenoh_config(connect=[rig.sim_endpoint, rig.station_endpoint])
        with open_session(cfg) as session:
            watch = Watch(session)
            try:
                yield rig, watch, logs
            finally:
                watch.close()
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


def _number(page, label: str):
    return page.locator(
        f'xpath=//label[starts-with(normalize-space(.), "{label}")]'
        '/following::input[@inputmode="decimal"][1]'
    )


def test_the_pilot_sets_a_gain_from_the_page_and_sees_the_robot_apply_it(recorded, browser,
                                                                         tmp_path):  # fmt: skip
    from flightlog import read_log
    from flightlog.report import review
    from onboard.parameters import by_name

    rig, watch, logs = recorded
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
    assert len(diff) == 2, diff  # exactly that change
    assert diff[0].endswith(": 1 differ") and diff[1].startswith("  shove.k_x: 0.03 -> ")

    # out of range: the page's input stops at the range's end (the robot side's own clamp,
    # for other clients, is tests/test_params.py's), and that is what the robot applies
    k_x.fill("1")
    k_x.press("Enter")
    page.get_by_text("shove.k_x = 0.0872665: applied").wait_for(timeout=10_000)
    assert float(k_x.input_value()) == 0.0872665

    # the station's flight log holds both sets with the robot's answers, and the changes
    stop_process_tree(rig.station)  # Ctrl-C: the station finishes its log
    (log,) = logs.glob("*.mcap")
    messages = list(read_log(log))
    sets = [m.data for m in messages if m.topic == "params/answered"]
    changes = [m.data for m in messages if m.topic == "params/event"]
    holders = {m.data["holder_name"] for m in messages if m.topic == "lease"} - {""}
    top = by_name()["shove.k_x"].maximum  # the page sent 1; the robot clamped it
    assert [(d["name"], d["requested"], d["value"], d["clamped"]) for d in sets] == [
        ("shove.k_x", 0.03, 0.03, False),
        ("shove.k_x", 1.0, top, True),
    ]
    assert {d["status"] for d in sets} <= {"pending", "applied"}  # hopping: mostly pending
    assert "clamped to [0, 0.0872665] rad/(m/s)" in sets[1]["reason"]
    assert [(d["old"], d["new"]) for d in changes][1:] == [(0.03, top)]
    assert changes[0]["new"] == 0.03 and len(changes) == 2
    assert len(holders) == 1 and {d["sender"] for d in sets} == holders  # the pilot's page
    assert {d["by"] for d in changes} == holders
    rv = review(messages)
    assert rv.summary["param_sets"] == 2 and rv.summary["param_changes"] == 2
    lines = [(t, text) for t, kind, text in rv.events if kind == "set"]
    assert [text.split(" asked by ")[0] for _, text in lines] == ["shove.k_x 0.03", "shove.k_x 1"]
    assert (
        lines[1][1]
        .split(": ", 1)[1]
        .startswith(f"{sets[1]['status']} 0.0872665, clamped (clamped to")
    )
    set_t = [t for t, _ in lines]
    changed_t = [t for t, kind, _ in rv.events if kind == "param"]
    assert set_t[0] <= changed_t[0] <= set_t[1] <= changed_t[1]  # each set before its change
    assert changed_t[0] - set_t[0] < 1.0  # applied at the next flight phase


def test_the_page_saves_loads_and_resets_with_the_diff_shown_before_applying(rig, browser):
    with contextlib.ExitStack() as stack:
        _save_load_reset(rig, browser, stack)


def _save_load_reset(rig, browser, stack: contextlib.ExitStack) -> None:
    from robot_link.param_file import parse_param_file

    connect = ("--connect", rig.sim_endpoint)
    page = open_page(browser, rig.url, pad=False)
    page.get_by_text("You are the pilot").wait_for(timeout=15_000)
    page.get_by_text("Parameters", exact=True).click()
    _number(page, "shove.k_e").wait_for(timeout=15_000)

    session = stack.enter_context(open_session(operator_side_config(connect=rig.sim_endpoint)))

    def robot(name: str) -> float:
        """The value in force, every digit (the robot's params/list)."""
        listing = list_params(session, "salto")
        return next(p["value"] for p in listing["params"] if p["name"] == name)

    start_e, start_x = robot("shove.k_e"), robot("shove.k_x")
    with page.expect_download() as download:
        page.get_by_role("button", name="Save to file").click()
    saved = Path(download.value.path())
    assert download.value.suggested_filename == "salto-params.yaml"
    values = parse_param_file(saved.read_text())
    assert values["shove.k_e"] == start_e and values["shove.k_x"] == start_x and len(values) > 5
    assert (
        hopper("param", "diff", str(saved), *connect).stdout.splitlines()[0].endswith(": 0 differ")
    )

    k_e = _number(page, "shove.k_e")
    k_e.fill("0.25")
    k_e.press("Enter")
    page.get_by_text("shove.k_e = 0.25: applied at t=").wait_for(timeout=10_000)

    # load the saved file: the diff first, nothing sent until Apply
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Load file").click()
    chooser.value.set_files(str(saved))
    page.get_by_text(f"{saved.name} against the robot: 1 change").wait_for(timeout=10_000)
    assert page.get_by_text(f"shove.k_e: 0.25 -> {start_e:.6g} 1").count() == 1
    time.sleep(1.0)
    assert robot("shove.k_e") == 0.25  # shown, not applied
    page.get_by_role("button", name="Apply", exact=True).click()
    page.get_by_text(f"shove.k_e = {start_e:.6g}: applied at t=").wait_for(timeout=10_000)
    assert float(k_e.input_value()) == start_e and robot("shove.k_e") == start_e

    # reset to the start values: the diff, Cancel sends nothing, Apply puts them back
    k_x = _number(page, "shove.k_x")
    k_x.fill("0.03")
    k_x.press("Enter")
    page.get_by_text("shove.k_x = 0.03: applied at t=").wait_for(timeout=10_000)
    reset = page.get_by_role("button", name="Reset to start values")
    reset.click()
    page.get_by_text("Reset to the start values: 1 change").wait_for(timeout=10_000)
    assert page.get_by_text(f"shove.k_x: 0.03 -> {start_x:.6g} rad/(m/s)").count() == 1
    page.get_by_role("button", name="Cancel", exact=True).click()
    page.get_by_text("Reset to the start values").wait_for(state="detached", timeout=10_000)
    assert robot("shove.k_x") == 0.03
    reset.click()
    page.get_by_role("button", name="Apply", exact=True).click()
    page.get_by_text(f"shove.k_x = {start_x:.6g}: applied at t=").wait_for(timeout=10_000)
    changed = hopper("param", "list", "--changed", *connect).stdout.splitlines()
    assert changed[0].startswith("salto: 0 parameters") and len(changed) == 1
