"""Many machines: `hopper router` on the robot host relays to processes in another network
namespace (tests/netns.py), through router restarts and a fault-injecting proxy
(tests/faults.py)."""

from __future__ import annotations

import json
import re
import signal
import socket
import statistics
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from tests.faults import FaultProxy, Lines
from tests.fixtures import launch_chromium, open_page
from tests.helpers import free_port, hopper, stop_process_tree
from tests.lab import ROUTER_PORT, echo_states, seq, start_router, start_sim, station_url


def test_router_restart_warns_and_exits_cleanly_on_loopback():
    # No namespace needed: the command's own behaviour. Ctrl-C: exit 0, no traceback.
    port = free_port()
    router = subprocess.Popen(
        [sys.executable, "-m", "hopper", "router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert router.stdout.readline().strip() == f"Router: listening on tcp/127.0.0.1:{port}"
        time.sleep(0.5)
        router.send_signal(signal.SIGINT)
        out, err = router.communicate(timeout=10)
    finally:
        stop_process_tree(router)
    assert router.returncode == 0, err
    assert "Router: stopped" in out
    assert "Traceback" not in err and err.strip() == "", err


def test_router_on_a_busy_port_is_one_line_and_exit_2():
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        result = hopper("router", "--listen", f"tcp/127.0.0.1:{busy.getsockname()[1]}")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hopper router: error:"), result.stderr
    assert "Address already in use" in lines[0]


def test_a_tool_beyond_loopback_with_no_router_there_says_so(lab):
    # An operator side connecting beyond loopback is a Zenoh client: no router there is one
    # line and exit 2 at once, not a tool quietly waiting.
    result = lab.ops.run(
        [
            sys.executable,
            "-m",
            "hopper",
            "echo",
            "hopper/salto/state",
            "--count",
            "1",
            "--connect",
            f"tcp/{lab.robot.direct}:{ROUTER_PORT}",
        ]  # fmt: skip
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0] == (
        f"hopper echo: error: cannot connect: nothing answers at {lab.robot.direct}:"
        f"{ROUTER_PORT} (Connection refused): is hopper router running there?"
    )


def test_router_relays_the_robot_side_to_another_machine(lab, procs):
    start_router(lab, procs)
    start_sim(lab, procs)
    direct = f"tcp/{lab.robot.direct}:{ROUTER_PORT}"
    result = lab.ops.run(
        [
            sys.executable,
            "-m",
            "hopper",
            "echo",
            "hopper/salto/state",
            "--count",
            "3",
            "--timeout",
            "30",
            "--json",
            "--connect",
            direct,
        ]
    )
    assert result.returncode == 0, result.stderr
    seqs = [seq(line) for line in result.stdout.splitlines()]
    assert len(seqs) == 3 and all(s is not None for s in seqs)
    # The robot's info (a query) crosses the router too.
    result = lab.ops.run(
        [sys.executable, "-m", "hopper", "echo", "hopper/salto/info", "--connect", direct]
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["kind"] == "simulator"


def test_tools_on_the_robot_host_see_the_robot_through_the_router(lab, procs):
    """Invariant 11: the README's robot-host commands work verbatim: with `hopper router` on
    the robot host's loopback and `hopper sim --connect` to it, `hopper echo --connect
    tcp/127.0.0.1:7446` there sees the robot (state, info), and `hopper pub` through the
    same router gets the lease, and its mode command is accepted and answered."""
    start_router(lab, procs)
    start_sim(lab, procs)
    here = f"tcp/127.0.0.1:{ROUTER_PORT}"
    echo = ["-m", "hopper", "echo", "hopper/salto/state", "--count", "3", "--timeout", "30"]
    result = lab.robot.run([sys.executable, *echo, "--json", "--connect", here])
    assert result.returncode == 0, result.stderr
    assert all(seq(line) is not None for line in result.stdout.splitlines())
    info = lab.robot.run([sys.executable, "-m", "hopper", "echo", "hopper/salto/info"]
                         + ["--connect", here])  # fmt: skip
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["kind"] == "simulator"
    for mode in ("stand", "hop"):
        pub = lab.robot.run([sys.executable, "-m", "hopper", "pub", "hopper/salto/cmd/mode"]
                            + [json.dumps({"mode": mode}), "--connect", here])  # fmt: skip
        assert pub.returncode == 0, (pub.stdout, pub.stderr)
        assert pub.stdout.startswith(f"Ack: {mode} accepted"), pub.stdout


def test_station_in_the_other_namespace_serves_with_its_token(lab, procs):
    start_router(lab, procs)
    start_sim(lab, procs)
    port = 8080  # the ops namespace is empty: the default port is free there
    # --host 0.0.0.0 inside the ops namespace: every interface of that namespace only.
    station = procs.add(
        lab.ops.hopper(
            "station",
            "--host",
            "0.0.0.0",
            "--robot",
            "salto",
            "--no-record",
            "--connect",
            f"tcp/{lab.robot.direct}:{ROUTER_PORT}",
        )
    )
    url = station_url(station)
    # The URL names this machine (a wildcard address is not one a browser can open).
    m = re.fullmatch(rf"http://{re.escape(socket.gethostname())}:{port}/\?token=([\w-]+)", url)
    assert m, url
    bare = f"http://{lab.ops.addr}:{port}/"
    url = f"{bare}?token={m.group(1)}"
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(bare, timeout=10)
    assert refused.value.code == 403
    assert "?token=" in refused.value.read().decode()
    # With the token: 303 to the bare address with a cookie, then the page (urllib keeps
    # no cookies by itself: a cookie jar, like a browser).
    import http.cookiejar

    jar = http.cookiejar.CookieJar()
    opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(jar))
    with opener.open(url, timeout=10) as page:
        assert page.status == 200
        assert page.url == bare
        assert b"<html" in page.read(4096).lower()
    assert [c.name for c in jar] == [f"hopper_token_{port}"]


@pytest.mark.browser
def test_station_across_the_router_shows_the_robot_in_a_browser(lab, procs):
    start_router(lab, procs)
    start_sim(lab, procs)
    station = procs.add(
        lab.ops.hopper(
            "station",
            "--host",
            lab.ops.addr,
            "--robot",
            "salto",
            "--no-record",
            "--connect",
            f"tcp/{lab.robot.direct}:{ROUTER_PORT}",
        )
    )
    url = station_url(station)

    with launch_chromium() as browser:
        # open_page waits for "Link: ALIVE": the robot's states reach this page from
        # another namespace, through the router, the station and the token's relay.
        page = open_page(browser, url, pad=False)
        page.get_by_text(re.compile(r"Mode: hop")).first.wait_for(timeout=30_000)


def test_the_robot_side_reconnects_through_a_router_restart(lab, procs):
    router = start_router(lab, procs)
    sim = start_sim(lab, procs)
    echo, lines = echo_states(lab, procs, f"tcp/{lab.robot.direct}:{ROUTER_PORT}")
    assert lines.wait_for(lambda line: seq(line) is not None, timeout=30), echo.stderr
    # The router stops (Ctrl-C: a clean exit) and states stop.
    router.send_signal(signal.SIGINT)
    out, err = router.communicate(timeout=10)
    assert router.returncode == 0 and "Traceback" not in err, err
    time.sleep(1.5)  # in-flight states drain
    stopped = time.monotonic()
    time.sleep(2.0)
    assert lines.count_since(stopped) == 0
    assert sim.poll() is None and echo.poll() is None  # both keep running
    # A new router on the same endpoints: the robot side (a peer retrying its connect
    # endpoint) and the echo (a client) come back by themselves.
    start_router(lab, procs)
    restarted = time.monotonic()
    line = lines.wait_for(lambda line: seq(line) is not None, timeout=30, since=restarted)
    assert line is not None, "no state after the router restarted"
    gap = next(t for t, x in lines.items if t > restarted) - restarted
    print(f"states again {gap:.2f} s after the new router started")
    assert sim.poll() is None and echo.poll() is None


def _arrivals(lines: Lines) -> dict[int, float]:
    out: dict[int, float] = {}
    for t, line in lines.items:
        s = seq(line)
        if s is not None:
            out.setdefault(s, t)
    return out


def test_states_cross_a_jittery_link_and_the_added_latency_shows(lab, procs):
    """Two echoes in the ops namespace, one on the direct link and one through the proxy
    (50 ms + up to 200 ms of jitter): every state still arrives, later by what the proxy
    adds. Numbers are printed (`pytest -s`), the bounds are loose (CI is loaded)."""
    start_router(lab, procs)
    start_sim(lab, procs)
    with FaultProxy((lab.ops.gateway, 0), (lab.robot.addr, ROUTER_PORT)) as proxy:
        proxy.set_delay(latency_ms=50, jitter_ms=200)
        _, direct = echo_states(lab, procs, f"tcp/{lab.robot.direct}:{ROUTER_PORT}")
        _, slow = echo_states(lab, procs, f"tcp/{lab.ops.gateway}:{proxy.port}")
        assert direct.wait_for(lambda line: seq(line) is not None, timeout=30)
        assert slow.wait_for(lambda line: seq(line) is not None, timeout=30)
        time.sleep(8.0)
        a, b = _arrivals(direct), _arrivals(slow)
    common = sorted(set(a) & set(b))
    # Every state the direct echo saw in the middle of the window also came through the
    # proxy (TCP: late, never lost).
    middle = [s for s in sorted(a) if common and common[0] <= s <= common[-1]]
    assert len(common) >= 0.98 * len(middle) and len(common) > 100, (len(common), len(middle))
    added = sorted((b[s] - a[s]) * 1000 for s in common)
    p10, p50, p90 = (added[int(len(added) * q)] for q in (0.1, 0.5, 0.9))
    print(f"added latency through the proxy: p10 {p10:.0f} ms, p50 {p50:.0f} ms, p90 {p90:.0f} ms")
    assert p50 > 50  # the proxy's fixed 50 ms plus some of its jitter
    assert p90 - p10 > 20  # jitter shows as spread
    assert statistics.median(added) < 2000


def test_a_cut_link_comes_back_by_itself_after_restore(lab, procs):
    """Through the proxy: cut (connections closed, new ones refused), states stop; restore,
    and the echo (a Zenoh client) reconnects by itself."""
    start_router(lab, procs)
    start_sim(lab, procs)
    with FaultProxy((lab.ops.gateway, 0), (lab.robot.addr, ROUTER_PORT)) as proxy:
        echo, lines = echo_states(lab, procs, f"tcp/{lab.ops.gateway}:{proxy.port}")
        assert lines.wait_for(lambda line: seq(line) is not None, timeout=30)
        # A stall shorter than the 1 s transport lease: the link stays up (no new
        # connection) and states come again after it. Zenoh drops what its queues cannot
        # hold meanwhile (states go with congestion control "drop"): printed, not asserted.
        before = max(_arrivals(lines))
        proxy.stall(0.5)
        stalled = time.monotonic()
        time.sleep(2.0)
        assert lines.count_since(stalled + 0.5) > 0
        after = _arrivals(lines)
        missing = sum(1 for s in range(before, max(after)) if s not in after)
        print(f"0.5 s stall: {missing} of {max(after) - before} states dropped, link kept")
        assert proxy.connections == 1
        # A stall beyond the lease ends the session; the client opens a new one by itself.
        proxy.stall(2.0)
        stalled = time.monotonic()
        assert lines.wait_for(lambda line: seq(line) is not None, timeout=30, since=stalled + 2)
        print(f"2 s stall: {proxy.connections - 1} new connection(s), states again")
        proxy.cut()
        time.sleep(1.0)
        cut_at = time.monotonic()
        time.sleep(2.0)
        assert lines.count_since(cut_at) == 0
        assert echo.poll() is None
        proxy.restore()
        restored = time.monotonic()
        line = lines.wait_for(lambda line: seq(line) is not None, timeout=30, since=restored)
        assert line is not None, "no state after the link was restored"
        assert proxy.connections >= 2
