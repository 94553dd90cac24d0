"""``hopper bench soak``: the demo driven by one headless browser for minutes on end.

A real ``hopper sim`` (robot side) and ``hopper station`` (operator side) run as child
processes on free loopback ports, as ``hopper demo`` runs them; one headless Chromium page
holds the faked pad's deadman and moves the stick forward and back in a seeded pattern. Every
``sample_every_s`` the bench records, per process (sim, station, the Chromium processes summed,
the Playwright driver, the bench itself), the CPU share (``/proc/PID/stat`` deltas) and the
resident memory (``/proc/PID/status`` VmRSS); the rates of ``state`` and ``hop`` messages
received by a Zenoh subscriber in the bench; sequence gaps; falls; and the error lines in the
children's stderr. At the end: each process's RSS growth per hour (least-squares line over
the samples after the warm-up) and a verdict against the 30-minute targets (``TARGETS``).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from groundstation import MEMTRACE_ENV
from robot_link import (
    HopEvent,
    Phase,
    RobotState,
    Topics,
    Truth,
    VelocityCommand,
    decode,
    open_session,
    zenoh_config,
)

CHROMIUM = os.environ.get("HOPPER_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Flags for a closed network, as root (the same as the browser tests')."""
MEMORY_ARGS = ["--js-flags=--expose-gc", "--enable-precise-memory-info"]
"""The soak's own: ``window.gc()`` before each heap reading, unrounded heap sizes."""

SIM_RATE_HZ = 200.0
"""The simulator's state publish rate, Hz (passed as ``--rate``)."""
DEADMAN = 4
"""The pad's deadman button (left bumper), held the whole run."""
X_BOUND_M = 2.5
"""Past this |x|, m, the stick always points back toward x = 0 (the robot stays in view)."""
TARGET_MINUTES = 30.0
"""The targets hold over this long a run; shorter runs are extrapolated from their fit."""
TARGETS = {
    "rss_growth_pct_per_30min": 5.0,
    "seq_gaps": 0,
    "falls": 0,
    "error_lines": 0,
}
"""Verdict thresholds: RSS growth of the sim, the station and the browser over 30 minutes,
%, at most; sequence gaps (state and hop), falls and error lines: none."""
VERDICT_PROCS = ("sim", "station", "browser")
"""Processes whose RSS growth the verdict checks (the bench's and the driver's are shown)."""
MAX_ERROR_TEXTS = 20
"""Error lines kept verbatim in the report (all are counted)."""


# -- /proc readings ---------------------------------------------------------------------------


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far, s (0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mb(pid: int) -> float:
    """Resident memory (VmRSS) of process ``pid``, MB (10^6 bytes; 0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024 / 1e6
    except (FileNotFoundError, ProcessLookupError):
        pass
    return 0.0


def _children_map() -> dict[int, list[int]]:
    """Every live process's direct children, by parent pid (one pass over /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    return children


def _subtree(pid: int, children: dict[int, list[int]]) -> list[int]:
    """``pid`` and all its descendants."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def _process_groups(sim: int, station: int) -> dict[str, list[int]]:
    """The pids measured under each name: sim, station, bench (this process), driver (the
    Playwright driver, a child of this process) and browser (all the driver's descendants:
    Chromium's browser, renderer, GPU and utility processes)."""
    children = _children_map()
    me = os.getpid()
    drivers = [p for p in children.get(me, []) if p not in (sim, station)]
    browser = [p for d in drivers for p in _subtree(d, children) if p != d]
    return {
        "sim": [sim],
        "station": [station],
        "browser": browser,
        "driver": drivers,
        "bench": [me],
    }


class ProcessMeter:
    """CPU share (% of one core) and RSS (MB) of groups of processes between calls.

    CPU: the change in each pid's user + system time over the wall time since the previous
    call; a pid first seen now counts its whole CPU time (it started since then). RSS: the
    sum of the group's VmRSS (pages shared between Chromium's processes count once per
    process, so the browser's sum overstates its memory; its crashpad handlers leave the
    process tree and are not counted)."""

    def __init__(self, groups: Callable[[], dict[str, list[int]]]) -> None:
        self._groups = groups
        self._cpu: dict[int, float] = {}
        self._t = time.monotonic()
        self.sample()  # the baseline

    def sample(self) -> dict[str, dict[str, float]]:
        """``{name: {"cpu_pct", "rss_mb", "n"}}`` since the previous call."""
        now = time.monotonic()
        dt = max(now - self._t, 1e-6)
        cpu_now: dict[int, float] = {}
        out: dict[str, dict[str, float]] = {}
        for name, pids in self._groups().items():
            used, rss = 0.0, 0.0
            for pid in pids:
                cpu_now[pid] = _cpu_seconds(pid)
                used += max(0.0, cpu_now[pid] - self._cpu.get(pid, 0.0))
                rss += _rss_mb(pid)
            out[name] = {"cpu_pct": 100.0 * used / dt, "rss_mb": rss, "n": len(pids)}
        self._cpu, self._t = cpu_now, now
        return out


# -- the bench's Zenoh subscriber -------------------------------------------------------------


MAX_GAPS_KEPT = 10


@dataclass
class _SeqCheck:
    """Consecutive ``seq`` numbers of one stream: gaps (> 1 apart) and messages missing."""

    last: int | None = None
    gaps: int = 0
    missing: int = 0
    out_of_order: int = 0
    gap_at: list[tuple[float, int]] = field(default_factory=list)
    """(robot time s, messages missing) of the first ``MAX_GAPS_KEPT`` gaps (bounded)."""

    def see(self, seq: int, t: float = float("nan")) -> None:
        if self.last is not None:
            if seq > self.last + 1:
                self.gaps += 1
                self.missing += seq - self.last - 1
                if len(self.gap_at) < MAX_GAPS_KEPT:
                    self.gap_at.append((round(t, 3), seq - self.last - 1))
            elif seq <= self.last:
                self.out_of_order += 1
                return
        self.last = seq


@dataclass
class StreamWatch:
    """What the bench's Zenoh subscriber saw: counts only, never the messages (it must not
    grow itself). Callbacks run on Zenoh's threads; ``snapshot()`` reads under the lock."""

    state: int = 0
    hops: int = 0
    commands: int = 0
    moving_commands: int = 0
    falls: int = 0
    x_m: float = 0.0
    state_seq: _SeqCheck = field(default_factory=_SeqCheck)
    hop_seq: _SeqCheck = field(default_factory=_SeqCheck)
    _fallen_state: bool = False
    _fallen_truth: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def subscribe(self, session: zenoh.Session, topics: Topics) -> list:
        """Declare the subscribers (state, hop, truth, cmd/velocity); returns them."""
        on = session.declare_subscriber
        return [
            on(topics.state, lambda s: self._on_state(decode(s.payload.to_bytes(), RobotState))),
            on(topics.hop, lambda s: self._on_hop(decode(s.payload.to_bytes(), HopEvent))),
            on(topics.truth, lambda s: self._on_truth(decode(s.payload.to_bytes(), Truth))),
            on(topics.cmd_velocity, lambda s: self._on_cmd(decode(s.payload.to_bytes()))),
        ]

    def _fall_edge(self, was: bool) -> None:
        if not was and (self._fallen_state or self._fallen_truth):
            self.falls += 1

    def _on_state(self, m: RobotState) -> None:
        with self._lock:
            self.state += 1
            self.state_seq.see(m.seq, m.t)
            was = self._fallen_state or self._fallen_truth
            self._fallen_state = m.phase is Phase.FALLEN
            self._fall_edge(was)

    def _on_truth(self, m: Truth) -> None:
        with self._lock:
            self.x_m = m.x
            was = self._fallen_state or self._fallen_truth
            self._fallen_truth = m.fallen
            self._fall_edge(was)

    def _on_hop(self, m: HopEvent) -> None:
        with self._lock:
            self.hops += 1
            self.hop_seq.see(m.seq, m.t)

    def _on_cmd(self, m: VelocityCommand) -> None:
        with self._lock:
            self.commands += 1
            self.moving_commands += m.vx != 0.0

    def snapshot(self) -> dict[str, float]:
        """The running totals (counts since the start) and the robot's last x, m."""
        with self._lock:
            return {
                "state": self.state,
                "hops": self.hops,
                "commands": self.commands,
                "moving_commands": self.moving_commands,
                "falls": self.falls,
                "x_m": self.x_m,
                "state_seq_gaps": self.state_seq.gaps,
                "state_missing": self.state_seq.missing,
                "state_out_of_order": self.state_seq.out_of_order,
                "hop_seq_gaps": self.hop_seq.gaps,
                "state_gap_at": list(self.state_seq.gap_at),
                "hop_gap_at": list(self.hop_seq.gap_at),
            }


# -- stderr error lines -----------------------------------------------------------------------


def _is_error_line(line: str) -> bool:
    """``Traceback``, ``error`` or ``Error`` anywhere in the line (``ERROR`` too)."""
    return "Traceback" in line or "error" in line.lower()


class ErrorScan:
    """New error lines in the children's stderr files since the previous ``scan()``."""

    def __init__(self, paths: dict[str, Path]) -> None:
        self._paths = paths
        self._offsets = dict.fromkeys(paths, 0)
        self.count = 0
        self.lines: list[str] = []  # the first MAX_ERROR_TEXTS, "name: text"

    def scan(self) -> int:
        """Read what was appended (whole lines only); returns the total error lines so far."""
        for name, path in self._paths.items():
            with open(path, "rb") as f:
                f.seek(self._offsets[name])
                data = f.read()
            done = data.rfind(b"\n") + 1  # a partial last line waits for the next scan
            self._offsets[name] += done
            for line in data[:done].decode(errors="replace").splitlines():
                if _is_error_line(line):
                    self.count += 1
                    if len(self.lines) < MAX_ERROR_TEXTS:
                        self.lines.append(f"{name}: {line}")
        return self.count


# -- the faked pad ----------------------------------------------------------------------------


class PadPattern:
    """The stick's seeded pattern: segments of 2-5 s at 0.3-1.0 of full stick, alternately
    forward and back (an occasional hop in place), always back toward x = 0 past
    ``X_BOUND_M``. The deadman is held throughout."""

    def __init__(self, seed: int) -> None:
        self._rng = random.Random(seed)
        self._forward = True
        self.changes = 0

    def next(self, x_m: float) -> tuple[float, float]:
        """The next segment: (stick axis 1, up negative, -1..1; its duration, s)."""
        duration = self._rng.uniform(2.0, 5.0)
        level = 0.0 if self._rng.random() < 0.1 else self._rng.uniform(0.3, 1.0)
        if abs(x_m) > X_BOUND_M:
            self._forward = x_m < 0.0
        forward, self._forward = self._forward, not self._forward
        self.changes += 1
        return (-level if forward else level), duration


def _set_pad(page, axis_vx: float) -> None:
    page.evaluate(f"window.__setPad([0, {axis_vx:.3f}, 0, 0], [{DEADMAN}])")


# -- the demo's processes ---------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class _Demo:
    """The two children, their Zenoh endpoints and their stderr files."""

    sim: subprocess.Popen
    station: subprocess.Popen
    sim_endpoint: str
    station_endpoint: str
    stderr: dict[str, Path]


def _start_demo(workdir: Path, robot: str, seed: int, *, memtrace: bool = False) -> _Demo:
    """``hopper sim`` and ``hopper station`` on free loopback ports, stderr to files in
    ``workdir``; returns once both are started (the URL is read by ``_wait_for_url``).
    ``memtrace``: the station writes tracemalloc lines to ``workdir/memtrace.jsonl``
    (groundstation/_memtrace.py)."""
    hopper = [sys.executable, "-m", "hopper"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if memtrace:
        env[MEMTRACE_ENV] = str(workdir / "memtrace.jsonl")
    sim_ep, st_ep = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
    paths = {name: workdir / f"{name}.err" for name in ("sim", "station")}
    with open(paths["sim"], "wb") as err:
        sim = subprocess.Popen(
            [*hopper, "sim", "--robot", robot, "--seed", str(seed), "--listen", sim_ep]
            + ["--rate", str(SIM_RATE_HZ)],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=env,
        )
    with open(paths["station"], "wb") as err, open(workdir / "station.out", "wb") as out:
        station = subprocess.Popen(
            [*hopper, "station", "--robot", robot, "--port", str(_free_port())]
            + ["--connect", sim_ep, "--listen", st_ep],
            stdout=out,
            stderr=err,
            env=env,
        )
    return _Demo(sim, station, sim_ep, st_ep, paths)


def _wait_for_url(demo: _Demo, workdir: Path, timeout_s: float = 120.0) -> str:
    """The station's page URL, from its ``Ground station: URL`` line, s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in (workdir / "station.out").read_text(errors="replace").splitlines():
            if line.startswith("Ground station: "):
                return line.split(": ", 1)[1].strip()
        for name, proc in (("sim", demo.sim), ("station", demo.station)):
            if proc.poll() is not None:
                raise RuntimeError(f"hopper {name} exited with code {proc.returncode}")
        time.sleep(0.2)
    raise RuntimeError("the station printed no URL")


def _stop(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """SIGINT (a clean shutdown), then SIGKILL after ``grace_s``, s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _start_ticks(pid: int) -> int | None:
    """When process ``pid`` started, clock ticks after boot (None when it is gone): with its
    pid, it names one process (a pid alone may be reused)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[19])
    except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
        return None


def _kill_leftovers(procs: dict[int, int | None]) -> None:
    """SIGKILL the processes (pid -> start ticks) that outlived the browser's close, each
    by its pid and only if that pid is still the same process."""
    for pid, ticks in procs.items():
        if ticks is not None and _start_ticks(pid) == ticks:
            with suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


@contextmanager
def _no_interrupts() -> Iterator[None]:
    """Ctrl-C (and SIGTERM) ignored while tearing down, so no child is left behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


# -- the browser ------------------------------------------------------------------------------


def _open_pilot_page(browser, url: str, plots: bool):
    """One page with the faked pad, the pilot, its Plots folder open if ``plots``."""
    from web_assets import read_asset

    page = browser.new_context(viewport={"width": 900, "height": 640}).new_page()
    page.add_init_script(read_asset("fake_gamepad.js"))
    page.goto(url, timeout=120_000)
    page.get_by_text("Link: ALIVE").wait_for(timeout=120_000)
    page.get_by_text("You are the pilot").wait_for(timeout=60_000)
    if plots:  # the station sends plot data only to a page showing a plot
        page.get_by_text("Plots", exact=True).click()
        page.locator(".uplot").first.wait_for(timeout=60_000)
    return page


PAGE_PROBE = """() => {
  if (window.gc) window.gc();  // the heap's live size, not where the collector happens to be
  return {
    heap: performance.memory ? performance.memory.usedJSHeapSize : 0,
    nodes: document.getElementsByTagName("*").length,
    alive: document.body.innerText.includes("Link: ALIVE"),
  };
}"""
"""The page's live JS heap after a full collection (bytes, Chromium only), its DOM element
count, whether its HUD says the link is alive."""


def _page_probe(page) -> dict[str, float]:
    """``{"js_heap_mb", "dom_nodes", "link_alive"}`` of the page."""
    p = page.evaluate(PAGE_PROBE)
    return {"js_heap_mb": p["heap"] / 1e6, "dom_nodes": p["nodes"], "link_alive": p["alive"]}


# -- the analysis -----------------------------------------------------------------------------


def _line_fit(ts: list[float], ys: list[float]) -> tuple[float, float]:
    """Least-squares (slope, intercept) of ``ys`` over ``ts``."""
    n = len(ts)
    mt, my = sum(ts) / n, sum(ys) / n
    stt = sum((t - mt) ** 2 for t in ts)
    slope = sum((t - mt) * (y - my) for t, y in zip(ts, ys, strict=True)) / stt
    return slope, my - slope * mt


def growth(samples: list[dict], series: Callable[[dict], float], warmup_s: float) -> dict:
    """Growth of ``series(sample)`` over the samples at ``t_s >= warmup_s``: the fitted line's
    slope (units/hour) and that slope as % of the line's value at the first of them, per hour
    and per ``TARGET_MINUTES``. None values when fewer than two samples are left."""
    kept = [s for s in samples if s["t_s"] >= warmup_s]
    if len(kept) < 2:
        return {"per_hour": None, "pct_per_hour": None, "pct_per_30min": None, "n": len(kept)}
    ts = [s["t_s"] for s in kept]
    slope, intercept = _line_fit(ts, [series(s) for s in kept])
    base = intercept + slope * ts[0]
    pct_h = 100.0 * slope * 3600.0 / base if base > 0 else None
    return {
        "per_hour": slope * 3600.0,
        "pct_per_hour": pct_h,
        "pct_per_30min": None if pct_h is None else pct_h * TARGET_MINUTES / 60.0,
        "n": len(kept),
    }


def _verdict(report: dict) -> dict:
    """Each target's value, threshold and pass; ``pass`` when all hold and the run ended
    as planned (not interrupted, both children alive)."""
    checks: dict[str, dict] = {}
    limit = TARGETS["rss_growth_pct_per_30min"]
    for name in VERDICT_PROCS:
        g = report["rss_growth"][name]["pct_per_30min"]
        checks[f"rss_growth_{name}"] = {
            "value": g,
            "max": limit,
            "ok": g is not None and g <= limit,
        }
    totals = report["totals"]
    seq_gaps = totals["state_seq_gaps"] + totals["hop_seq_gaps"]
    for name, value in (
        ("seq_gaps", seq_gaps),
        ("falls", totals["falls"]),
        ("error_lines", totals["error_lines"]),
    ):
        checks[name] = {"value": value, "max": TARGETS[name], "ok": value <= TARGETS[name]}
    checks["ran_to_the_end"] = {"value": report["ended"], "ok": report["ended"] == "completed"}
    note = (
        f"RSS growth extrapolated from {report['minutes_run']:.1f} min"
        if report["minutes_run"] < TARGET_MINUTES
        else ""
    )
    return {"pass": all(c["ok"] for c in checks.values()), "checks": checks, "note": note}


# -- the soak ---------------------------------------------------------------------------------


def _machine_load() -> dict[str, float]:
    """The 1-, 5- and 15-minute load averages (other sessions share these cores)."""
    one, five, fifteen = os.getloadavg()
    return {"load_1min": one, "load_5min": five, "load_15min": fifteen}


class _Soak:
    """One run's live parts: the children, the bench's subscriber, the browser page, the
    meters and the rows so far. ``run()`` drives and samples; ``close()`` tears down."""

    def __init__(self, robot: str, seed: int, workdir: Path, *, memtrace: bool = False) -> None:
        self.robot, self.seed, self.workdir = robot, seed, workdir
        self.demo = _start_demo(workdir, robot, seed, memtrace=memtrace)
        self.watch = StreamWatch()
        self.errors = ErrorScan(self.demo.stderr)
        self.pad = PadPattern(seed)
        self.rows: list[dict] = []
        self.t0 = time.monotonic()
        self._pw = self._browser = self.page = None
        self._started: dict[int, int | None] = {}  # browser + driver pid -> start ticks
        self._previous: dict = {}

    def groups(self) -> dict[str, list[int]]:
        return _process_groups(self.demo.sim.pid, self.demo.station.pid)

    def open_browser(self, chromium: str, url: str, plots: bool) -> None:
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self._browser = self._pw.chromium.launch(
            executable_path=chromium, headless=True, args=CHROMIUM_ARGS + MEMORY_ARGS
        )
        self.page = _open_pilot_page(self._browser, url, plots)
        self._remember_browser()

    def _remember_browser(self) -> None:
        """Note the driver's and Chromium's processes, to kill any left after closing."""
        g = self.groups()
        for pid in g["browser"] + g["driver"]:
            self._started.setdefault(pid, _start_ticks(pid))

    def alive(self) -> bool:
        return self.demo.sim.poll() is None and self.demo.station.poll() is None

    def start_clock(self) -> None:
        """The run's time origin and the baseline of every delta (CPU, message counts)."""
        self.meter = ProcessMeter(self.groups)
        self.t0 = time.monotonic()
        self._previous = {"mono": self.t0, "totals": self.watch.snapshot()}

    def sample(self) -> None:
        """One row: time since the start (s), per-process CPU/RSS, the message rates since
        the previous row (Hz), the running totals, the page's memory and the 1-minute load."""
        now, prev = time.monotonic(), self._previous
        totals = self.watch.snapshot()
        dt = max(now - prev["mono"], 1e-6)

        def rate(key: str) -> float:
            return (totals[key] - prev["totals"][key]) / dt

        self.rows.append(
            {
                "t_s": now - self.t0,
                "procs": self.meter.sample(),
                "state_hz": rate("state"),
                "hop_hz": rate("hops"),
                "cmd_hz": rate("commands"),
                "totals": {**totals, "error_lines": self.errors.scan()},
                "page": _page_probe(self.page),
                "load_1min": os.getloadavg()[0],
            }
        )
        self._previous = {"mono": now, "totals": totals}
        self._remember_browser()

    def run(self, minutes: float, sample_every_s: float) -> str:
        """Drive the pad and sample until ``minutes`` are over; returns how it ended
        ("completed", or "a child exited")."""
        t_end = self.t0 + 60.0 * minutes
        next_sample = self.t0 + sample_every_s
        next_change = 0.0
        while time.monotonic() < t_end:
            if not self.alive():
                return "a child exited"
            now = time.monotonic()
            if now >= next_change:
                axis, duration = self.pad.next(self.watch.snapshot()["x_m"])
                _set_pad(self.page, axis)
                next_change = now + duration
            if now >= next_sample:
                self.sample()
                next_sample += sample_every_s
            wake = min(next_change, next_sample, t_end)
            time.sleep(min(0.2, max(0.0, wake - time.monotonic())))
        self.sample()  # the last row, at the end
        return "completed"

    def close(self) -> None:
        """Close the browser and Playwright, SIGKILL what of Chromium is left (by pid), stop
        the station, then the simulator."""
        for obj, method in ((self._browser, "close"), (self._pw, "stop")):
            if obj is not None:
                with suppress(Exception):  # the driver may have died with the Ctrl-C already
                    getattr(obj, method)()
        _kill_leftovers(self._started)
        _stop(self.demo.station)
        _stop(self.demo.sim)


def bench_soak(
    minutes: float = 30.0,
    *,
    sample_every_s: float = 60.0,
    warmup_s: float = 60.0,
    seed: int = 0,
    plots: bool = True,
    robot: str = "salto",
    chromium: str = CHROMIUM,
    memtrace: bool = False,
) -> dict:
    """Run the demo for ``minutes`` with one headless browser driving it by faked pad.

    ``sample_every_s``: the sampling period, s; ``warmup_s``: samples before this are left
    out of the growth fits, s; ``seed``: the simulator's and the stick pattern's seed;
    ``plots``: open the page's Plots folder (the station then streams plot data too).

    Returns a JSON-ready dict: ``samples`` (one row per period: ``t_s``, ``procs`` with
    ``cpu_pct`` (% of one core), ``rss_mb`` and ``n`` (processes) per group, ``state_hz``,
    ``hop_hz``, ``cmd_hz``, running ``totals``, the page's JS heap (MB) and DOM size,
    ``load_1min``), ``rss_growth`` per group (see ``growth``) after the warm-up and over
    the second half, ``totals``, ``error_texts``, ``shutdown_error_lines`` (not judged), the
    machine load at the start and the end, and the ``verdict``. Ctrl-C (or SIGTERM via
    the CLI) ends the run early: everything is torn down and the report so far comes back
    with ``ended: "interrupted"``. ``memtrace``: the station traces its Python heap
    (tracemalloc: slower) and the report's ``memtrace`` holds its lines: what grew, where."""
    if not Path(chromium).exists():
        raise RuntimeError(f"{chromium} not found: hopper bench soak needs Chromium")
    report: dict = {
        "minutes": minutes,
        "sample_every_s": sample_every_s,
        "warmup_s": warmup_s,
        "seed": seed,
        "plots": plots,
        "sim_rate_hz": SIM_RATE_HZ,
        "load_start": _machine_load(),
        "ended": "starting",
    }
    workdir = Path(tempfile.mkdtemp(prefix="hopper-soak-"))
    soak = _Soak(robot, seed, workdir, memtrace=memtrace)
    try:
        url = _wait_for_url(soak.demo, workdir)
        cfg = zenoh_config(connect=[soak.demo.sim_endpoint, soak.demo.station_endpoint])
        with open_session(cfg) as session:
            subs = soak.watch.subscribe(session, Topics(robot))
            try:
                soak.open_browser(chromium, url, plots)
                soak.start_clock()
                report["ended"] = "running"
                report["ended"] = soak.run(minutes, sample_every_s)
            finally:
                for s in subs:
                    s.undeclare()
    except KeyboardInterrupt:
        report["ended"] = "interrupted"
    finally:
        with _no_interrupts():
            soak.close()
    errors_before_close = soak.errors.count
    report["shutdown_error_lines"] = soak.errors.scan() - errors_before_close
    report["minutes_run"] = (time.monotonic() - soak.t0) / 60.0
    report["load_end"] = _machine_load()
    report["exit_codes"] = {
        "sim": soak.demo.sim.returncode,
        "station": soak.demo.station.returncode,
    }
    report["pad_changes"] = soak.pad.changes
    report["error_texts"] = soak.errors.lines
    trace = workdir / "memtrace.jsonl"
    if trace.exists():
        report["memtrace"] = [json.loads(line) for line in trace.read_text().splitlines()]
    if soak.errors.count:  # keep the children's stderr for a look
        report["stderr_dir"] = str(workdir)
    else:
        shutil.rmtree(workdir, ignore_errors=True)
    report["samples"] = soak.rows
    return _summarise(report)


def _summarise(report: dict) -> dict:
    """Add the growth fits (after the warm-up, and over the run's second half alone: a
    warm-up that outlasts ``warmup_s`` levels off there, a leak does not), the totals and
    the verdict."""
    samples, warmup = report["samples"], report["warmup_s"]
    late = max(warmup, 30.0 * report["minutes_run"])
    names = samples[0]["procs"] if samples else VERDICT_PROCS

    def rss(name: str) -> Callable[[dict], float]:
        return lambda s: s["procs"][name]["rss_mb"]

    report["rss_growth"] = {n: growth(samples, rss(n), warmup) for n in names}
    report["rss_growth_second_half"] = {n: growth(samples, rss(n), late) for n in names}
    report["page_heap_growth"] = growth(samples, lambda s: s["page"]["js_heap_mb"], warmup)
    empty = {"state_seq_gaps": 0, "hop_seq_gaps": 0, "falls": 0, "error_lines": 0}
    report["totals"] = samples[-1]["totals"] if samples else empty
    report["verdict"] = _verdict(report)
    return report


def format_soak(report: dict) -> str:
    """The report as text: one line per sample, the growth per process, the verdict."""
    procs = list(report["rss_growth"])
    head = f"{'min':>5} {'load':>5} {'state/s':>8} {'hop/s':>6} {'cmd/s':>6} " + " ".join(
        f"{n + ' cpu%/MB':>17}" for n in procs
    )
    lines = [
        f"hopper bench soak: {report['minutes_run']:.1f} of {report['minutes']:g} min, "
        f"ended: {report['ended']}; sim publishes {report['sim_rate_hz']:g} Hz",
        _format_load("load at start", report["load_start"]),
        head,
    ]
    for s in report["samples"]:
        cells = " ".join(
            f"{s['procs'][n]['cpu_pct']:8.1f}/{s['procs'][n]['rss_mb']:8.1f}" for n in procs
        )
        lines.append(
            f"{s['t_s'] / 60:5.1f} {s['load_1min']:5.2f} {s['state_hz']:8.1f} "
            f"{s['hop_hz']:6.2f} {s['cmd_hz']:6.1f} {cells}"
        )
    lines.append(_format_load("load at end", report["load_end"]))
    lines.append(f"RSS growth (line fit over the samples after {report['warmup_s']:g} s):")
    for name, g in [*report["rss_growth"].items(), ("page JS heap", report["page_heap_growth"])]:
        lines.append(f"  {name:13s} {_format_growth(g)}")
    lines.append("RSS growth over the second half alone:")
    for name, g in report["rss_growth_second_half"].items():
        lines.append(f"  {name:13s} {_format_growth(g)}")
    t = report["totals"]
    lines.append(
        f"totals: state seq gaps {t['state_seq_gaps']}, hop seq gaps {t['hop_seq_gaps']}, "
        f"falls {t['falls']}, error lines {t['error_lines']} "
        f"(+{report['shutdown_error_lines']} at shutdown)"
    )
    for name in ("state", "hop"):
        if t.get(f"{name}_gap_at"):
            gaps = ", ".join(f"{n} at t={at:.1f} s" for at, n in t[f"{name}_gap_at"])
            lines.append(f"  {name} messages missing: {gaps}")
    lines += [f"  {text}" for text in report["error_texts"]]
    v = report["verdict"]
    failed = [k for k, c in v["checks"].items() if not c["ok"]]
    verdict = "PASS" if v["pass"] else "FAIL (" + ", ".join(failed) + ")"
    lines.append(f"verdict: {verdict}" + (f"; {v['note']}" if v["note"] else ""))
    return "\n".join(lines)


def _format_load(label: str, load: dict[str, float]) -> str:
    return f"{label}: {load['load_1min']:.2f} {load['load_5min']:.2f} {load['load_15min']:.2f}"


def _format_growth(g: dict) -> str:
    if g["pct_per_hour"] is None:
        return f"n/a ({g['n']} samples after the warm-up)"
    return (
        f"{g['per_hour']:+8.2f} MB/h  {g['pct_per_hour']:+7.2f} %/h  "
        f"{g['pct_per_30min']:+7.2f} %/30 min  ({g['n']} samples)"
    )
