"""``hopper bench record``: the flight recorder's sustained rate against the live rate.

* **live**: a real ``hopper sim`` (what the demo's robot side publishes) recorded by a real
  ``hopper record`` process for ``LIVE_S`` seconds: messages/s and JSON kB/s received, the
  recorder's CPU (% of one core, from /proc, start-up excluded) beside the floor (a process
  with a bare Zenoh subscription on the same traffic), the log's bytes per hour;
* **zenoh**: a publisher process putting state + truth pairs over loopback Zenoh (congestion
  control BLOCK: nothing lost before the recorder) into an in-process :class:`Recorder`, first
  paced at ``RATIO_TARGET`` x the live rate (it must lose nothing: ``zenoh_paced_lost``), then
  as fast as it can (the path's ceiling, with what the full queue dropped);
* **writer**: the writer thread's own ceiling, its queue filled directly (no Zenoh).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from flightlog import Recorder, read_log
from robot_link import RobotState, Truth, encode, open_session, operator_side_config, zenoh_config

__all__ = ["bench_record"]

LIVE_S = 10.0
RATIO_TARGET = 20.0
PACED_S = 5.0
BURST_N = 60_000
WRITER_N = 60_000

_PUBLISHER = textwrap.dedent(
    """
    import sys, time, zenoh
    from robot_link import RobotState, Truth, encode, open_session, robot_side_config
    endpoint, rate, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    with open_session(robot_side_config(listen=endpoint)) as s:
        block = zenoh.CongestionControl.BLOCK
        state = s.declare_publisher("hopper/salto/state", congestion_control=block)
        truth = s.declare_publisher("hopper/salto/truth", congestion_control=block)
        print("ready", flush=True)
        sys.stdin.readline()
        t0 = time.perf_counter()
        for i in range(n // 2):
            state.put(encode(RobotState(seq=i, t=i * 0.005, x=0.1 * i, z=0.3, vx=0.5)))
            truth.put(encode(Truth(seq=i, t=i * 0.005, x=0.1 * i, z=0.3, vx=0.5)))
            if rate > 0:
                ahead = t0 + 2 * (i + 1) / rate - time.perf_counter()
                if ahead > 0.002:
                    time.sleep(ahead)
        print(time.perf_counter() - t0, flush=True)
        time.sleep(1.0)
    """
)


_FLOOR = textwrap.dedent(
    """
    import sys, time
    from robot_link import open_session, operator_side_config
    with open_session(operator_side_config(connect=sys.argv[1])) as s:
        sub = s.declare_subscriber("hopper/salto/**", lambda sample: None)
        print("ready", flush=True)
        try:
            time.sleep(600)
        except KeyboardInterrupt:
            pass
    """
)
"""The floor: a process whose only work is a Zenoh subscription with a no-op callback."""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process PID, all its threads (/proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _hopper(*args: str, **kwargs: object) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hopper", *args], **kwargs)


def _live(tmp: Path) -> dict[str, float]:
    """A real sim recorded by a real ``hopper record``: rate, CPU, bytes per hour."""
    endpoint = f"tcp/127.0.0.1:{_port()}"
    sim = _hopper("sim", "--listen", endpoint, stdout=subprocess.PIPE, text=True)
    rec = floor = None
    try:
        sim.stdout.readline()  # "Simulator: ..." once it listens
        out = tmp / "live.mcap"
        rec = _hopper(
            "record",
            "--out",
            str(out),
            "--connect",
            endpoint,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        rec.stdout.readline()  # "Recording: ..."
        floor = subprocess.Popen(
            [sys.executable, "-c", _FLOOR, endpoint], stdout=subprocess.PIPE, text=True
        )
        floor.stdout.readline()
        time.sleep(2.0)  # past imports, session and info
        cpu0, floor0, t0 = _cpu_s(rec.pid), _cpu_s(floor.pid), time.monotonic()
        time.sleep(LIVE_S)
        cpu1, floor1, t1 = _cpu_s(rec.pid), _cpu_s(floor.pid), time.monotonic()
        rec.send_signal(2)  # SIGINT: finish the file
        rec.wait(timeout=20)
    finally:
        for p in (rec, floor, sim):
            if p is not None and p.poll() is None:
                p.send_signal(2)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    msgs = [m for m in read_log(out) if not m.is_info]
    span_s = (msgs[-1].log_time_ns - msgs[0].log_time_ns) / 1e9
    return {
        "live_msgs_per_s": len(msgs) / span_s,
        "live_recorder_cpu_pct": 100.0 * (cpu1 - cpu0) / (t1 - t0),
        "live_zenoh_floor_cpu_pct": 100.0 * (floor1 - floor0) / (t1 - t0),
        "live_log_mb_per_hour": out.stat().st_size / span_s * 3600 / 1e6,
        "live_json_kb_per_s": sum(len(json.dumps(m.data, separators=(",", ":"))) for m in msgs)
        / span_s
        / 1e3,
    }


def _through_zenoh(tmp: Path, rate: float, n: int, name: str) -> dict[str, float]:
    """N messages from a publisher process at RATE msg/s (0: as fast as it can)."""
    endpoint = f"tcp/127.0.0.1:{_port()}"
    pub = subprocess.Popen(
        [sys.executable, "-c", _PUBLISHER, endpoint, str(rate), str(n)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        pub.stdout.readline()
        with open_session(operator_side_config(connect=endpoint)) as session:
            rec = Recorder(session, tmp / f"{name}.mcap", report=lambda _line: None)
            time.sleep(1.0)  # subscription known to the publisher
            t0 = time.monotonic()
            pub.stdin.write("go\n")
            pub.stdin.flush()
            pub_s = float(pub.stdout.readline())  # the publisher's own time
            sent = time.monotonic()
            while (rec.received < n or rec.pending) and time.monotonic() - sent < 10:
                time.sleep(0.005)
            st = rec.close()  # the last messages written, the file finished
            elapsed = time.monotonic() - t0
    finally:
        pub.kill()
        pub.wait()
    written = sum(1 for m in read_log(tmp / f"{name}.mcap") if not m.is_info)
    return {
        f"zenoh_{name}_offered_msgs_per_s": n / pub_s,
        f"zenoh_{name}_msgs_per_s": written / elapsed,
        f"zenoh_{name}_mb_per_s": st.bytes_written / elapsed / 1e6,
        f"zenoh_{name}_lost": float(n - written),
        f"zenoh_{name}_dropped": float(st.dropped),
    }


def _writer_ceiling(tmp: Path) -> dict[str, float]:
    """The writer thread alone: its queue filled directly, timed until all is written."""
    payloads = []
    for i in range(WRITER_N // 2):
        payloads.append(("hopper/salto/state", encode(RobotState(seq=i, t=i * 0.005, x=0.1))))
        payloads.append(("hopper/salto/truth", encode(Truth(seq=i, t=i * 0.005, x=0.1))))
    with open_session(zenoh_config()) as session:  # no peer: nothing arrives over Zenoh
        rec = Recorder(
            session, tmp / "writer.mcap", report=lambda _line: None, queue_max=WRITER_N + 10
        )
        now = time.time_ns()
        t0 = time.monotonic()
        for i, (key, payload) in enumerate(payloads):
            rec.enqueue(key, payload, now + i * 2_500_000)
        while rec.pending and time.monotonic() - t0 < 120:
            time.sleep(0.005)
        st = rec.close()  # the last messages written, the file finished
        elapsed = time.monotonic() - t0
    return {
        "writer_msgs_per_s": st.messages_written / elapsed,
        "writer_mb_per_s": st.bytes_written / elapsed / 1e6,
    }


def bench_record() -> dict[str, float]:
    """The numbers above; ``*_ratio``: sustained / live (``zenoh_paced_ratio``: the rate the
    publisher offered, all of it recorded when ``zenoh_paced_lost`` is 0);
    ``live_recorder_own_cpu_pct``: the recorder's CPU above the floor (a bare subscriber's,
    the Zenoh receive a station already pays); ``load_1min``: the machine's load average at
    the start and the end (os.getloadavg)."""
    results: dict[str, float] = {"load_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="hopper-bench-record-") as d:
        tmp = Path(d)
        results |= _live(tmp)
        live = results["live_msgs_per_s"]
        n_paced = int(live * RATIO_TARGET * PACED_S) // 2 * 2
        results |= _through_zenoh(tmp, live * RATIO_TARGET, n_paced, "paced")
        results |= _through_zenoh(tmp, 0.0, BURST_N, "burst")
        results |= _writer_ceiling(tmp)
    results["live_recorder_own_cpu_pct"] = (
        results["live_recorder_cpu_pct"] - results["live_zenoh_floor_cpu_pct"]
    )
    results["zenoh_paced_ratio"] = results["zenoh_paced_offered_msgs_per_s"] / live
    results["zenoh_burst_ratio"] = results["zenoh_burst_msgs_per_s"] / live
    results["writer_ratio"] = results["writer_msgs_per_s"] / live
    results["load_1min_end"] = os.getloadavg()[0]
    return results
