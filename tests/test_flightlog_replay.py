"""``hopper replay``: a flight log played back as a robot side, as real processes see it.

The log is recorded once for the module by the real recorder (``hopper record``) from a real
``hopper sim`` driven forward by ``hopper pub``; the replay runs as its own process on
loopback; ``hopper echo``, a Zenoh session made by robot_link's helpers, a real station and
headless Chromium watch it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from bisect import bisect_right
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from flightlog import LogWriter, read_log
from robot_link import (
    Ack,
    Answered,
    LeaseState,
    ModeCommand,
    ModeRequest,
    RobotState,
    VelocityCommand,
    decode,
    open_session,
    zenoh_config,
)
from tests.fixtures import open_page
from tests.helpers import free_port, hopper, start_station, stop_process_tree

HOPPER = [sys.executable, "-m", "hopper"]
RECORD_S = 4.0


@dataclass
class Log:
    """A recorded flight log and its states as the file has them."""

    path: Path
    start_ns: int
    states: list[tuple[int, dict]]
    """(log time ns, RobotState JSON) in file order."""

    def state_at(self, t_s: float) -> dict:
        """The newest state at or before T_S seconds into the log."""
        times = [t for t, _ in self.states]
        i = bisect_right(times, self.start_ns + round(t_s * 1e9)) - 1
        return self.states[max(i, 0)][1]

    @property
    def recorded_rate_hz(self) -> float:
        span = (self.states[-1][0] - self.states[0][0]) / 1e9
        return (len(self.states) - 1) / span


def _read(path: Path) -> Log:
    messages = list(read_log(path))
    states = [(m.log_time_ns, m.data) for m in messages if m.key == "hopper/salto/state"]
    return Log(path, min(m.log_time_ns for m in messages), states)


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory) -> Log:
    """RECORD_S seconds of a real simulator driven at vx 0.5 m/s, by the real recorder."""
    path = tmp_path_factory.mktemp("log") / "flight.mcap"
    ep = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen([*HOPPER, "sim", "--listen", ep], stdout=subprocess.PIPE, text=True)
    pub = None
    try:
        assert sim.stdout.readline().startswith("Simulator:")
        pub = subprocess.Popen(
            [*HOPPER, "pub", "hopper/salto/cmd/velocity", '{"vx": 0.5}']
            + ["--rate", "20", "--duration", str(RECORD_S + 3), "--connect", ep],
            stderr=subprocess.DEVNULL,
        )
        rec = hopper("record", "--connect", ep, "--duration", str(RECORD_S), "--out", str(path))
        assert rec.returncode == 0, rec.stderr
    finally:
        for p in (pub, sim):
            if p is not None:
                stop_process_tree(p)
    log = _read(path)
    assert len(log.states) > 150 * RECORD_S * 0.8
    assert abs(log.states[-1][1]["x"] - log.states[0][1]["x"]) > 0.3  # it moved
    return log


@dataclass
class Replay:
    proc: subprocess.Popen
    endpoint: str
    banner: str


@pytest.fixture
def replay_of(request) -> Iterator:
    """``replay_of(path, *options)`` starts ``hopper replay`` on a free endpoint."""
    started: list[subprocess.Popen] = []

    def start(path: Path, *options: str) -> Replay:
        ep = f"tcp/127.0.0.1:{free_port()}"
        proc = subprocess.Popen(
            [*HOPPER, "replay", str(path), "--listen", ep, *options],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        started.append(proc)
        banner = proc.stdout.readline()
        assert banner.startswith("Replay: "), proc.stderr.read()
        return Replay(proc, ep, banner)

    yield start
    for p in started:
        stop_process_tree(p)


class Control:
    """A session beside the station: the replay's control queryable and its states."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.states: list[tuple[float, RobotState]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber("hopper/salto/state", self._on_state)

    def _on_state(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.states.append((time.monotonic(), decode(sample.payload.to_bytes())))

    def since(self, t: float) -> list[RobotState]:
        with self._lock:
            return [s for a, s in self.states if a >= t]

    def command(self, cmd: dict) -> tuple[bool, dict]:
        """(ok, reply JSON) of one control query."""
        for reply in self.session.get(
            "hopper-replay/salto/control", payload=json.dumps(cmd), timeout=3.0
        ):
            if reply.ok is not None:
                return True, json.loads(reply.ok.payload.to_bytes())
            return False, json.loads(reply.err.payload.to_bytes())
        raise AssertionError(f"no reply to {cmd}")


@pytest.fixture
def control_of() -> Iterator:
    sessions = []

    def connect(endpoint: str) -> Control:
        cm = open_session(zenoh_config(connect=[endpoint]))
        session = cm.__enter__()
        sessions.append(cm)
        c = Control(session)
        deadline = time.monotonic() + 10
        while not c.since(0.0) and time.monotonic() < deadline:
            time.sleep(0.05)
        return c

    yield connect
    for cm in sessions:
        cm.__exit__(None, None, None)


def wait_until(cond, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


def test_replay_drives_hopper_echo_in_the_recorded_order_at_the_recorded_rate(
    flight_log, replay_of
):
    log = flight_log
    replay = replay_of(log.path)
    assert "robot 'salto'" in replay.banner and "state" in replay.banner
    echo = subprocess.Popen(
        [*HOPPER, "echo", "hopper/salto/state", "--json", "--count", "300"]
        + ["--connect", replay.endpoint, "--timeout", "20"],
        stdout=subprocess.PIPE,
        text=True,
    )
    got: list[tuple[float, dict]] = []
    for line in echo.stdout:
        got.append((time.monotonic(), json.loads(line)))
    assert echo.wait(timeout=10) == 0
    assert len(got) == 300
    # The recorded states, one after the other as in the file: no gap, no repeat, same values.
    seqs = [s["seq"] for _, s in log.states]
    first = seqs.index(got[0][1]["seq"])
    for i, (_, state) in enumerate(got):
        assert state == log.states[first + i][1]
    # At the recorded pace (the first ~1 s may be the backlog of a late connection).
    tail = got[100:]
    rate = (len(tail) - 1) / (tail[-1][0] - tail[0][0])
    assert rate == pytest.approx(log.recorded_rate_hz, rel=0.2), (rate, log.recorded_rate_hz)


def test_info_says_replay_and_control_pauses_seeks_speeds_and_loops(
    flight_log, replay_of, control_of
):
    log = flight_log
    replay = replay_of(log.path, "--loop")
    out = hopper("echo", "hopper/salto/info", "--json", "--connect", replay.endpoint)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["kind"] == "replay"
    assert info["replay"]["file"] == str(log.path)
    assert info["replay"]["duration_s"] == pytest.approx(RECORD_S, abs=0.3)
    assert info["replay"]["recorded_kind"] == "simulator"
    assert info["terrain"] and info["has_truth"] is True  # the recorded description

    c = control_of(replay.endpoint)
    ok, status = c.command({"cmd": "pause"})
    assert ok and status["playing"] is False and status["loop"] is True
    time.sleep(0.3)
    t0 = time.monotonic()
    time.sleep(0.5)
    assert c.since(t0) == []  # paused: nothing

    # A seek while paused: the state the log had then, once, at once.
    t0 = time.monotonic()
    ok, status = c.command({"cmd": "seek", "t": 2.0})
    assert ok and status["t"] == pytest.approx(2.0)
    assert wait_until(lambda: c.since(t0), 2.0)
    time.sleep(0.3)
    (state,) = c.since(t0)
    want = log.state_at(2.0)
    assert (state.seq, state.t, state.x) == (want["seq"], want["t"], pytest.approx(want["x"]))

    # Playing on at double speed: from there, twice the recorded rate.
    ok, status = c.command({"cmd": "speed", "speed": 2})
    assert ok and status["speed"] == 2.0 and status["playing"] is False
    t0 = time.monotonic()
    ok, status = c.command({"cmd": "play"})
    assert ok and status["playing"] is True
    time.sleep(0.8)
    played = c.since(t0)
    assert played[0].seq == want["seq"] + 1
    assert [s.seq for s in played] == list(range(played[0].seq, played[0].seq + len(played)))
    assert len(played) / 0.8 == pytest.approx(2 * log.recorded_rate_hz, rel=0.25)

    # --loop: past the end it starts again from the first state.
    c.command({"cmd": "seek", "t": info["replay"]["duration_s"] - 0.3})
    t0 = time.monotonic()
    assert wait_until(lambda: any(s.seq == log.states[0][1]["seq"] for s in c.since(t0)), 3)

    ok, err = c.command({"cmd": "speed", "speed": -1})
    assert not ok and "speed must be" in err["error"]
    ok, err = c.command({"cmd": "rewind"})
    assert not ok and "unknown command" in err["error"]


def test_the_replay_keys_stay_outside_the_robots_keys_and_no_command_is_replayed(
    tmp_path, replay_of, control_of
):
    """A log that holds commands and the pilot lease too: only the robot's telemetry and
    the answers to mode commands come back (no command, no lease state, no lease grant);
    ``hopper echo`` of ``hopper/salto/**`` and the recorder meet nothing they cannot
    decode."""
    path = tmp_path / "with-commands.mcap"
    t0 = time.time_ns()
    with path.open("wb") as f:
        w = LogWriter(f, robot="salto", recorder="test", start_ns=t0)
        w.write_info({"robot": "salto", "kind": "simulator", "terrain": []}, t0)
        for i in range(300):  # 3 s at 100 Hz
            ns = t0 + i * 10_000_000
            w.write_message("hopper/salto/state", RobotState(seq=i + 1, t=i / 100, x=i / 1000), ns)
            vel = VelocityCommand(seq=i + 1, t_sent=ns / 1e9, vx=0.5)
            w.write_message("hopper/salto/cmd/velocity", vel, ns + 1)
            if i % 25 == 0:  # every 0.25 s: a mode Ack, a lease grant, the lease state
                n = i // 25 + 1
                w.write_message("hopper/salto/ack", Ack(seq=2 * n, command_seq=n), ns + 2)
                grant = Ack(seq=2 * n + 1, answers=Answered.LEASE, client="me", lease=7)
                w.write_message("hopper/salto/ack", grant, ns + 3)
                lease = LeaseState(seq=n, t=i / 100, holder="me", holder_name="a station")
                w.write_message("hopper/salto/lease", lease, ns + 4)
        mode = ModeCommand(seq=1, t_sent=t0 / 1e9, mode=ModeRequest.HOP)
        w.write_message("hopper/salto/cmd/mode", mode, t0 + 5)
        w.finish(end_ns=t0 + 3_000_000_000)
    replay = replay_of(path, "--loop")
    assert "(ack, state)" in replay.banner
    # The recorded pilot is not republished as a lease, but the status names it.
    ok, status = control_of(replay.endpoint).command({"cmd": "status"})
    assert ok and status["pilot"] == "a station", status
    echo = subprocess.Popen(
        [*HOPPER, "echo", "hopper/salto/**", "--count", "60", "--timeout", "15"]
        + ["--connect", replay.endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    rec_path = tmp_path / "re-recorded.mcap"
    rec = hopper(
        "record", "--connect", replay.endpoint, "--duration", "1.5", "--out", str(rec_path)
    )
    out, err = echo.communicate(timeout=20)
    assert echo.returncode == 0, err
    assert err == ""  # nothing undecodable
    assert {line.split()[0] for line in out.splitlines()} <= {"RobotState", "Ack"}
    assert rec.returncode == 0, rec.stderr
    messages = list(read_log(rec_path))
    assert {m.key for m in messages} == {
        "hopper/salto/state",
        "hopper/salto/ack",
        "hopper/salto/info",
    }
    assert {m.data["answers"] for m in messages if m.key == "hopper/salto/ack"} == {"mode"}
    info = next(m.data for m in messages if m.key == "hopper/salto/info")
    assert info["kind"] == "replay"


def test_a_missing_or_damaged_file_is_one_line_and_exit_2(flight_log, tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flight_log.path.read_bytes()[:20_000])  # a killed recorder's file
    cases = {
        tmp_path / "nope.mcap": "no such file",
        text: "not an MCAP file",
        empty: "empty file",
        cut: "hopper record --repair",
    }
    for path, words in cases.items():
        out = hopper("replay", str(path), "--listen", f"tcp/127.0.0.1:{free_port()}")
        assert out.returncode == 2, (path, out.stderr)
        assert out.stdout == ""
        lines = out.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("hopper replay: error: "), out.stderr
        assert words in lines[0]
    out = hopper("replay", str(flight_log.path), "--start", "99")
    assert out.returncode == 2 and "outside the log" in out.stderr


def test_a_replay_refuses_to_pose_as_a_live_robot(flight_log):
    """Invariant 5: beside a live robot of the same name (a simulator listening, the replay
    connecting to it) the replay refuses in one line, exit 2; and a station's link that hears
    a replay and a live robot answer ``info`` takes the live one's (not read-only)."""
    from groundstation._link import RobotLink

    ep = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen([*HOPPER, "sim", "--listen", ep], stdout=subprocess.PIPE, text=True)
    try:
        assert sim.stdout.readline().startswith("Simulator:")
        out = hopper("replay", str(flight_log.path), "--connect", ep, "--listen",
                     f"tcp/127.0.0.1:{free_port()}")  # fmt: skip
        assert out.returncode == 2, out
        assert "a live robot side named 'salto' is on this bus" in out.stderr
        # a station that hears both a replay's info and the live robot's (a replay that came
        # first on a bus of its own): the live one's wins, nothing is disabled
        other_ep = f"tcp/127.0.0.1:{free_port()}"
        with open_session(zenoh_config(listen=[other_ep])) as other:
            replay_info = json.dumps({"robot": "salto", "kind": "replay"})
            q = other.declare_queryable(
                "hopper/salto/info", lambda query: query.reply(query.key_expr, replay_info)
            )
            with (
                open_session(zenoh_config(connect=[ep, other_ep])) as both,
                open_session(zenoh_config(connect=[other_ep])) as replay_only,
            ):
                link, alone = RobotLink(both, "salto"), RobotLink(replay_only, "salto")
                try:
                    assert wait_until(lambda: link.fetch_info() is not None)
                    every = {"consolidation": zenoh.ConsolidationMode.NONE}
                    assert wait_until(
                        lambda: len(list(both.get("hopper/salto/info", **every))) == 2
                    )
                    assert link.fetch_info()["kind"] == "simulator" and not link.read_only
                    assert alone.fetch_info()["kind"] == "replay" and alone.read_only
                finally:
                    link.close()
                    alone.close()
            q.undeclare()
    finally:
        stop_process_tree(sim)


def test_the_station_shows_a_replay_commands_nothing_and_its_scrubber_moves_the_robot(
    flight_log,
    replay_of,
    control_of,
    browser,
):
    log = flight_log
    replay = replay_of(log.path, "--loop")
    st_ep = f"tcp/127.0.0.1:{free_port()}"
    station, url = start_station("--connect", replay.endpoint, "--listen", st_ep, "--no-record")
    commands: list[str] = []
    try:
        with open_session(zenoh_config(connect=[st_ep])) as watch:
            # The robot's commands (the station's lease requests, cmd/lease, are not: a
            # replay answers none, so no browser becomes the pilot).
            for key in ("velocity", "mode", "footholds"):
                watch.declare_subscriber(
                    f"hopper/salto/cmd/{key}", lambda s: commands.append(str(s.key_expr))
                )
            page = open_page(browser, url)
            banner = page.locator("#hopper-replay-banner")
            banner.wait_for(timeout=15_000)
            assert banner.inner_text().startswith("REPLAY")
            assert "flight.mcap" in banner.inner_text()
            # ... and over the 3D view, where the operator looks (no NOT PILOT there: nobody
            # pilots a recording).
            page.locator("#hopper-banner [data-title='REPLAY']").wait_for(timeout=15_000)
            assert page.locator("#hopper-banner [data-title]").count() == 1
            page.get_by_text("Replay: a recording plays").wait_for(timeout=15_000)
            # Nobody pilots a replay; the HUD names who did in the recording (hopper pub).
            page.get_by_text("Pilot: none (a replay); in the recording: pub@").wait_for(
                timeout=15_000
            )
            for name in ("E-STOP", "Clear E-stop", "Stand", "Hop", "Land", "Send footholds"):
                assert page.get_by_role("button", name=name, exact=True).is_disabled(), name
            assert page.get_by_label("Drive", exact=True).is_disabled()
            # The pad (deadman and stick), the keys that drive (W) and latch the E-stop (Esc)
            # send nothing either: the station refuses, whatever the page does.
            page.evaluate("window.__setPad([0, -0.8, 0, 0], [4])")
            page.wait_for_timeout(600)
            page.evaluate("window.__setPad([0, 0, 0, 0], [])")
            page.keyboard.down("w")
            page.wait_for_timeout(600)
            page.keyboard.up("w")
            page.keyboard.press("Escape")
            page.wait_for_timeout(400)
            assert commands == []

            c = control_of(replay.endpoint)
            page.get_by_role("button", name="Pause", exact=True).click()
            page.get_by_text("paused").wait_for(timeout=5_000)
            label = page.locator("label", has_text="Replay time (s)")
            slider = page.locator(f"[id='{label.get_attribute('for')}']")
            box = slider.locator(".mantine-Slider-track").bounding_box()
            for wanted in (0.25, 0.75):
                # a click on the slider's current value changes nothing (no seek, no state):
                # the pause may have come at any time of the looping recording, so move away
                ok, status = c.command({"cmd": "status"})
                paused = status["t"] / RECORD_S
                fraction = wanted if abs(wanted - paused) > 0.1 else wanted + 0.15
                t0 = time.monotonic()
                page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)
                assert wait_until(lambda t0=t0: c.since(t0), 5.0), "no state after the seek"
                time.sleep(0.3)
                ok, status = c.command({"cmd": "status"})
                assert status["t"] == pytest.approx(fraction * RECORD_S, abs=0.4)
                want = log.state_at(status["t"])
                got = c.since(t0)[-1]
                assert (got.seq, got.t) == (want["seq"], want["t"])
                assert got.x == pytest.approx(want["x"])
                # The HUD and the drawn robot are there too.
                page.get_by_text(f"x: {want['x']:.2f} m,").wait_for(timeout=5_000)
                drawn = page.evaluate(
                    "() => window.__viserMutable.nodeRefFromName['/robot'].position.x"
                )
                assert drawn == pytest.approx(want["x"], abs=0.03)
            assert commands == []
    finally:
        stop_process_tree(station)
