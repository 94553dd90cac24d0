"""``hopper bench``: speed numbers against a baseline measured in the same run.

* ``sim``: the headless closed loop (physics 2 kHz, firmware 1 kHz with sensors and the
  controller) vs pymunk stepping the same world alone (the floor), as multiples of real time
  on one core, and their ratio;
* codec: encode + decode of one RobotState;
* Zenoh: command latency between two sessions over loopback TCP (the station -> robot path)
  vs the same put delivered within one session (the Zenoh floor);
* station (only when asked: it drives headless Chromium): the station's CPU share at full
  telemetry with 1 and 3 browsers, bytes/s per browser, gamepad-to-robot latency.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time

import zenoh

from robot_link import RobotState, VelocityCommand, decode, encode, open_session, zenoh_config
from sim2d import Simulation


def bench_sim(seconds: float) -> dict[str, float]:
    """Real-time factors: the closed loop (physics 2 kHz, the onboard stack's firmware at
    1 kHz reading the simulated sensors, its brain), the truth-fed reference controller, and
    pymunk alone stepping an identical world (the floor)."""
    from robot_link.onboard import OnboardController

    def timed(sim) -> float:
        sim.step(0.5)  # past the first touchdown
        t0 = time.perf_counter()
        sim.step(seconds)
        return seconds / (time.perf_counter() - t0)

    closed_loop = timed(Simulation(seed=0, controller=OnboardController()))
    reference = timed(Simulation(seed=0))
    bare = Simulation(seed=0)
    bare.step(0.5)
    dt = bare.params.dt
    n = round(seconds / dt)
    t0 = time.perf_counter()
    for _ in range(n):
        bare.space.step(dt)
    physics_only = seconds / (time.perf_counter() - t0)
    return {
        "realtime_factor": closed_loop,
        "reference_realtime_factor": reference,
        "floor_realtime_factor": physics_only,
        "ratio": closed_loop / physics_only,
    }


def bench_codec(n: int = 20000) -> dict[str, float]:
    msg = RobotState(seq=1, t=1.0, x=0.1, z=0.5, pitch=0.01, vx=0.5, vz=-1.0, leg_length=0.2)
    t0 = time.perf_counter()
    for _ in range(n):
        decode(encode(msg))
    return {"codec_state_round_trip_us": (time.perf_counter() - t0) / n * 1e6}


def _latencies(pub_session: zenoh.Session, sub_session: zenoh.Session, n: int) -> list[float]:
    """One-way put -> callback latency, µs, both ends timed on this process's clock."""
    got = threading.Event()
    arrival = [0.0]

    def on_sample(_: zenoh.Sample) -> None:
        arrival[0] = time.perf_counter()
        got.set()

    key = "hopper/bench/cmd/velocity"
    sub = sub_session.declare_subscriber(key, on_sample)
    pub = pub_session.declare_publisher(key)
    deadline = time.monotonic() + 3.0
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    payload = b"\x01\x0a" + bytes(28)  # a VelocityCommand's size
    out = []
    for _ in range(n):
        got.clear()
        sent = time.perf_counter()
        pub.put(payload)
        if got.wait(1.0):
            out.append((arrival[0] - sent) * 1e6)
        time.sleep(0.001)
    sub.undeclare()
    pub.undeclare()
    return out


def bench_zenoh(n: int = 500, port: int = 7499) -> dict[str, float]:
    endpoint = f"tcp/127.0.0.1:{port}"
    with (
        open_session(zenoh_config(listen=[endpoint])) as robot,
        open_session(zenoh_config(connect=[endpoint])) as station,
    ):
        time.sleep(0.5)
        across = _latencies(station, robot, n)
        within = _latencies(robot, robot, n)
    if not across or not within:
        raise RuntimeError("no sample delivered: is the bench port in use?")
    return {
        "zenoh_cmd_latency_p50_us": statistics.median(across),
        "zenoh_cmd_latency_p99_us": statistics.quantiles(across, n=100)[98],
        "zenoh_same_session_p50_us": statistics.median(within),
    }


def run_bench(args: argparse.Namespace) -> int:
    results: dict[str, float] = {}
    if args.what in ("all", "sim"):
        results |= bench_sim(args.seconds)
    if args.what in ("all", "codec"):
        results |= bench_codec()
    if args.what in ("all", "zenoh"):
        results |= bench_zenoh(port=args.port)
    if args.what == "station":  # not in "all": it needs Chromium and takes ~40 s
        results |= bench_station(min(args.seconds, 5.0))
    if args.what == "link":  # not in "all": two processes per line rate, ~20 s
        from hopper._bench_link import bench_link

        results |= bench_link(min(args.seconds, 4.0))
    if args.json:
        print(json.dumps({k: round(v, 2) for k, v in results.items()}))
    else:
        for key, value in results.items():
            print(f"{key:32s} {value:10.1f}")
    return 0


HIDE_CANVAS = """(() => {
  const add = () => {
    const s = document.createElement("style");
    s.textContent = "canvas { display: none !important; }";
    (document.head || document.documentElement).appendChild(s);
  };
  if (document.documentElement) add();
  else document.addEventListener("DOMContentLoaded", add);
})();"""
"""Hides viser's 3D canvas (viser stops rendering a canvas out of view)."""


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far, s (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _percentile(values: list[float], q: int) -> float:
    return statistics.quantiles(values, n=100)[q - 1] if len(values) >= 2 else values[0]


def bench_station(seconds: float = 5.0, chromium: str = "/usr/bin/chromium") -> dict[str, float]:
    """The station under full telemetry (a real `hopper sim` at 200 Hz) with real headless
    Chromium clients: its CPU share with 1 and 3 browsers, websocket bytes/s per browser, and
    the gamepad-to-robot latency with the faked pad (change in the browser -> VelocityCommand
    received by a Zenoh subscriber on cmd/velocity; both clocks are this machine's).

    Chromium renders WebGL in software here (no GPU), which loads the page's main thread
    where gamepad.js polls; the latency is also measured with the 3D canvas hidden (viser
    stops rendering it) to separate the station's path from that load."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        msg = "hopper bench station needs playwright: pip install -e '.[test]'"
        raise RuntimeError(msg) from None
    from groundstation._assets import read_asset
    from groundstation._gamepad import PadSettings, shape_axis
    from groundstation._tls import TlsRelay

    def port() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    sim_ep, st_ep = f"tcp/127.0.0.1:{port()}", f"tcp/127.0.0.1:{port()}"
    hopper = [sys.executable, "-m", "hopper"]
    sim = subprocess.Popen([*hopper, "sim", "--listen", sim_ep], stdout=subprocess.DEVNULL)
    station = subprocess.Popen(
        [*hopper, "station", "--port", str(port()), "--connect", sim_ep, "--listen", st_ep],
        stdout=subprocess.PIPE,
        text=True,
    )
    arrivals: list[tuple[float, float]] = []  # (arrival Unix time, vx)
    out: dict[str, float] = {}
    try:
        url = next(x for x in station.stdout if x.startswith("Ground station: "))
        url = url.split(": ", 1)[1].strip()
        with (
            open_session(zenoh_config(connect=[st_ep])) as session,
            sync_playwright() as pw,
        ):
            sub = session.declare_subscriber(
                "hopper/salto/cmd/velocity",
                lambda s: arrivals.append(
                    (time.time(), decode(s.payload.to_bytes(), VelocityCommand).vx)
                ),
            )
            args = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync"]
            browser = pw.chromium.launch(executable_path=chromium, headless=True, args=args)
            pages, relays = [], []

            def open_client(render: bool = True, plots: bool = True) -> None:
                page = browser.new_context(viewport={"width": 900, "height": 640}).new_page()
                page.add_init_script(read_asset("fake_gamepad.js"))
                if not render:
                    # Extra watchers: software WebGL for three pages would starve this
                    # 2-core machine; the station sends them the same bytes either way.
                    page.add_init_script(HIDE_CANVAS)
                # Each browser through its own counting relay: its bytes, exactly.
                relay = TlsRelay("127.0.0.1", 0, int(url.rsplit(":", 1)[1]), None, None)
                relays.append(relay)
                page.goto(f"http://127.0.0.1:{relay.port}", timeout=120_000)
                page.get_by_text("Link: ALIVE").wait_for(timeout=120_000)
                if plots:  # full telemetry: the Plots folder open (it starts closed)
                    page.get_by_text("Plots", exact=True).click()
                    page.locator(".uplot").first.wait_for(timeout=60_000)
                pages.append(page)

            def window(n_clients: int) -> None:
                time.sleep(1.0)  # settle after a page load
                c0, t0 = _cpu_seconds(station.pid), time.time()
                b0 = [r.bytes_to_client for r in relays]
                time.sleep(seconds)
                dt = time.time() - t0
                cpu = (_cpu_seconds(station.pid) - c0) / dt
                out[f"station_cpu_pct_{n_clients}_clients"] = 100.0 * cpu
                rates = [(r.bytes_to_client - b) / dt for r, b in zip(relays, b0, strict=True)]
                out[f"bytes_per_s_per_client_{n_clients}_clients"] = statistics.mean(rates)

            open_client()
            window(1)

            def latencies(page, n: int = 40) -> list[float]:
                s = PadSettings()
                levels = [-0.3 - 0.6 * i / 9 for i in range(10)]
                page.evaluate("window.__setPad([0, 0, 0, 0], [4])")
                time.sleep(0.5)
                lat = []
                for i in range(n):
                    a = levels[i % len(levels)]
                    want = -shape_axis(a, s.deadzone, s.expo) * s.vx_max
                    t_change = page.evaluate(f"window.__setPad([0, {a}, 0, 0], null)") / 1000
                    deadline = time.monotonic() + 2.0
                    hit = None
                    while hit is None and time.monotonic() < deadline:
                        hit = next(
                            (
                                t
                                for t, vx in list(arrivals)
                                if t >= t_change - 0.001 and abs(vx - want) < 1e-4
                            ),
                            None,
                        )
                        time.sleep(0.002)
                    if hit is not None:
                        lat.append((hit - t_change) * 1000.0)
                    time.sleep(0.12)
                page.evaluate("window.__setPad([0, 0, 0, 0], [])")
                return lat

            lat = latencies(pages[0])
            if lat:
                out["pad_to_robot_latency_p50_ms"] = statistics.median(lat)
                out["pad_to_robot_latency_p99_ms"] = _percentile(lat, 99)
            pages[0].evaluate(HIDE_CANVAS)
            lat = latencies(pages[0])
            if lat:
                out["pad_to_robot_latency_canvas_hidden_p50_ms"] = statistics.median(lat)
                out["pad_to_robot_latency_canvas_hidden_p99_ms"] = _percentile(lat, 99)
            open_client(render=False)
            open_client(render=False)
            window(3)
            for page, relay in zip(pages[1:], relays[1:], strict=True):
                page.context.close()  # back to the pilot, plus one watcher with plots closed
                relay.close()
            del pages[1:], relays[1:]
            open_client(render=False, plots=False)
            time.sleep(1.0)
            b0, t0 = relays[1].bytes_to_client, time.time()
            time.sleep(seconds)
            out["bytes_per_s_watcher_plots_closed"] = (relays[1].bytes_to_client - b0) / (
                time.time() - t0
            )
            sub.undeclare()
            browser.close()
            for r in relays:
                r.close()
    finally:
        for proc in (station, sim):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
    return out
