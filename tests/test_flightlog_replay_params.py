"""``hopper replay`` shows the live parameters in force at its cursor (docs/parameters.md).

A real ``hopper sim`` is recorded by the real recorder (``hopper record``) while ``hopper
param set`` changes two gains; the log is replayed by ``hopper replay`` as its own process,
asked over Zenoh (``params/list`` at the cursor) and watched by a real station in headless
Chromium, whose Parameters folder lists the values at the replay's cursor, read only.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightlog import LIST_METADATA_NAME, PARAMS_METADATA_NAME, read_log, read_metadata
from flightlog._params_at import ParamsInLog
from robot_link import open_session, operator_side_config, zenoh_config
from robot_link.params_link import list_params
from tests.fixtures import open_page
from tests.helpers import free_port, hopper, start_station, stop_process_tree

HOPPER = [sys.executable, "-m", "hopper"]


@dataclass
class TunedLog:
    path: Path
    start_ns: int
    changes: list[tuple[int, dict]]
    """(log time ns, ParamChanged JSON) in file order."""
    start_values: dict[str, float]


@pytest.fixture(scope="module")
def tuned_log(tmp_path_factory) -> TunedLog:
    """A real simulator hopping in place, recorded by ``hopper record`` while ``hopper param
    set`` puts shove.k_e to 0.25 (after ~2.5 s) and then shove.k_x to 0.03 (2 s after the
    first set returned); the recording stops 2 s after the second."""
    path = tmp_path_factory.mktemp("log") / "tuned.mcap"
    ep = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen([*HOPPER, "sim", "--listen", ep], stdout=subprocess.DEVNULL)
    rec = None
    try:
        with open_session(operator_side_config(connect=ep)) as s:
            deadline = time.monotonic() + 30
            while list_params(s, "salto", timeout=0.5) is None:
                assert time.monotonic() < deadline and sim.poll() is None, "sim did not start"
        rec = subprocess.Popen(
            [*HOPPER, "record", "--connect", ep, "--out", str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert rec.stdout.readline().startswith("Recording: ")
        time.sleep(2.5)
        for name, value in (("shove.k_e", "0.25"), ("shove.k_x", "0.03")):
            done = hopper("param", "set", name, value, "--connect", ep)
            assert done.returncode == 0 and "applied" in done.stdout, done.stderr
            time.sleep(2.0)
        rec.send_signal(signal.SIGINT)  # Ctrl-C: the recorder finishes the file
        assert rec.wait(timeout=20) == 0
    finally:
        for p in (rec, sim):
            if p is not None:
                stop_process_tree(p)
    messages = list(read_log(path))
    changes = [(m.log_time_ns, m.data) for m in messages if m.topic == "params/event"]
    assert [(d["name"], d["new"]) for _, d in changes] == [("shove.k_e", 0.25), ("shove.k_x", 0.03)]
    start = read_metadata(path)[PARAMS_METADATA_NAME]
    values = {k: float(v) for k, v in start.items() if k != "version"}
    return TunedLog(path, min(m.log_time_ns for m in messages), changes, values)


def _value(listing: dict, name: str) -> float:
    return next(p["value"] for p in listing["params"] if p["name"] == name)


def test_the_log_knows_the_parameters_in_force_at_any_time(tuned_log):
    log = tuned_log
    whole = json.loads(read_metadata(log.path)[LIST_METADATA_NAME]["json"])
    assert {p["name"] for p in whole["params"]} == set(log.start_values)
    params = ParamsInLog.from_log(log.path, "salto")
    (t_e, _), (t_x, _) = log.changes
    before = params.at(t_e - 1)
    assert _value(before, "shove.k_e") == log.start_values["shove.k_e"] != 0.25
    assert before["version"] == 0 and before["replay"] == {"changes": 0}
    between = params.at(t_e)
    assert _value(between, "shove.k_e") == 0.25
    assert _value(between, "shove.k_x") == log.start_values["shove.k_x"]
    after = params.at(t_x)
    assert (_value(after, "shove.k_e"), _value(after, "shove.k_x"), after["version"]) == (
        0.25,
        0.03,
        2,
    )
    row = next(p for p in after["params"] if p["name"] == "shove.k_x")
    assert row["unit"] == "rad/(m/s)" and row["default"] == log.start_values["shove.k_x"]


# -- the fold, property-based -----------------------------------------------------------------

_NAMES = st.sampled_from(["shove.k_x", "shove.k_e", "brain.raibert_k"])
_FINITE = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    start=st.fixed_dictionaries({"shove.k_x": _FINITE, "shove.k_e": _FINITE}),
    events=st.lists(st.tuples(st.integers(0, 10**10), _NAMES, _FINITE), max_size=12),
    t=st.integers(-1, 10**10 + 1),
)
def test_the_values_at_a_time_are_the_start_with_every_change_up_to_it(start, events, t):
    meta = {PARAMS_METADATA_NAME: {k: repr(v) for k, v in start.items()} | {"version": "3"}}
    ordered = sorted(enumerate(events), key=lambda e: e[1][0])  # a stable sort, as the fold
    logged = [
        (ns, {"name": name, "new": new, "version": 4 + i})
        for i, (_, (ns, name, new)) in enumerate(ordered)
    ]
    params = ParamsInLog.from_parts(meta, list(reversed(logged)))  # file order does not matter
    got = params.at(t)
    want = dict(start)
    applied = [(ns, d) for ns, d in logged if ns <= t]
    for _, d in applied:
        if d["name"] in want:
            want[d["name"]] = d["new"]
    assert {p["name"]: p["value"] for p in got["params"]} == want
    assert got["version"] == (applied[-1][1]["version"] if applied else 3)
    assert got["replay"]["changes"] == len(applied)


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner),
    max_leaves=8,
)


@settings(max_examples=300, deadline=None)
@given(
    values=st.dictionaries(st.text(max_size=10), st.text(max_size=10), max_size=5),
    listing=st.text(max_size=30) | _JSON.map(json.dumps),
    events=st.lists(st.tuples(st.integers(0, 100), _JSON), max_size=6),
    t=st.integers(0, 100),
)
def test_any_metadata_and_events_fold_without_raising(values, listing, events, t):
    meta = {PARAMS_METADATA_NAME: values, LIST_METADATA_NAME: {"json": listing}}
    params = ParamsInLog.from_parts(meta, events)
    if params is not None:
        got = params.at(t)
        assert isinstance(got["version"], int) and isinstance(got["params"], list)


# -- hopper replay and the station -------------------------------------------------------------


def _control(session, cmd: dict) -> dict:
    for reply in session.get("hopper-replay/salto/control", payload=json.dumps(cmd), timeout=3):
        assert reply.ok is not None, reply.err.payload.to_bytes()
        return json.loads(reply.ok.payload.to_bytes())
    raise AssertionError(f"no reply to {cmd}")


def test_replay_answers_the_parameters_at_its_cursor_and_the_page_lists_them(tuned_log, browser):
    log = tuned_log
    ep, st_ep = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    replay = subprocess.Popen(
        [*HOPPER, "replay", str(log.path), "--listen", ep],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    station = None
    try:
        assert replay.stdout.readline().startswith("Replay: ")
        (t_e, _), (t_x, _) = log.changes
        s_e, s_x = ((t - log.start_ns) / 1e9 for t in (t_e, t_x))
        with open_session(zenoh_config(connect=[ep])) as s:
            _control(s, {"cmd": "pause"})
            for at, k_e, k_x, version in (
                (s_e - 0.5, log.start_values["shove.k_e"], log.start_values["shove.k_x"], 0),
                (s_e + 0.3, 0.25, log.start_values["shove.k_x"], 1),
                (s_x + 0.3, 0.25, 0.03, 2),
            ):
                status = _control(s, {"cmd": "seek", "t": at})
                assert status["params_version"] == version
                listing = list_params(s, "salto")
                assert "replay" in listing and listing["version"] == version
                assert (_value(listing, "shove.k_e"), _value(listing, "shove.k_x")) == (k_e, k_x)
            # hopper param reads it too; a replay takes no set (it has no params/set)
            got = hopper("param", "get", "shove.k_x", "--connect", ep)
            assert got.returncode == 0 and got.stdout.split()[:3] == ["*", "shove.k_x", "0.03"]

            station, url = start_station("--connect", ep, "--listen", st_ep, "--no-record")
            page = open_page(browser, url, pad=False)
            page.get_by_text("Parameters", exact=True).click()  # the folder starts collapsed
            page.get_by_text("At the replay's cursor").wait_for(timeout=15_000)
            page.get_by_text("shove.k_x * = 0.03").wait_for(timeout=10_000)
            assert page.get_by_text("shove.k_e * = 0.25").count() == 1
            no_input = 'xpath=//label[starts-with(normalize-space(.), "shove.k_x")]'
            assert page.locator(no_input).count() == 0  # read only: nothing to edit
            _control(s, {"cmd": "seek", "t": s_e - 0.5})  # back before both changes
            start_k_e = f"{log.start_values['shove.k_e']:.6g}"
            page.get_by_text(f"shove.k_e = {start_k_e} 1").wait_for(timeout=10_000)
            page.get_by_text("version 0, 0 recorded changes so far").wait_for(timeout=5_000)
            assert page.get_by_text("shove.k_x * = 0.03").count() == 0
    finally:
        for p in (station, replay):
            if p is not None:
                stop_process_tree(p)
