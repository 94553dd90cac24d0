"""``hopper bench station``: the station's CPU share at full telemetry with 1 and 3 headless
Chromium browsers, bytes/s per browser, and the gamepad-change-to-robot latency by hop."""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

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


BROWSER_TRACE = """(() => {
  window.__hopperTrace = [];  // gamepad.js records each pad change's poll and send times
  window.__longTasks = [];
  try {
    new PerformanceObserver((list) => {
      for (const e of list.getEntries())
        window.__longTasks.push([performance.timeOrigin + e.startTime, e.duration]);
    }).observe({ type: "longtask", buffered: true });
  } catch (e) {}
})();"""
"""Bench-only page hooks: gamepad.js's per-change timestamps, the main thread's long tasks."""

HOPS = (
    ("poll", "change", "poll"),
    ("send", "poll", "sent"),
    ("websocket", "sent", "recv"),
    ("station", "recv", "t_sent"),
    ("zenoh", "t_sent", "robot"),
    ("total", "change", "robot"),
)
"""Per-hop latency names and the timestamps they lie between: the pad's change in the page,
gamepad.js's poll that saw it, its send to viser's websocket worker, the station's input
handler, the VelocityCommand's put on Zenoh, its arrival at a robot-side subscriber."""


class _Sleeper:
    """The machine's own scheduling floor, measured in this process beside the run: how
    late a thread that sleeps 5 ms wakes up (other CPU jobs and the GIL delay every hop)."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, float]] = []  # (Unix time, ms late)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.perf_counter()
            time.sleep(0.005)
            self.samples.append((time.time(), (time.perf_counter() - t0 - 0.005) * 1000.0))

    def lags(self, t0: float, t1: float) -> list[float]:
        return [ms for t, ms in list(self.samples) if t0 <= t <= t1]

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


class _Relay:
    """A byte-counting TCP relay in front of the station, in its own process
    (``benches.latency_probe --relay``): the browser's bytes, exactly, without putting the
    bench's GIL between the browser and the station."""

    def __init__(self, target_port: int) -> None:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "benches.latency_probe", "--relay", str(target_port)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        word, _, port = self._proc.stdout.readline().partition(" ")
        if word != "ready":
            self.close()
            raise RuntimeError("the bench's relay did not start")
        self.port = int(port)

    @property
    def bytes_to_client(self) -> int:
        self._proc.stdin.write("\n")
        self._proc.stdin.flush()
        return int(self._proc.stdout.readline())

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()


def _machine_load() -> dict[str, float]:
    """How busy the machine is (other sessions' jobs share these cores): the 1-minute load
    average and the share of the last 10 s in which some task waited for a CPU."""
    out = {"machine_load_1min": os.getloadavg()[0]}
    try:
        with open("/proc/pressure/cpu") as f:
            some = f.readline().split()
        out["machine_cpu_pressure_pct"] = float(some[1].split("=")[1])
    except (OSError, IndexError, ValueError):
        pass
    return out


def _match_changes(
    changes: list[float],
    browser: dict[float, dict],
    station: dict[float, dict],
    arrivals: dict[int, float],
    skew: float,
) -> tuple[list[dict], list[dict]]:
    """Each pad change's timestamps (Unix s) at every hop (``HOPS``), from the page's trace
    (``browser``: pad timestamp, ms -> poll and send times, ms), the station's (``station``:
    pad timestamp -> receive and put times, s, and the command's seq) and the robot side's
    (``arrivals``: seq -> arrival, s); ``skew``: the browser's clock minus this one's, s.

    Returns (rows, superseded): a change that a later one replaced before the page polled it
    (the page's main thread was held) reached the robot only with the state replacing it,
    so it is kept with that arrival (``change`` and ``robot`` only), not dropped: its wait
    is the longest of all. A change polled but lost on the way is in neither."""
    rows: list[dict] = []
    superseded: list[dict] = []  # changes the page never saw: a later one replaced them first
    pending: list[float] = []
    for ts in changes:
        b, st = browser.get(ts), station.get(ts)
        if b is None:  # not polled before the next change (the main thread was held)
            pending.append(ts)
            continue
        if st is None or st["seq"] not in arrivals:
            continue  # polled, lost on the way: not delivered
        robot = arrivals[st["seq"]]
        # A change the page never polled reached the robot when the state replacing it did.
        superseded += [{"change": t / 1000.0 - skew, "robot": robot} for t in pending]
        pending = []
        rows.append(
            {
                "change": ts / 1000.0 - skew,
                "poll": b["poll"] / 1000.0 - skew,
                "sent": b["sent"] / 1000.0 - skew,
                "recv": st["recv"],
                "t_sent": st["t_sent"],
                "robot": robot,
            }
        )
    return rows, superseded


def _pad_latency(
    page, arrivals: dict[int, float], trace_path: str, sleeper: _Sleeper, n: int = 300
) -> dict:
    """Change the faked pad ``n`` times (at scheduled times, asynchronously to the page); the
    Unix timestamps (s) at each hop of each change that reached the robot side, and the
    page's and station's own load while it ran."""
    levels = [-0.3 - 0.6 * i / 9 for i in range(10)]
    page.evaluate("window.__setPad([0, 0, 0, 0], [4])")  # deadman held
    time.sleep(0.5)
    # The changes are queued at set times in the fake pad, as a real pad changes whatever
    # the page is doing (a change made through page.evaluate would only ever land between
    # the page's tasks, never while a frame holds its main thread). 100-150 ms apart, drawn
    # from a seeded generator: not in step with the 60 Hz poll or the frames.
    rng = random.Random(0)
    offsets, t = [], 300.0
    for _ in range(n):
        offsets.append(t)
        t += rng.uniform(100.0, 150.0)
    schedule = [
        {"in_ms": dt, "axes": [0, levels[i % 10], 0, 0], "pressed": None}
        for i, dt in enumerate(offsets)
    ]
    t_begin = time.time()
    changes = page.evaluate("(s) => window.__schedulePad(s)", schedule)
    time.sleep(t / 1000.0 + 0.5)
    t_end = time.time()
    page.evaluate("window.__setPad([0, 0, 0, 0], [])")
    # Browser clock vs this process's: performance.timeOrigin + now() may drift from the
    # system clock; bracket a reading of it with time.time().
    # The reading with the shortest round trip wins (a busy page answers late).
    best = (float("inf"), 0.0)
    for _ in range(20):
        a = time.time()
        b = page.evaluate("performance.timeOrigin + performance.now()") / 1000.0
        c = time.time()
        best = min(best, (c - a, b - (a + c) / 2))
    skew = best[1]
    browser = {e["ts"]: e for e in page.evaluate("window.__hopperTrace")}
    station: dict[float, dict] = {}
    lags: list[float] = []
    gcs: list[float] = []
    with open(trace_path) as f:
        for line in f:
            r = json.loads(line)
            if r["kind"] == "frame" and r["seq"] is not None:
                station.setdefault(r["pad_ts"], r)
            elif r["kind"] == "lag" and t_begin <= r["t"] <= t_end:
                lags.append(r["ms"])
            elif r["kind"] == "gc" and t_begin <= r["t"] <= t_end:
                gcs.append(r["ms"])
    rows, superseded = _match_changes(changes, browser, station, arrivals, skew)
    long_tasks = [
        d for t, d in page.evaluate("window.__longTasks") if t_begin <= t / 1000 - skew <= t_end
    ]
    return {
        "rows": rows,
        "superseded": superseded,
        "n": n,
        "skew_ms": skew * 1000.0,
        "loop_lag_ms": lags,
        "gc_ms": gcs,
        "bench_lag_ms": sleeper.lags(t_begin, t_end),
        "long_task_ms": long_tasks,
        "window_s": t_end - t_begin,
    }


def _hop_summary(lat: dict, prefix: str) -> dict[str, float]:
    """p50/p99 per hop, ms; the share of changes that arrived (and of those that a later
    change replaced before the page polled them); the page's long tasks and the station
    event loop's lag over the same window."""
    out: dict[str, float] = {}
    rows = lat["rows"]
    out[f"{prefix}_delivered_pct"] = 100.0 * (len(rows) + len(lat["superseded"])) / lat["n"]
    out[f"{prefix}_superseded_pct"] = 100.0 * len(lat["superseded"]) / lat["n"]
    for name, a, b in HOPS:
        # The total counts the superseded changes too (their wait is the worst of all); the
        # hops only the changes that were polled.
        both = rows + lat["superseded"] if name == "total" else rows
        vals = [(r[b] - r[a]) * 1000.0 for r in both]
        if vals:
            key = f"{prefix}_latency" if name == "total" else f"{prefix}_{name}"
            out[f"{key}_p50_ms"] = statistics.median(vals)
            out[f"{key}_p99_ms"] = _percentile(vals, 99)
            if name == "total":  # the tail's shape: how many changes miss the 50 ms target
                out[f"{key}_p90_ms"] = _percentile(vals, 90)
                out[f"{prefix}_over_50ms_pct"] = 100.0 * sum(v > 50.0 for v in vals) / len(vals)
    for name, key in (("station_loop_lag", "loop_lag_ms"), ("bench_thread_lag", "bench_lag_ms")):
        if lat[key]:
            out[f"{prefix}_{name}_p99_ms"] = _percentile(lat[key], 99)
            out[f"{prefix}_{name}_max_ms"] = max(lat[key])
    out[f"{prefix}_station_gc_max_ms"] = max(lat["gc_ms"], default=0.0)
    tasks = lat["long_task_ms"]
    out[f"{prefix}_page_long_task_pct"] = 100.0 * sum(tasks) / 1000.0 / lat["window_s"]
    out[f"{prefix}_page_long_task_max_ms"] = max(tasks, default=0.0)
    out[f"{prefix}_clock_skew_ms"] = lat["skew_ms"]
    return out


def bench_station(seconds: float = 5.0, chromium: str = "/usr/bin/chromium") -> dict[str, float]:
    """The station under full telemetry (a real `hopper sim` at 200 Hz) with real headless
    Chromium clients: its CPU share with 1 and 3 browsers, websocket bytes/s per browser, and
    the gamepad-to-robot latency with the faked pad: 300 changes at scheduled times, whatever
    the page is doing then, as a real pad changes (change -> VelocityCommand received by a
    Zenoh subscriber on cmd/velocity in its own process; both clocks are this machine's; a
    change replaced before the page polled it counts until its replacement arrived), per hop
    (see ``HOPS``): ``poll`` (the page's main thread, where gamepad.js polls at 60 Hz),
    ``send`` (JSON + hand-off to viser's websocket worker), ``websocket`` (worker, socket,
    the station's event loop), ``station`` (parse, arbitration, Zenoh put), ``zenoh``.

    Chromium renders WebGL in software here (no GPU), which blocks the page's main thread
    (render.js limits that); the latency is also measured with the 3D canvas hidden (viser
    stops rendering it) as the baseline of the same run. Beside them: the page's long tasks,
    the station event loop's lag, the bench process's own thread wake-up lag and the
    machine's CPU pressure: on a loaded machine every hop waits for a CPU."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        msg = "hopper bench station needs playwright: pip install -e '.[test]'"
        raise RuntimeError(msg) from None
    from groundstation import TRACE_ENV
    from web_assets import read_asset

    def port() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    sim_ep, st_ep = f"tcp/127.0.0.1:{port()}", f"tcp/127.0.0.1:{port()}"
    hopper = [sys.executable, "-m", "hopper"]
    sim = subprocess.Popen([*hopper, "sim", "--listen", sim_ep], stdout=subprocess.DEVNULL)
    trace_dir = tempfile.TemporaryDirectory(prefix="hopper-bench-")
    trace_path = os.path.join(trace_dir.name, "station-trace.jsonl")
    station = subprocess.Popen(
        [*hopper, "station", "--port", str(port()), "--connect", sim_ep, "--listen", st_ep],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, TRACE_ENV: trace_path},
    )
    # The robot side: a subscriber in its own process (see benches.latency_probe).
    probe = subprocess.Popen(
        [sys.executable, "-m", "benches.latency_probe", st_ep],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    arrivals: dict[int, float] = {}  # VelocityCommand seq -> arrival Unix time
    out: dict[str, float] = {}
    try:
        url = next(x for x in station.stdout if x.startswith("Ground station: "))
        url = url.split(": ", 1)[1].strip()
        if probe.stdout.readline().strip() != "ready":
            raise RuntimeError("benches.latency_probe did not start")

        def read_arrivals() -> None:
            for line in probe.stdout:
                seq, _, t = line.partition(" ")
                if seq.isdigit():
                    arrivals.setdefault(int(seq), float(t))

        threading.Thread(target=read_arrivals, daemon=True).start()
        with sync_playwright() as pw:
            args = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync"]
            browser = pw.chromium.launch(executable_path=chromium, headless=True, args=args)
            pages, relays = [], []

            def open_client(render: bool = True, plots: bool = True) -> None:
                page = browser.new_context(viewport={"width": 900, "height": 640}).new_page()
                page.add_init_script(read_asset("fake_gamepad.js"))
                page.add_init_script(BROWSER_TRACE)
                if not render:
                    # Extra watchers: software WebGL for three pages would starve this
                    # 2-core machine; the station sends them the same bytes either way.
                    page.add_init_script(HIDE_CANVAS)
                # Each browser through its own counting relay: its bytes, exactly.
                relay = _Relay(int(url.rsplit(":", 1)[1]))
                relays.append(relay)
                page.goto(f"http://127.0.0.1:{relay.port}", timeout=120_000)
                page.get_by_text("Link: ALIVE").wait_for(timeout=120_000)
                if plots:  # full telemetry: the Plots folder open (it starts closed) and
                    # a plot on screen (the station sends plot data only to pages showing one)
                    page.get_by_text("Plots", exact=True).click()
                    page.locator(".uplot").first.wait_for(timeout=60_000)
                    # (viser remounts its plots on updates: no element handle survives)
                    page.evaluate("document.querySelector('.uplot').scrollIntoView()")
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

            sleeper = _Sleeper()
            lat = _pad_latency(pages[0], arrivals, trace_path, sleeper)
            out |= _hop_summary(lat, "pad_to_robot")
            # Baseline in the same run: the same shown page with its camera no longer
            # following (the following camera changes the whole view every update).
            pages[0].get_by_label("Follow robot").uncheck()
            time.sleep(0.5)
            lat = _pad_latency(pages[0], arrivals, trace_path, sleeper)
            out |= _hop_summary(lat, "pad_to_robot_follow_off")
            pages[0].get_by_label("Follow robot").check()
            # Baseline in the same run: the same page with its 3D canvas hidden.
            pages[0].evaluate(HIDE_CANVAS)
            time.sleep(0.5)
            lat = _pad_latency(pages[0], arrivals, trace_path, sleeper)
            out |= _hop_summary(lat, "pad_to_robot_canvas_hidden")
            sleeper.stop()
            out |= _machine_load()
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
            browser.close()
            for r in relays:
                r.close()
    finally:
        probe.stdin.close()  # the probe ends when its stdin does
        try:
            probe.wait(timeout=5)
        except subprocess.TimeoutExpired:
            probe.kill()
        for proc in (station, sim):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        trace_dir.cleanup()
    return out
