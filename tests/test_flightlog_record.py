"""The flight recorder, with real parts: a `hopper demo`, `hopper record` and `hopper station`
subprocesses on loopback, a SIGKILL, a file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes
fail with EFBIG) and a folder that cannot be made.

One demo session serves the slow tests (module fixture ``session``, about 75 s): while a
velocity command is published at 20 Hz for 60 s, one `hopper record` records it all, a second
is SIGKILLed 15 s in, a third runs under a 64 kB file-size limit; then two stations with a
log they cannot write keep serving their page.
"""

from __future__ import annotations

import collections
import json
import resource
import signal
import subprocess
import sys
import threading
import time
import tracemalloc
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

import jsonschema
import pytest
import zenoh
from mcap.reader import make_reader

from flightlog import (
    INFO_SCHEMA_NAME,
    LogWriter,
    Recorder,
    is_complete,
    read_info,
    read_log,
    read_metadata,
)
from groundstation._hud import recording_line
from robot_link import (
    RobotState,
    Truth,
    VelocityCommand,
    encode,
    open_session,
    operator_side_config,
    zenoh_config,
)
from tests.helpers import free_port, hopper, start_demo, stop_process_tree

SESSION_S = 60.0
KILL_AFTER_S = 15.0
FSIZE_LIMIT = 64 * 1024


def _popen(*args: str, fsize: int | None = None) -> subprocess.Popen:
    def limit() -> None:  # in the child: writes past FSIZE fail with EFBIG, no SIGXFSZ death
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.Popen(
        [sys.executable, "-m", "hopper", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=limit if fsize is not None else None,
    )


class Lines:
    """Collects a pipe's lines in a thread (so the child never blocks on a full pipe)."""

    def __init__(self, pipe) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(pipe,), daemon=True)
        self._thread.start()

    def _read(self, pipe) -> None:
        for line in pipe:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float) -> str | None:
        """The first line holding TEXT; None after TIMEOUT s or once the pipe closed."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            alive = self._thread.is_alive()  # before the scan: no last line missed
            for line in list(self.lines):
                if text in line:
                    return line
            if not alive:  # the process is gone
                return None
            time.sleep(0.05)
        return None

    def text(self) -> str:
        return "\n".join(self.lines)


@dataclass
class Station:
    proc: subprocess.Popen
    out: Lines
    err: Lines
    url: str | None = None
    problem: str | None = None
    http_after_problem: list[int] = field(default_factory=list)
    alive_after_problem: bool = False


@dataclass
class Session:
    tmp: Path
    whole: Path
    whole_rc: int
    whole_err: str
    killed: Path
    kill_ns: int
    limited: Path
    limited_rc: int
    limited_err: str
    demo_log: Path | None
    demo_err: str
    stations: dict[str, Station]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _station(endpoint: str, record_dir: Path, fsize: int | None = None) -> Station:
    port = free_port()
    proc = _popen(
        "station",
        "--port",
        str(port),
        "--connect",
        endpoint,
        "--record",
        str(record_dir),
        fsize=fsize,
    )
    return Station(proc, Lines(proc.stdout), Lines(proc.stderr))


def _check_station(st: Station, problem: str) -> None:
    """Wait for its URL and its problem line; then its page must still answer, twice."""
    line = st.out.wait_for("Ground station: ", 60)
    st.url = line.split(": ", 1)[1].strip() if line else None
    st.problem = st.err.wait_for(problem, 20)
    if st.url is None or st.problem is None:
        return
    for _ in range(2):
        time.sleep(1.0)
        with urllib.request.urlopen(st.url, timeout=10) as reply:
            st.http_after_problem.append(reply.status)
    st.alive_after_problem = st.proc.poll() is None


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Session:
    tmp = tmp_path_factory.mktemp("flightlog")
    demo_dir = tmp / "demo-logs"
    demo = start_demo(("--record", str(demo_dir)))
    procs: list[subprocess.Popen] = []
    try:
        ep = demo.endpoint
        whole = tmp / "whole.mcap"
        # Commands reach a recorder only over a direct link (the simulator does not forward
        # between peers): the publisher connects to the recorder's --listen too.
        rec_ep = f"tcp/127.0.0.1:{free_port()}"
        duration = str(SESSION_S + 4)
        rec = _popen(
            "record",
            "--out",
            str(whole),
            "--duration",
            duration,
            "--connect",
            ep,
            "--listen",
            rec_ep,
        )
        procs.append(rec)
        assert rec.stdout.readline().startswith("Recording: ")
        killed = tmp / "killed.mcap"
        victim = _popen("record", "--out", str(killed), "--connect", ep)
        procs.append(victim)
        assert victim.stdout.readline().startswith("Recording: ")
        limited = tmp / "limited" / "big.mcap"
        small = _popen("record", "--out", str(limited), "--connect", ep, fsize=FSIZE_LIMIT)
        procs.append(small)
        both = f"{ep},{rec_ep}"
        mode = hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop"}', "--connect", both)
        assert mode.returncode == 0, mode.stderr
        start = time.monotonic()
        pub = _popen(
            "pub",
            "hopper/salto/cmd/velocity",
            '{"vx": 0.3}',
            "--rate",
            "20",
            "--duration",
            str(SESSION_S),
            "--connect",
            both,
        )
        procs.append(pub)
        limited_out, limited_err = small.communicate(timeout=40)
        time.sleep(max(0.0, start + KILL_AFTER_S - time.monotonic()))
        victim.kill()
        kill_ns = time.time_ns()
        victim.wait()
        pub.wait(timeout=SESSION_S + 30)
        # Two stations whose log cannot be written, while the robot still runs.
        in_the_way = tmp / "a-file"
        in_the_way.write_text("not a folder")
        stations = {
            "unwritable": _station(ep, in_the_way / "logs"),
            "file_size": _station(ep, tmp / "station-logs", fsize=FSIZE_LIMIT),
        }
        procs += [s.proc for s in stations.values()]
        _check_station(stations["unwritable"], "cannot write")
        _check_station(stations["file_size"], "file size limit reached (EFBIG)")
        for st in stations.values():
            _stop(st.proc)
        _, whole_err = rec.communicate(timeout=30)
        stop_process_tree(demo.proc)  # the demo's station finishes its own log
        demo_err = demo.proc.stderr.read()
        demo_logs = sorted(demo_dir.glob("salto-*.mcap"))
        return Session(
            tmp=tmp,
            whole=whole,
            whole_rc=rec.returncode,
            whole_err=whole_err,
            killed=killed,
            kill_ns=kill_ns,
            limited=limited,
            limited_rc=small.returncode,
            limited_err=limited_err,
            demo_log=demo_logs[0] if demo_logs else None,
            demo_err=demo_err,
            stations=stations,
        )
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        stop_process_tree(demo.proc)


# --------------------------------------------------------------------------- slow: the session


SETTLE_NS = 1_000_000_000
"""A recording is judged whole from its first second on: once, under the suite's load, a
recording that began at truth seq 208 lacked 209 and nothing after it, while Zenoh was still
setting up the routes to the new subscriber (and to the recorders joining beside it). The
cause was not found; docs/architecture.md says so."""


def _assert_no_gaps(messages, key: str, *, settle_ns: int = 0, also_in: Path | None = None) -> int:
    """The seqs on KEY run without a gap from SETTLE_NS into the recording on; a failure
    says where, and whether the missing messages are in the log ALSO_IN (the demo station's
    own: if they are, the robot sent them and only this recorder's link lost them)."""
    settled = messages[0].log_time_ns + settle_ns
    seqs = [m.data["seq"] for m in messages if m.key == key and m.log_time_ns >= settled]
    assert seqs, f"nothing on {key}"
    gaps = [(a, b) for a, b in zip(seqs, seqs[1:], strict=False) if b != a + 1]
    if gaps and also_in is not None:
        missing = {n for a, b in gaps for n in range(a + 1, b)}
        there = {m.data["seq"] for m in read_log(also_in) if m.key == key} & missing
        gaps.insert(0, f"first seq {seqs[0]}; {len(there)} of {len(missing)} in {also_in.name}")
    assert not gaps, f"{key}: seq gaps {gaps[:5]}"
    return len(seqs)


def _missing(messages, key: str) -> int:
    seqs = [m.data["seq"] for m in messages if m.key == key]
    return sum(b - a - 1 for a, b in zip(seqs, seqs[1:], strict=False) if b > a + 1)


def test_a_60_s_demo_session_is_recorded_whole(session):
    assert session.whole_rc == 0, session.whole_err
    assert is_complete(session.whole)
    messages = list(read_log(session.whole))
    counts = collections.Counter(m.key for m in messages)
    assert "could not publish" not in session.demo_err, session.demo_err  # the robot sent all
    demo_log = session.demo_log
    robot = {"settle_ns": SETTLE_NS, "also_in": demo_log}  # the robot's streams
    n_state = _assert_no_gaps(messages, "hopper/salto/state", **robot)
    _assert_no_gaps(messages, "hopper/salto/truth", **robot)
    hops = _assert_no_gaps(messages, "hopper/salto/hop", **robot)
    assert n_state >= 200 * SESSION_S * 0.95, counts  # the whole minute at 200 Hz
    assert hops >= 20, counts
    # Every 20 Hz command sent while the recorder ran is in the log: the first (the publisher
    # starts after the recorder), none missing, and as many as the overlap holds (the
    # publisher's own start can take seconds on a loaded machine, and its last seconds may
    # fall after the recorder's --duration: 929 of 1200 once at load 17).
    cmds = [m for m in messages if m.key == "hopper/salto/cmd/velocity"]
    n_cmd = _assert_no_gaps(messages, "hopper/salto/cmd/velocity")
    assert cmds[0].data["seq"] == 1, cmds[0].data
    overlap_s = min(messages[-1].log_time_ns - cmds[0].log_time_ns, SESSION_S * 1e9) / 1e9
    assert overlap_s >= SESSION_S / 2, (overlap_s, counts)
    assert n_cmd >= 20 * overlap_s * 0.9, (n_cmd, overlap_s, counts)
    assert counts["hopper/salto/cmd/mode"] == 1 and counts["hopper/salto/ack"] >= 1, counts
    info = read_info(session.whole)
    assert info is not None and "terrain" in info
    meta = read_metadata(session.whole)
    assert meta["hopper"]["robot"] == "salto" and meta["hopper"]["recorder"] == "hopper record"
    assert meta["hopper"]["start_time"].endswith("Z")
    assert meta["hopper.end"]["dropped"] == "0"
    # what never arrived (the first second included) is what the recorder counted and says
    robot_keys = [f"hopper/salto/{t}" for t in ("state", "truth", "hop", "ack", "lease")]
    missing = {k: _missing(messages, k) for k in robot_keys if _missing(messages, k)}
    assert json.loads(meta["hopper.end"]["lost_by_key"]) == missing
    assert meta["hopper.end"]["lost"] == str(sum(missing.values()))
    assert ("never arrived" in session.whole_err) == bool(missing), session.whole_err
    # publish time: the robot clock for robot messages, t_sent for commands
    state = next(m for m in messages if m.key == "hopper/salto/state")
    assert state.publish_time_ns == round(state.data["t"] * 1e9)
    cmd = next(m for m in messages if m.key == "hopper/salto/cmd/velocity")
    assert abs(cmd.publish_time_ns - cmd.log_time_ns) < 1e9
    log_times = [m.log_time_ns for m in messages]
    assert log_times == sorted(log_times)


def test_every_message_validates_against_its_channel_schema(session):
    """Read with the mcap package itself; jsonschema checks every message."""
    validators: dict[int, jsonschema.Draft202012Validator] = {}
    names: collections.Counter[str] = collections.Counter()
    with open(session.whole, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in validators:
                body = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(body)
                validators[schema.id] = jsonschema.Draft202012Validator(body)
            validators[schema.id].validate(json.loads(message.data))
            names[schema.name] += 1
    assert summary.statistics.message_count == sum(names.values())
    assert {"RobotState", "Truth", "HopEvent", "VelocityCommand", "ModeCommand", "Ack"} <= set(
        names
    )
    assert names[INFO_SCHEMA_NAME] == 1


def test_the_demo_station_records_its_session_by_default(session):
    assert session.demo_log is not None, "the demo's station wrote no log"
    assert is_complete(session.demo_log)
    meta = read_metadata(session.demo_log)["hopper"]
    assert meta["recorder"] == "hopper station"
    counts = collections.Counter(m.key for m in read_log(session.demo_log))
    assert counts["hopper/salto/state"] >= 200 * SESSION_S * 0.9, counts
    assert counts["hopper/salto/hop"] >= 20 and counts["hopper/salto/info"] == 1, counts


def test_a_sigkilled_recorder_reads_back_up_to_its_last_second(session):
    assert not is_complete(session.killed)
    messages = list(read_log(session.killed))
    assert len(messages) > 200 * (KILL_AFTER_S - 3)
    last_ns = max(m.log_time_ns for m in messages)
    lost_s = (session.kill_ns - last_ns) / 1e9
    assert 0 <= lost_s < 1.5, f"{lost_s:.2f} s before the kill is missing"
    _assert_no_gaps(messages, "hopper/salto/state", settle_ns=SETTLE_NS)
    assert read_info(session.killed) is not None
    assert read_metadata(session.killed)["hopper"]["recorder"] == "hopper record"


def test_repair_makes_a_complete_file(session):
    repaired = session.tmp / "repaired.mcap"
    before = list(read_log(session.killed))
    result = hopper("record", "--repair", str(session.killed), "--out", str(repaired))
    assert result.returncode == 0, result.stderr
    assert f"Recovered {len(before)} messages" in result.stdout
    assert is_complete(repaired)
    after = list(read_log(repaired))
    assert [(m.key, m.log_time_ns, m.data) for m in after] == [
        (m.key, m.log_time_ns, m.data) for m in before
    ]
    with open(repaired, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == len(before)
    meta = read_metadata(repaired)["hopper"]
    assert meta["start_time"] == read_metadata(session.killed)["hopper"]["start_time"]


def test_a_file_size_limit_is_reported_once_and_what_was_written_reads_back(session):
    err = session.limited_err
    assert session.limited_rc == 1, err
    problems = [line for line in err.splitlines() if "file size limit reached (EFBIG)" in line]
    assert len(problems) == 1, err
    assert "Traceback" not in err
    assert session.limited.stat().st_size <= FSIZE_LIMIT
    assert len(list(read_log(session.limited))) > 100


def test_a_station_whose_log_cannot_be_written_keeps_serving(session):
    for name, st in session.stations.items():
        assert st.url is not None, (name, st.err.text())
        assert st.problem is not None, (name, st.err.text())
        assert st.http_after_problem == [200, 200], name
        assert st.alive_after_problem, (name, st.err.text())
        assert "Traceback" not in st.err.text(), name
    unwritable = session.stations["unwritable"]
    assert "not a directory" in unwritable.problem and "not recording" in unwritable.problem
    assert "hopper station: " in unwritable.problem
    full = session.stations["file_size"]
    assert "stopped" in full.problem and "the robot is not affected" in full.problem


# --------------------------------------------------------------------------- fast: in process


def test_format_reads_back_and_a_cut_file_up_to_its_damage(tmp_path):
    path = tmp_path / "log.mcap"
    t0 = time.time_ns()
    with open(path, "wb") as f:
        w = LogWriter(f, robot="salto", recorder="test", start_ns=t0)
        w.write_info({"planar": True}, t0)
        for i in range(600):
            w.write_message(
                "hopper/salto/state", RobotState(seq=i, t=i * 0.005), t0 + i * 5_000_000
            )
            if w.flush_due(t0 + i * 5_000_000):
                w.flush()
        w.write_message("hopper/salto/cmd/velocity", VelocityCommand(seq=1, t_sent=1.5), t0 + 1)
        w.finish(end_ns=t0 + 3_000_000_000)
    messages = list(read_log(path))
    assert len(messages) == 602 and messages[0].is_info
    cmd = next(m for m in messages if m.topic == "cmd/velocity")
    assert cmd.publish_time_ns == 1_500_000_000 and cmd.message() == VelocityCommand(
        seq=1, t_sent=1.5
    )
    assert cmd.log_time_ns >= messages[-2].log_time_ns  # never earlier than the one before
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    seen = []
    for size in (len(data) - 20, len(data) // 2, 40):
        cut.write_bytes(data[:size])
        got = list(read_log(cut))
        assert [m.data for m in got] == [m.data for m in messages[: len(got)]]
        seen.append(len(got))
    assert seen[0] == 602 and 0 < seen[1] < 602 and seen[2] == 0


def test_an_open_log_keeps_its_chunk_indexes_packed_and_writes_them_whole(tmp_path):
    """A station recording all day closes a chunk every second: its summary's chunk indexes
    are kept until the end, as encoded records (about 150 bytes a chunk) in a temporary file,
    so the station's heap does not grow with the log (mcap's objects took ~520 bytes a chunk in
    memory); the finished file indexes every chunk."""
    path = tmp_path / "log.mcap"
    t0 = time.time_ns()
    chunks = 2300
    with open(path, "wb") as f:
        w = LogWriter(f, robot="salto", recorder="test", start_ns=t0)
        assert w._writer._Writer__chunk_indices is w.chunk_indexes  # mcap 1.6's list, replaced
        for i in range(chunks):
            if i == 300:  # past the first chunks' one-off allocations
                tracemalloc.start()
                heap_before = tracemalloc.get_traced_memory()[0]
            t = t0 + i * 1_000_000_000
            w.write_message("hopper/salto/state", RobotState(seq=i, t=float(i)), t)
            w.write_message("hopper/salto/cmd/velocity", VelocityCommand(seq=i + 1), t + 1)
            w.flush()
        heap_growth = tracemalloc.get_traced_memory()[0] - heap_before
        tracemalloc.stop()
        assert len(w.chunk_indexes) == chunks
        assert w.chunk_indexes.nbytes / chunks < 200
        # 2000 chunks' records are ~200 KB; the heap grew by a few KB at most (measured 1.3 KB)
        assert heap_growth < 20_000, heap_growth
        w.finish(end_ns=t0 + chunks * 1_000_000_000)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == chunks
    offsets = [ci.chunk_start_offset for ci in summary.chunk_indexes]
    assert offsets == sorted(offsets) and len(set(offsets)) == chunks
    assert all(len(ci.message_index_offsets) == 2 for ci in summary.chunk_indexes)
    with open(path, "rb") as f:  # read through the index: every message, in order
        seqs = [
            m.sequence for _, _, m in make_reader(f).iter_messages(topics=["hopper/salto/state"])
        ]
    assert len(seqs) == chunks


def test_a_folder_that_cannot_be_made_is_a_status_and_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    lines: list[str] = []
    with open_session(zenoh_config()) as s:
        rec = Recorder(s, tmp_path / "file" / "logs" / "x.mcap", report=lines.append)
        st = rec.close()
    assert st.failed and not st.writing and "not a directory" in st.last_error
    assert len(lines) == 1 and lines[0] == st.last_error
    hud = recording_line(st)
    assert hud.startswith("Recording: **cannot write: not a directory (ENOTDIR)** (")
    assert hud.endswith("0 B kept)"), hud


def test_messages_that_never_arrived_are_counted_from_the_robots_seq_and_said_once(tmp_path):
    """Jumps of a robot-side key's seq are messages lost before the recorder: counted per key
    (a restart of the counter and the commands' per-sender seqs are not), said once per key,
    in the HUD line and in the file's end metadata."""
    lines: list[str] = []
    with open_session(zenoh_config()) as s:
        rec = Recorder(s, tmp_path / "g.mcap", report=lines.append)
        state, truth = "hopper/salto/state", "hopper/salto/truth"
        for seq in (1, 2, 3, 6, 7, 1, 2, 5):  # 4-5 missing; a restart; then 3-4 missing
            rec.enqueue(state, encode(RobotState(seq=seq)), time.time_ns())
        for seq in range(1, 6):
            rec.enqueue(truth, encode(Truth(seq=seq)), time.time_ns())
        for seq in (1, 9):  # numbered per sender: not checked
            cmd = encode(VelocityCommand(seq=seq, t_sent=1.0))
            rec.enqueue("hopper/salto/cmd/velocity", cmd, time.time_ns())
        rec.enqueue(state, b"\x04", time.time_ns())  # too short to tell: undecodable only
        deadline = time.monotonic() + 5
        while not any("never arrived" in x for x in lines) and time.monotonic() < deadline:
            time.sleep(0.05)  # said by the writer thread once it has drained the queue
        live = rec.status()
        st = rec.close()
    assert live.lost == 4 and st.lost == 4 and st.dropped == 0 and st.bad == 1
    said = [x for x in lines if "never arrived" in x]
    assert said == [
        "2 messages on hopper/salto/state never arrived (seq 4-5): lost before the recorder"
        " (later gaps on that key are counted, not said); recording goes on"
    ], lines
    assert recording_line(live).endswith(", 4 never arrived, 1 undecodable"), recording_line(live)
    assert "4 never arrived" in st.text()
    end = read_metadata(tmp_path / "g.mcap")["hopper.end"]
    assert end["lost"] == "4" and json.loads(end["lost_by_key"]) == {state: 4}
    assert len([m for m in read_log(tmp_path / "g.mcap") if m.key == state]) == 8


def test_a_full_queue_drops_counts_and_says_so_once(tmp_path):
    """Messages put much faster than the writer drains a 10-message queue: counted drops, one
    line, and what was queued is written; the HUD shows the drops in bold."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    lines: list[str] = []
    with (
        open_session(zenoh_config(listen=[endpoint])) as robot,
        open_session(operator_side_config(connect=endpoint)) as station,
    ):
        rec = Recorder(station, tmp_path / "q.mcap", report=lines.append, queue_max=10)
        pub = robot.declare_publisher(
            "hopper/salto/state", congestion_control=zenoh.CongestionControl.BLOCK
        )
        deadline = time.monotonic() + 5
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        for i in range(3000):
            pub.put(encode(RobotState(seq=i)))
        time.sleep(0.5)
        live = rec.status()
        # The session's own puts (a station's commands) are recorded too.
        station.put("hopper/salto/cmd/velocity", encode(VelocityCommand(seq=7, t_sent=1.0)))
        for _ in range(2):  # bytes that are no message: counted, said once, not written
            pub.put(b"\x01\x01 truncated")
        time.sleep(0.3)
        st = rec.close()
    assert st.dropped > 0 and st.messages_written > 0
    assert st.messages_written + st.dropped == 3001
    cmds = [m for m in read_log(tmp_path / "q.mcap") if m.topic == "cmd/velocity"]
    assert [m.data["seq"] for m in cmds] == [7]
    assert "**" in recording_line(live) and "dropped" in recording_line(live)
    drops = [line for line in lines if "queue full" in line]
    assert len(drops) == 1, lines
    assert st.bad == 2 and sum("undecodable message on hopper/salto/state" in x for x in lines) == 1
    assert is_complete(tmp_path / "q.mcap")


_EFBIG_CHILD = """
import json, resource, signal, sys, time
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (32 * 1024, 32 * 1024))
from flightlog import Recorder
from groundstation._hud import recording_line
from robot_link import RobotState, encode, open_session, zenoh_config
lines = []
with open_session(zenoh_config()) as s:
    rec = Recorder(s, sys.argv[1], report=lines.append, chunk_seconds=0.2)
    for i in range(3000):  # its own session's puts are recorded (a station's commands too)
        s.put("hopper/salto/state", encode(RobotState(seq=i, t=i * 0.005, x=0.001 * i)))
        time.sleep(0.001)
        if rec.status().failed:
            break
    live = rec.status()
    st = rec.close()
print(json.dumps({"lines": lines, "failed": st.failed, "error": st.last_error,
                  "hud": recording_line(live), "written": st.messages_written}))
"""


def test_a_file_size_limit_shows_in_the_status_and_the_hud(tmp_path):
    """In a child under RLIMIT_FSIZE (SIGXFSZ ignored): writes fail with EFBIG; the status and
    the HUD line say so, in bold, and one line was reported."""
    path = tmp_path / "small.mcap"
    result = subprocess.run(
        [sys.executable, "-c", _EFBIG_CHILD, str(path)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["failed"] and "file size limit reached (EFBIG)" in out["error"], out
    assert len(out["lines"]) == 1 and out["lines"][0] == out["error"]
    hud = out["hud"]
    assert hud.startswith("Recording: **stopped: file size limit reached (EFBIG)** ("), hud
    assert hud.endswith(" kB kept)"), hud
    # What reads back: at least what the status counted (a chunk can land whole just before
    # the write that failed, so the file may hold a little more).
    assert len(list(read_log(path))) >= out["written"] > 0
