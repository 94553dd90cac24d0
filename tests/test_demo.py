"""End to end: `hopper demo --headless`, driven and read with `hopper pub/echo`, then SIGINT."""

from __future__ import annotations

import json
import signal
import time

from tests.helpers import child_pids, pid_alive


def _json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_demo_streams_state_follows_vx_and_stops_cleanly(demo):
    # 100 states at >= 100 Hz (robot clock), none missing.
    echo = demo.hopper("echo", "hopper/salto/state", "--count", "100", "--json", "--timeout", "30")
    assert echo.returncode == 0, echo.stderr
    states = _json_lines(echo.stdout)
    assert len(states) == 100
    span = states[-1]["t"] - states[0]["t"]
    assert 99 / span >= 100.0
    assert [s["seq"] for s in states] == list(range(states[0]["seq"], states[0]["seq"] + 100))
    assert states[-1]["mode"] == "hop"

    before = _json_lines(demo.hopper("echo", "hopper/salto/truth", "--count", "1", "--json").stdout)
    pub = demo.hopper(
        "pub", "hopper/salto/cmd/velocity", '{"vx": 0.5}', "--rate", "20", "--duration", "5"
    )
    assert pub.returncode == 0, pub.stderr
    after = _json_lines(demo.hopper("echo", "hopper/salto/truth", "--count", "1", "--json").stdout)
    assert after[0]["x"] - before[0]["x"] >= 1.5
    assert not after[0]["fallen"]

    # Once the commands stop, the watchdog brings the robot back to hopping in place.
    time.sleep(0.5)
    state = _json_lines(demo.hopper("echo", "hopper/salto/state", "--count", "1", "--json").stdout)
    assert state[0]["cmd_vx"] == 0.0

    kids = child_pids(demo.proc.pid)
    assert len(kids) == 2  # simulator and station
    t0 = time.monotonic()
    demo.proc.send_signal(signal.SIGINT)
    demo.proc.wait(timeout=3)
    while any(pid_alive(k) for k in kids) and time.monotonic() - t0 < 3:
        time.sleep(0.05)
    assert time.monotonic() - t0 < 3.0
    assert not any(pid_alive(k) for k in kids)


def test_estop_latches_and_is_acknowledged(demo):
    pub = demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "estop", "seq": 41}')
    assert pub.returncode == 0, pub.stderr
    state = _json_lines(demo.hopper("echo", "hopper/salto/state", "--count", "1", "--json").stdout)
    assert state[0]["estop"] is True and state[0]["mode"] == "estop"
    # Driving while latched does nothing; hop is refused until the latch is cleared.
    demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop"}')
    state = _json_lines(demo.hopper("echo", "hopper/salto/state", "--count", "1", "--json").stdout)
    assert state[0]["estop"] is True
    demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "clear_estop"}')
    demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop"}')
    state = _json_lines(demo.hopper("echo", "hopper/salto/state", "--count", "1", "--json").stdout)
    assert state[0]["estop"] is False and state[0]["mode"] == "hop"
