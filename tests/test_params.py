"""Live parameters (docs/parameters.md): one declaration per parameter from the parameter
dataclasses; the robot side answers every set with the value in force (clamped, refused
with the reason, or unchanged), only for the lease holder, and applies a change at its safe
point (in flight, never mid-stance), published as a ParamChanged; ``hopper param``."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import subprocess
import sys
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard import BrainParams, Phase, ShoveParams
from onboard.parameters import (
    PARAMETERS,
    Applies,
    ParamError,
    by_name,
    check_value,
    values_of,
    with_values,
)
from robot_link import (
    DecodeError,
    HopEvent,
    ParamSet,
    ParamSetAnswered,
    ParamStatus,
    decode,
    encode,
    from_json_dict,
    open_session,
    operator_side_config,
    to_json_dict,
)
from robot_link.lease_link import LeaseClient
from robot_link.params_link import ParamWatch, list_params, set_param
from robot_link.topics import Topics
from tests.helpers import free_port, hopper, stop_process_tree

# -- the declarations ----------------------------------------------------------------------


def test_each_parameter_is_declared_once_from_its_dataclass():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names)) and "shove.k_x" in names
    brain, shove = BrainParams(), ShoveParams()
    for p in PARAMETERS:
        owner = shove if p.group == "shove" else brain
        assert p.default == float(getattr(owner, p.name.split(".", 1)[1])), p.name
        assert p.minimum <= p.default <= p.maximum, p.name
        assert "section" in p.doc and len(p.doc) > 20, p.name
        assert p.applies is Applies.NEXT_FLIGHT
    k_x = by_name()["shove.k_x"]
    with pytest.raises(ParamError, match="not a finite number"):  # (the codec sends none)
        check_value(k_x, math.nan)
    assert k_x.unit == "rad/(m/s)" and k_x.doc.startswith("K_x, rad per m/s")
    assert math.isclose(k_x.default, math.radians(1.5))


def test_values_round_trip_through_brain_params():
    changed = with_values(BrainParams(), {"shove.k_x": 0.03, "brain.shove_enabled": 0.0})
    assert changed.shove.k_x == 0.03 and changed.shove_enabled is False
    assert changed.shove.k_e == ShoveParams().k_e  # the others untouched
    values = values_of(changed)
    assert values["shove.k_x"] == 0.03 and values["brain.shove_enabled"] == 0.0


# -- the robot side, in process --------------------------------------------------------------


@pytest.fixture
def holder(node_and_station):
    node, station = node_and_station
    lease = LeaseClient(station, "salto", name="tuner")
    assert lease.acquire() is not None and lease.held
    watch = ParamWatch(station, "salto")
    try:
        yield node, station, lease, watch
    finally:
        watch.close()
        lease.close()


def _brain(node):
    return node.sim.controller.brain.params


def test_a_set_is_answered_with_the_value_in_force_and_applied_in_flight(holder):
    node, station, lease, watch = holder
    phases = []
    binding = node.side.params.binding
    apply = binding.apply
    node.side.params.binding = dataclasses.replace(
        binding, apply=lambda changes: (phases.append(node.sim.controller.phase), apply(changes))
    )
    time.sleep(1.0)  # hopping in place
    answer = set_param(station, lease, "shove.k_x", 0.03, seq=1)
    assert answer is not None
    assert answer.status in (ParamStatus.PENDING, ParamStatus.APPLIED)
    assert answer.value == 0.03 and not answer.clamped
    event = watch.wait_changed("shove.k_x", 2.0)
    assert event is not None and event.new == 0.03 and event.by == "tuner"
    assert math.isclose(event.old, node.side.params.start_values["shove.k_x"])
    assert _brain(node).shove.k_x == 0.03
    assert phases == [Phase.FLIGHT]  # hopping: never mid-stance
    hops = station.declare_subscriber(Topics("salto").hop)
    hop = decode(hops.recv().payload.to_bytes(), HopEvent)  # the next touchdown's
    assert hop.params_version == 1  # the hop says which gains it ran with
    hops.undeclare()
    listing = list_params(station, "salto")
    row = next(p for p in listing["params"] if p["name"] == "shove.k_x")
    assert row["value"] == 0.03 and listing["version"] == 1

    again = set_param(station, lease, "shove.k_x", 0.03, seq=2)
    assert again.status is ParamStatus.UNCHANGED and "already in force" in again.reason

    high = set_param(station, lease, "shove.k_x", 1.0, seq=3)
    top = by_name()["shove.k_x"].maximum
    assert high.clamped and high.value == top and high.requested == 1.0
    assert "clamped to [0, 0.0872665]" in high.reason
    assert watch.wait_changed("shove.k_x", 0.0).new == 0.03  # the first event is kept
    deadline = time.monotonic() + 2.0
    while _brain(node).shove.k_x != top and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _brain(node).shove.k_x == top

    for name, value, why in (
        ("shove.nope", 1.0, "unknown parameter 'shove.nope'"),
        ("brain.shove_enabled", 0.5, "is a switch: 0 or 1"),
    ):
        refused = set_param(station, lease, name, value, seq=4)
        assert refused.status is ParamStatus.REFUSED and why in refused.reason, refused


def test_only_the_lease_holder_may_set(holder):
    node, station, lease, _ = holder
    other = LeaseClient(station, "salto", name="intruder")  # never granted: unsigned sets
    try:
        answer = set_param(station, other, "shove.k_x", 0.04, seq=1)
        assert answer.status is ParamStatus.REFUSED
        assert answer.reason.startswith("only the lease holder may set (piloted by tuner")
        # the holder's own signed set, replayed by someone who saw it, is refused too
        signed = lease.sign(ParamSet(seq=9, name="shove.k_x", value=0.05, sender="tuner"))
        topic = Topics("salto").params_set
        for _ in range(2):
            replies = list(station.get(topic, payload=encode(signed), timeout=2.0))
        assert any(r.ok is not None for r in replies)
        assert node.supervisor.lease.rejected_by_reason["replayed"] >= 1
        assert _brain(node).shove.k_x == 0.05  # the first one went through
        assert node.supervisor.lease.rejected_by_reason["not the current grant"] >= 1
    finally:
        other.close()


# -- hopper param, against hopper sim ----------------------------------------------------------


@pytest.fixture(scope="module")
def sim_endpoint():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen(
        [sys.executable, "-m", "hopper", "sim", "--listen", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        with open_session(operator_side_config(connect=endpoint)) as s:
            deadline = time.monotonic() + 30
            while list_params(s, "salto", timeout=0.5) is None:
                assert time.monotonic() < deadline and sim.poll() is None, "sim did not start"
        yield endpoint
    finally:
        stop_process_tree(sim)


def test_hopper_param_set_save_and_diff(sim_endpoint, tmp_path):
    connect = ("--connect", sim_endpoint)
    saved = tmp_path / "before.yaml"
    assert hopper("param", "save", str(saved), *connect).returncode == 0
    changed = hopper("param", "set", "shove.k_e", "0.25", *connect)
    assert changed.returncode == 0, changed.stderr
    assert changed.stdout.startswith("shove.k_e = 0.25: applied")
    diff = hopper("param", "diff", str(saved), *connect)
    assert diff.returncode == 0, diff.stderr
    assert diff.stdout.splitlines()[1:] == ["  shove.k_e: 0.25 -> 0.5 1"]
    assert diff.stdout.splitlines()[0].endswith(": 1 differ")
    listed = hopper("param", "list", "--changed", *connect).stdout.splitlines()
    assert [line.split()[1] for line in listed[1:]] == ["shove.k_e"]

    dry = hopper("param", "load", str(saved), "--dry-run", *connect)
    assert dry.returncode == 0 and "shove.k_e: 0.25 -> 0.5" in dry.stdout
    got = hopper("param", "get", "shove.k_e", *connect).stdout.split()
    assert got[:3] == ["*", "shove.k_e", "0.25"]  # changed since the robot side started
    load = hopper("param", "load", str(saved), *connect)
    assert load.returncode == 0, load.stderr
    assert "shove.k_e = 0.5: applied" in load.stdout
    assert (
        hopper("param", "diff", str(saved), *connect).stdout.splitlines()[0].endswith(": 0 differ")
    )

    bad = hopper("param", "set", "shove.k_e", "lots", *connect)
    assert bad.returncode == 2 and "'lots' is not a number" in bad.stderr
    unknown = hopper("param", "set", "shove.zzz", "1", *connect)
    assert unknown.returncode == 1 and "refused: unknown parameter 'shove.zzz'" in unknown.stderr


def test_hopper_param_set_while_another_client_pilots_is_exit_3(sim_endpoint):
    with open_session(operator_side_config(connect=sim_endpoint)) as s:
        pilot = LeaseClient(s, "salto", name="the pilot")
        try:
            assert pilot.acquire() is not None and pilot.held
            busy = hopper("param", "set", "shove.k_e", "0.3", "--connect", sim_endpoint)
            assert busy.returncode == 3, busy.stderr
            assert "use --take to take control" in busy.stderr
        finally:
            pilot.close()


def test_the_flight_log_keeps_the_start_values_and_every_change(holder, tmp_path):
    from flightlog import PARAMS_METADATA_NAME, Recorder, read_log, read_metadata
    from flightlog.report import review

    node, station, lease, watch = holder
    path = tmp_path / "tuning.mcap"
    recorder = Recorder(station, path, robot="salto", report=lambda line: None)
    try:
        deadline = time.monotonic() + 5
        while not recorder.status().info and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # the list is asked after the info
        assert set_param(station, lease, "shove.k_e", 0.25, seq=1) is not None
        assert watch.wait_changed("shove.k_e", 2.0) is not None
        high = set_param(station, lease, "shove.k_x", 1.0, seq=2)  # clamped to its range
        intruder = LeaseClient(station, "salto", name="intruder")  # never granted
        try:
            refused = set_param(station, intruder, "shove.k_e", 0.75, seq=7)
        finally:
            intruder.close()
        assert high is not None and high.clamped and refused is not None
        time.sleep(1.5)  # a chunk is written once its first message is a second old
    finally:
        recorder.close()
    start = read_metadata(path)[PARAMS_METADATA_NAME]
    assert float(start["shove.k_e"]) == node.side.params.start_values["shove.k_e"]
    assert start["version"] == "0" and len(start) == len(PARAMETERS) + 1
    changes = [m for m in read_log(path) if m.topic == "params/event"]
    top = by_name()["shove.k_x"].maximum
    assert [(m.data["name"], m.data["new"], m.data["by"]) for m in changes] == [
        ("shove.k_e", 0.25, "tuner"),
        ("shove.k_x", top, "tuner"),  # the clamped set; the refused one changed nothing
    ]
    # every set and its answer, on a channel of its own with its JSON schema, no secrets
    sets = [m for m in read_log(path) if m.topic == "params/answered"]
    assert [m.schema_name for m in sets] == ["ParamSetAnswered"] * 3
    assert [
        (m.data["sender"], m.data["name"], m.data["requested"], m.data["status"], m.data["value"])
        for m in sets
    ] == [
        ("tuner", "shove.k_e", 0.25, "applied", 0.25) if sets[0].data["status"] == "applied"
        else ("tuner", "shove.k_e", 0.25, "pending", 0.25),
        ("tuner", "shove.k_x", 1.0, high.status.name.lower(), high.value),
        ("intruder", "shove.k_e", 0.75, "refused", 0.25),
    ]  # fmt: skip
    assert sets[1].data["clamped"] and "clamped to [0, 0.0872665]" in sets[1].data["reason"]
    assert sets[2].data["reason"].startswith("only the lease holder may set (piloted by tuner")
    assert [m.data["command_seq"] for m in sets] == [1, 2, 7]
    for m in sets:
        assert not {"lease", "auth", "auth_seq"} & set(m.data), m.data
        assert lease.token not in {v for v in m.data.values() if isinstance(v, int)}
    with open(path, "rb") as f:
        from mcap.reader import make_reader

        schemas = {s.name: s for s in make_reader(f).get_summary().schemas.values()}
    assert schemas["ParamSetAnswered"].encoding == "jsonschema"
    assert '"requested"' in schemas["ParamSetAnswered"].data.decode()
    rv = review(read_log(path))
    assert rv.summary["param_changes"] == 2 and rv.summary["param_sets"] == 3
    assert [text for _, kind, text in rv.events if kind == "param"][0] == (
        "shove.k_e 0.5 -> 0.25 (by tuner)"
    )
    assert [text for _, kind, text in rv.events if kind == "set"] == [
        f"shove.k_e 0.25 asked by tuner (set #1): {sets[0].data['status']} 0.25",
        f"shove.k_x 1 asked by tuner (set #2): {high.status.name.lower()} 0.0872665, clamped "
        f"({high.reason})",
        f"shove.k_e 0.75 asked by intruder (set #7): refused ({refused.reason})",
    ]
    times = [t for t, kind, _ in rv.events if kind in ("set", "param")]
    assert times == sorted(times) and times[-1] < rv.summary["duration_s"] + 1e-9


# -- the flight log's record of each set, read back -------------------------------------------

_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner),
    max_leaves=8,
)
_ANSWERED = st.builds(
    ParamSetAnswered,
    seq=st.integers(0, 0xFFFFFFFF),
    t=st.floats(allow_nan=False, allow_infinity=False),
    sender=st.text(max_size=40),
    sent_unix=st.floats(allow_nan=False, allow_infinity=False),
    command_seq=st.integers(0, 0xFFFFFFFF),
    name=st.text(max_size=40),
    requested=st.floats(allow_nan=False, allow_infinity=False),
    status=st.sampled_from(list(ParamStatus)),
    value=st.floats(allow_nan=False, allow_infinity=False),
    clamped=st.booleans(),
    reason=st.text(max_size=60),
)


@settings(max_examples=300, deadline=None)
@given(msg=_ANSWERED)
def test_every_answered_set_reads_back_from_the_wire_and_the_log(msg):
    from flightlog._review import param_set_text

    assert decode(encode(msg), ParamSetAnswered) == msg
    logged = json.loads(json.dumps(to_json_dict(msg)))  # as the flight log stores it
    assert from_json_dict(ParamSetAnswered, logged) == msg
    text = param_set_text(logged)
    assert text.startswith(f"{msg.name or '?'} {msg.requested:.6g} asked by ")
    assert f"asked by {msg.sender or 'unnamed'} (set #{msg.command_seq}): " in text
    word = msg.status.name.lower()
    assert f": {word}" in text
    if msg.status is not ParamStatus.REFUSED:
        assert f": {word} {msg.value:.6g}" in text
    assert text.endswith(f"({msg.reason})" if msg.reason else text[-1])


@settings(max_examples=300, deadline=None)
@given(data=_JSON)
def test_a_logged_set_of_any_shape_reads_as_one_line(data):
    from flightlog._review import param_set_text

    assert isinstance(param_set_text(data), str)
    if isinstance(data, dict):
        assert isinstance(param_set_text({**data, "status": "applied", "value": data}), str)


@settings(max_examples=200, deadline=None)
@given(junk=st.binary(max_size=120))
def test_bytes_on_params_answered_raise_only_decode_errors(junk):
    with contextlib.suppress(DecodeError):
        decode(junk, ParamSetAnswered)
