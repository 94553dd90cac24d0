"""``hopper report FILE``: a flight log's review as one self-contained, offline HTML page.

Two halves. The pure one, :func:`review`, turns a log's messages into numbers: a summary
dict, one row per hop and a list of events (falls, E-stops, mode changes, link losses), each
number defined in :data:`SUMMARY_DEFINITIONS` (the page prints those definitions beside the
numbers). The other, :func:`render_html` / :func:`write_report`, draws the plots with
matplotlib (Agg figures saved as SVG, text as paths, so no font or file is needed) and writes
them inline with inline CSS: the page loads nothing, not even from the disk.

Times on every plot are log time (receive time) in seconds from the first message of the log.
Per-hop numbers describe a touchdown and the stance and flight that led to it, as
``HopEvent`` does (its ``vx_lo``/``vz_lo`` are the liftoff velocity of that flight).
"""

from __future__ import annotations

import argparse
import html
import io
import math
import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

__all__ = [
    "GAP_S",
    "SUMMARY_DEFINITIONS",
    "Flight",
    "LogRecord",
    "ReportError",
    "Review",
    "read_messages",
    "render_html",
    "review",
    "run_report",
    "write_report",
]

GAP_S = 1.0
"""A state stream silent for longer than this (s of log time) is a link loss."""
SAME_CLOCK_S = 60.0
"""A channel whose median (log time - publish time) is within this many seconds has its
publish time on the recorder's (Unix) clock: its latency is shown. Robot-clock channels
(seconds since the robot started) are far off and get the inter-arrival jitter instead."""
_EVENT_TOPICS = ("hop", "ack")
MAX_PLOT_POINTS = 4000
"""Longest line drawn per series (longer series are thinned evenly)."""

SUMMARY_DEFINITIONS: dict[str, str] = {
    "duration_s": "last minus first log (receive) time over all messages, s",
    "messages": "messages in the log, all keys",
    "hops": "HopEvent messages (one per touchdown)",
    "param_changes": "ParamChanged messages: a live parameter took a new value",
    "hops_with_target": "hops whose HopEvent has a foothold target (has_target)",
    "foot_error_mean_abs_m": "mean |error_x| over the hops with a target, m",
    "foot_error_max_abs_m": "largest |error_x| over the hops with a target, m",
    "falls": "times the robot fell: truth 'fallen' turning true (state phase 'fallen' when "
    "the log has no truth); a log that starts fallen counts one",
    "falls_truth": "times Truth.fallen turned true",
    "falls_state": "times the estimator's phase (RobotState.phase) became 'fallen'",
    "estops": "times RobotState.estop turned true (the robot latched an E-stop)",
    "estop_requests": "cmd/mode messages asking for 'estop'",
    "mode_changes": "times RobotState.mode differed from the previous state message's",
    "link_losses": f"periods with no state message for more than {GAP_S:g} s (also at the end "
    "of the log) or with LinkStats saying not connected or not alive; overlapping periods "
    "count once",
    "link_lost_s": "total length of those periods, s",
    "state_rate_hz": "state messages per second of log duration",
    "state_messages_lost": "state messages missing from gaps in RobotState.seq",
}
"""What each summary number means, in the page's words."""


class LogRecord(Protocol):
    """One logged message (``flightlog``'s ``LogMessage`` has these fields)."""

    key: str
    log_time_ns: int
    publish_time_ns: int
    data: Any


class ReportError(Exception):
    """The log cannot be reviewed (missing, unreadable, not a flight log, no messages), or the
    page cannot be written; the message says which."""


# --- reading -----------------------------------------------------------------------------------


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def read_messages(path: str | Path) -> tuple[list[LogRecord], str | None]:
    """Every message of the log at ``path`` (``flightlog._format.read_log``) and, when the
    recorder did not finish the file (killed: no summary, read up to its first damaged
    record), a sentence saying so (else None).

    Raises :class:`ReportError` when the file is missing, unreadable, not MCAP, or holds no
    message.
    """
    from flightlog._format import is_complete, read_log

    path = Path(path)
    if not path.exists():
        raise ReportError(f"{path}: no such file")
    if path.is_dir():
        raise ReportError(f"{path} is a directory, not a flight log")
    try:
        with open(path, "rb") as f:
            magic = f.read(len(_MCAP_MAGIC))
        if magic != _MCAP_MAGIC:
            raise ReportError(f"{path} is not an MCAP flight log (it does not start as one)")
        messages: list[LogRecord] = list(read_log(path))
        complete = is_complete(path)
    except ReportError:
        raise
    except OSError as exc:
        raise ReportError(f"cannot read {path}: {exc.strerror or exc}") from None
    except Exception as exc:  # mcap's errors, a bad chunk, JSON that does not parse...
        raise ReportError(
            f"{path} is not a readable MCAP flight log ({type(exc).__name__}: {exc})"
        ) from None
    if not messages:
        cut = "" if complete else " (cut short before its first message)"
        raise ReportError(f"{path} holds no messages{cut}")
    cut_short = None
    if not complete:
        cut_short = (
            "the recorder did not finish the file (killed?); read up to its first damaged record"
        )
    return messages, cut_short


# --- the pure half: messages -> numbers --------------------------------------------------------


def _num(d: dict, key: str) -> float | None:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


@dataclass
class _Sample:
    s: float
    """log time, s from the log's first message"""
    pub_s: float
    """publish time, s (the message's own clock)"""
    data: dict


@dataclass
class Flight:
    """A log's messages sorted by log time and split by topic (the key after
    ``hopper/ROBOT/``), for one robot."""

    robot: str
    start_ns: int
    end_ns: int
    topics: dict[str, list[_Sample]] = field(default_factory=dict)
    info: dict | None = None
    other_keys: dict[str, int] = field(default_factory=dict)
    """messages of keys that are not this robot's, by key (not reviewed)"""

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def get(self, topic: str) -> list[_Sample]:
        return self.topics.get(topic, [])

    @classmethod
    def from_messages(cls, messages: Iterable[LogRecord]) -> Flight:
        msgs = sorted(messages, key=lambda m: m.log_time_ns)
        if not msgs:
            raise ReportError("the log holds no messages")
        robots: dict[str, int] = {}
        for m in msgs:
            parts = m.key.split("/", 2)
            if len(parts) == 3 and parts[0] == "hopper":
                robots[parts[1]] = robots.get(parts[1], 0) + 1
        robot = max(robots, key=robots.__getitem__) if robots else ""
        start, end = msgs[0].log_time_ns, msgs[-1].log_time_ns
        flight = cls(robot, start, end)
        prefix = f"hopper/{robot}/"
        for m in msgs:
            if not m.key.startswith(prefix) or not isinstance(m.data, dict):
                flight.other_keys[m.key] = flight.other_keys.get(m.key, 0) + 1
                continue
            topic = m.key[len(prefix) :]
            if topic == "info":
                if flight.info is None:
                    flight.info = m.data
                continue
            flight.topics.setdefault(topic, []).append(
                _Sample((m.log_time_ns - start) / 1e9, m.publish_time_ns / 1e9, m.data)
            )
        return flight


@dataclass
class Review:
    """What :func:`review` finds: ``summary`` (numbers keyed as in
    :data:`SUMMARY_DEFINITIONS`, plus robot and start), ``hops`` (one dict per HopEvent, None
    where the log does not tell), ``events`` ((log s, kind, text), in time order) and
    ``link`` (per channel: rate and the latency or jitter shown)."""

    flight: Flight
    summary: dict[str, Any]
    hops: list[dict[str, Any]]
    events: list[tuple[float, str, str]]
    link: dict[str, dict[str, Any]]


def _rising_edges(samples: Sequence[_Sample], is_on) -> list[float]:
    """Log times at which ``is_on(data)`` turns true (a first sample already on counts)."""
    out, was = [], False
    for smp in samples:
        on = bool(is_on(smp.data))
        if on and not was:
            out.append(smp.s)
        was = on
    return out


def _link_loss_periods(flight: Flight) -> list[tuple[float, float]]:
    periods = []
    states = flight.get("state")
    for a, b in zip(states, states[1:], strict=False):
        if b.s - a.s > GAP_S:
            periods.append((a.s, b.s))
    if states and flight.duration_s - states[-1].s > GAP_S:
        periods.append((states[-1].s, flight.duration_s))
    lost_since = None
    for smp in flight.get("link"):
        ok = bool(smp.data.get("connected", True)) and bool(smp.data.get("alive", True))
        if not ok and lost_since is None:
            lost_since = smp.s
        elif ok and lost_since is not None:
            periods.append((lost_since, smp.s))
            lost_since = None
    if lost_since is not None:
        periods.append((lost_since, flight.duration_s))
    merged: list[tuple[float, float]] = []
    for a, b in sorted(periods):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


@dataclass
class _Stance:
    touchdown_t: float | None
    """robot clock at the first stance sample; None when the log starts in stance"""
    liftoff_t: float
    """robot clock at the first flight sample after it"""
    cmd_vx: float | None
    cmd_vz: float | None


def _stances(states: Sequence[_Sample]) -> list[_Stance]:
    """The estimator's stances that ended in a liftoff (phase stance -> flight)."""
    out = []
    start: float | None = None
    last: dict | None = None
    first = True
    for smp in states:
        phase, t = smp.data.get("phase"), _num(smp.data, "t")
        if t is None:
            continue
        if phase == "stance":
            if last is None:
                start = None if first else t
            last = smp.data
        else:
            if last is not None and phase == "flight":
                out.append(_Stance(start, t, _num(last, "cmd_vx"), _num(last, "cmd_vz")))
            last = None
        first = False
    return out


def _hop_rows(flight: Flight) -> list[dict[str, Any]]:
    stances = _stances(flight.get("state"))
    rows = []
    prev_t: float | None = None
    for i, smp in enumerate(flight.get("hop"), start=1):
        d = smp.data
        t = _num(d, "t")
        target = bool(d.get("has_target"))
        vx_lo, vz_lo = _num(d, "vx_lo"), _num(d, "vz_lo")
        if vx_lo == 0.0 and vz_lo == 0.0:  # first touchdown after a start: no liftoff before
            vx_lo = vz_lo = None
        stance = None
        if t is not None and vz_lo is not None:  # no liftoff before: no stance led here
            for st in stances:
                if st.liftoff_t <= t and (prev_t is None or st.liftoff_t > prev_t):
                    stance = st  # the latest liftoff of the flight that ended here
        rows.append(
            {
                "n": i,
                "hop": d.get("hop"),
                "time_s": smp.s,
                "t": t,
                "target_x": _num(d, "target_x") if target else None,
                "target_z": _num(d, "target_z") if target else None,
                "foot_x": _num(d, "foot_x"),
                "foot_z": _num(d, "foot_z"),
                "error_x": _num(d, "error_x") if target else None,
                "vx_cmd": stance.cmd_vx if stance else None,
                "vz_cmd": stance.cmd_vz if stance else None,
                "vx_lo": vx_lo,
                "vz_lo": vz_lo,
                "td_angle_cmd": _num(d, "td_angle_cmd"),
                "td_angle": _num(d, "td_angle"),
                "shove_correction": _num(d, "shove_correction"),
                "stance_s": (
                    stance.liftoff_t - stance.touchdown_t
                    if stance and stance.touchdown_t is not None
                    else None
                ),
            }
        )
        if t is not None:
            prev_t = t
    return rows


def _percentile(values: Sequence[float], q: float) -> float:
    v = sorted(values)
    if not v:
        return math.nan
    k = (len(v) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def _link_numbers(flight: Flight) -> dict[str, dict[str, Any]]:
    out = {}
    for topic, samples in sorted(flight.topics.items()):
        n = len(samples)
        entry: dict[str, Any] = {
            "messages": n,
            "rate_hz": n / flight.duration_s if flight.duration_s > 0 else None,
        }
        offsets = [smp.s + flight.start_ns / 1e9 - smp.pub_s for smp in samples]
        same_clock = bool(offsets) and abs(_percentile(offsets, 0.5)) < SAME_CLOCK_S
        if same_clock:
            ms = [1000 * o for o in offsets]
            entry.update(
                measure="latency",
                median_ms=_percentile(ms, 0.5),
                p95_ms=_percentile(ms, 0.95),
                max_ms=max(ms),
            )
        elif n >= 3:
            gaps = [1000 * (b.s - a.s) for a, b in zip(samples, samples[1:], strict=False)]
            med = _percentile(gaps, 0.5)
            entry.update(
                measure="inter-arrival",
                median_ms=med,
                p95_ms=_percentile(gaps, 0.95),
                max_ms=max(gaps),
                jitter_ms=math.sqrt(sum((g - med) ** 2 for g in gaps) / len(gaps)),
            )
        else:
            entry["measure"] = "none"
        out[topic] = entry
    return out


def review(messages: Iterable[LogRecord]) -> Review:
    """The numbers of a log: summary, per-hop rows, events and link statistics (pure)."""
    flight = messages if isinstance(messages, Flight) else Flight.from_messages(messages)
    states, truths = flight.get("state"), flight.get("truth")
    hops = _hop_rows(flight)
    events: list[tuple[float, str, str]] = []

    falls_truth = _rising_edges(truths, lambda d: d.get("fallen"))
    falls_state = _rising_edges(states, lambda d: d.get("phase") == "fallen")
    falls = falls_truth if truths else falls_state
    events += [(s, "fall", "fell (" + ("truth" if truths else "state phase") + ")") for s in falls]
    estops = _rising_edges(states, lambda d: d.get("estop"))
    events += [(s, "estop", "E-stop latched") for s in estops]
    requests = [smp for smp in flight.get("cmd/mode") if smp.data.get("mode") == "estop"]
    mode_changes = 0
    for a, b in zip(states, states[1:], strict=False):
        if a.data.get("mode") != b.data.get("mode"):
            mode_changes += 1
            events.append((b.s, "mode", f"mode {a.data.get('mode')} -> {b.data.get('mode')}"))
    losses = _link_loss_periods(flight)
    events += [(a, "link", f"link lost for {b - a:.2f} s") for a, b in losses]
    changes = flight.get("params/event")
    for smp in changes:
        d = smp.data
        events.append(
            (smp.s, "param", f"{d.get('name')} {d.get('old'):.6g} -> {d.get('new'):.6g} "
             f"(by {d.get('by') or 'unnamed'})")
        )  # fmt: skip
    for smp in flight.get("ack"):
        if smp.data.get("accepted") is False:
            events.append((smp.s, "ack", f"request refused: {smp.data.get('reason', '')}"))
    events.sort(key=lambda e: e[0])

    lost = 0
    seqs = [smp.data.get("seq") for smp in states]
    for a, b in zip(seqs, seqs[1:], strict=False):
        if isinstance(a, int) and isinstance(b, int) and b > a + 1:
            lost += b - a - 1
    errors = [r["error_x"] for r in hops if r["error_x"] is not None]
    summary: dict[str, Any] = {
        "robot": flight.robot,
        "start_unix_s": flight.start_ns / 1e9,
        "duration_s": flight.duration_s,
        "messages": sum(len(v) for v in flight.topics.values())
        + (1 if flight.info is not None else 0)
        + sum(flight.other_keys.values()),
        "hops": len(hops),
        "param_changes": len(changes),
        "hops_with_target": len(errors),
        "foot_error_mean_abs_m": sum(map(abs, errors)) / len(errors) if errors else None,
        "foot_error_max_abs_m": max(map(abs, errors)) if errors else None,
        "falls": len(falls),
        "falls_truth": len(falls_truth) if truths else None,
        "falls_state": len(falls_state) if states else None,
        "estops": len(estops),
        "estop_requests": len(requests),
        "mode_changes": mode_changes,
        "link_losses": len(losses),
        "link_lost_s": sum(b - a for a, b in losses),
        "state_rate_hz": len(states) / flight.duration_s if flight.duration_s > 0 else None,
        "state_messages_lost": lost,
    }
    return Review(flight, summary, hops, events, _link_numbers(flight))


# --- plots -------------------------------------------------------------------------------------


def _thin(xs: list, *more: list) -> tuple[list, ...]:
    step = max(1, math.ceil(len(xs) / MAX_PLOT_POINTS))
    return tuple(s[::step] for s in (xs, *more))


def _series(samples: Sequence[_Sample], key: str, scale: float = 1.0):
    ts, vs = [], []
    for smp in samples:
        v = _num(smp.data, key)
        if v is not None:
            ts.append(smp.s)
            vs.append(v * scale)
    return _thin(ts, vs)


def _figure(height: float = 3.2):
    from matplotlib.figure import Figure  # Agg/SVG canvases, no pyplot, no global backend

    fig = Figure(figsize=(10, height), dpi=100, layout="constrained")
    return fig, fig.add_subplot()


def _svg(fig, name: str) -> str:
    import matplotlib

    buf = io.StringIO()
    # Ids are hashes salted per plot: unique across the page's inline SVGs, same every run.
    with matplotlib.rc_context({"svg.hashsalt": f"hopper-report-{name}", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    text = buf.getvalue()
    text = text[text.index("<svg") :]  # no XML declaration or DOCTYPE inside HTML
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    # Inline in HTML the namespaces are implied (and their URLs would be the page's only ones).
    text = re.sub(r'\s+xmlns(:xlink)?="[^"]*"', "", text, count=2)
    # Every id prefixed with the plot's: glyphs and markers repeat across plots.
    prefix = re.sub(r"\W+", "-", name) + "-"
    text = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = re.sub(r"(href=\"|url\()#", lambda m: f"{m.group(1)}#{prefix}", text)
    return text.replace("<svg ", f'<svg role="img" aria-label="{html.escape(name)}" ', 1)


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="#666")


def _draw_terrain(ax, terrain: list, x0: float, x1: float) -> None:
    from matplotlib.patches import Polygon, Rectangle

    style = {"facecolor": "#d9cbb0", "edgecolor": "#8a7a5c", "linewidth": 0.8, "zorder": 1}
    for p in terrain:
        if not isinstance(p, dict):
            continue
        kind = p.get("kind")
        try:
            if kind == "ground":
                z = float(p.get("z", 0.0))
                ax.add_patch(Rectangle((x0, z - 0.05), x1 - x0, 0.05, **style))
            elif kind == "box":
                a, b = float(p["x_min"]), float(p["x_max"])
                zt = float(p["z_top"])
                zt1 = float(p.get("z_top_at_x_max", zt))
                zb = float(p.get("z_bottom", 0.0))
                ax.add_patch(Polygon([(a, zb), (b, zb), (b, zt1), (a, zt)], **style))
            elif kind in ("foam", "platform"):
                a, b, top = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
                depth = float(p.get("thickness", 0.06 if kind == "foam" else 0.02))
                color = "#f2d36b" if kind == "foam" else "#9bb7d4"
                s = dict(style, facecolor=color)
                ax.add_patch(Rectangle((a, top - depth), b - a, depth, **s))
            elif kind == "target":
                x, w = float(p["x"]), float(p.get("width", 0.03))
                ax.add_patch(Rectangle((x - w / 2, 0.0), w, 0.01, color="#c0392b", zorder=2))
        except (KeyError, TypeError, ValueError):
            continue  # a piece this page cannot draw: the rest still is


def _plot_trajectory(rv: Review) -> str:
    from matplotlib.colors import Normalize

    fig, ax = _figure(3.6)
    fl = rv.flight
    xs: list[float] = []
    for topic, label, style in (
        ("truth", "CG, truth", {"color": "#444", "linewidth": 1.0}),
        ("state", "CG, estimate", {"color": "#2a7ab0", "linewidth": 0.9, "linestyle": "--"}),
    ):
        samples = [s for s in fl.get(topic) if _num(s.data, "x") is not None]
        x = [_num(s.data, "x") for s in samples]
        z = [_num(s.data, "z") or 0.0 for s in samples]
        if x:
            x, z = _thin(x, z)
            ax.plot(x, z, label=label, **style)
            xs += [min(x), max(x)]
    plans = [s.data for s in fl.get("cmd/footholds")]
    holds = {
        (round(float(f["x"]), 4), round(float(f.get("z", 0.0)), 4))
        for d in plans
        for f in d.get("footholds", [])
        if isinstance(f, dict) and isinstance(f.get("x"), int | float)
    }
    if holds:
        hx, hz = zip(*sorted(holds), strict=True)
        ax.scatter(hx, hz, marker="s", s=70, facecolors="none", edgecolors="#c0392b",
                   linewidths=1.4, label="footholds (cmd/footholds)", zorder=4)  # fmt: skip
        xs += [min(hx), max(hx)]
    rows = [r for r in rv.hops if r["foot_x"] is not None]
    targeted = [r for r in rows if r["error_x"] is not None]
    free = [r for r in rows if r["error_x"] is None]
    if free:
        ax.scatter([r["foot_x"] for r in free], [r["foot_z"] or 0.0 for r in free], marker="x",
                   color="#888", s=25, label="footfalls, no target", zorder=5)  # fmt: skip
    if targeted:
        err = [abs(r["error_x"]) * 100 for r in targeted]
        sc = ax.scatter([r["foot_x"] for r in targeted], [r["foot_z"] or 0.0 for r in targeted],
                        c=err, cmap="plasma", norm=Normalize(0, max(max(err), 1.0)), s=36,
                        edgecolors="k", linewidths=0.4, label="footfalls, |error| colour",
                        zorder=6)  # fmt: skip
        fig.colorbar(sc, ax=ax, label="|foot error| (cm)", pad=0.01)
    xs += [r["foot_x"] for r in rows]
    if xs:
        pad = max(0.2, 0.05 * (max(xs) - min(xs)))
        x0, x1 = min(xs) - pad, max(xs) + pad
    else:
        x0, x1 = -1.0, 1.0
    _draw_terrain(ax, (fl.info or {}).get("terrain", []), x0, x1)
    ax.set_xlim(x0, x1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.grid(alpha=0.3)
    if xs:
        fig.legend(loc="outside upper center", fontsize=8, ncol=5, frameon=False)
    else:
        _no_data(ax, "no state or truth positions in this log")
    return _svg(fig, "trajectory")


def _plot_error_histogram(rv: Review) -> str:
    fig, ax = _figure(2.8)
    err = [r["error_x"] * 100 for r in rv.hops if r["error_x"] is not None]
    if err:
        bins = min(30, max(5, len(err) // 2))
        ax.hist(err, bins=bins, color="#2a7ab0", edgecolor="white")
        ax.axvline(0, color="k", linewidth=0.8)
    else:
        _no_data(ax, "no hop had a foothold target")
    ax.set_xlabel("foot error x = foot_x - target_x (cm)")
    ax.set_ylabel("hops")
    ax.grid(alpha=0.3)
    return _svg(fig, "foot error histogram")


def _plot_pitch(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    deg = 180 / math.pi
    t, v = _series(fl.get("truth"), "pitch", deg)
    if t:
        ax.plot(t, v, color="#444", linewidth=1.0, label="truth (Truth.pitch)")
    t2, v2 = _series(fl.get("state"), "pitch", deg)
    if t2:
        ax.plot(t2, v2, color="#2a7ab0", linewidth=0.9, linestyle="--",
                label="estimate (RobotState.pitch)")  # fmt: skip
    if t or t2:
        ax.legend(loc="upper right", fontsize=8)
    if not t:
        _no_data(ax, "no truth in this log" if t2 else "no pitch in this log")
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.grid(alpha=0.3)
    return _svg(fig, "pitch")


def _plot_velocity(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    drawn = False
    t, v = _series(fl.get("cmd/velocity"), "vx")
    if t:
        ax.step(t, v, where="post", color="#c0392b", linewidth=1.2,
                label="commanded (cmd/velocity vx)")  # fmt: skip
        drawn = True
    for topic, key, label, style in (
        ("state", "cmd_vx", "in force (RobotState.cmd_vx)", {"color": "#e67e22"}),
        ("truth", "vx", "truth (Truth.vx)", {"color": "#444"}),
        ("state", "vx", "estimate (RobotState.vx)", {"color": "#2a7ab0", "linestyle": "--"}),
    ):
        t, v = _series(fl.get(topic), key)
        if t:
            ax.plot(t, v, linewidth=0.9, label=label, **style)
            drawn = True
    if drawn:
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    else:
        _no_data(ax, "no velocities in this log")
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("vx (m/s)")
    ax.grid(alpha=0.3)
    return _svg(fig, "velocity")


def _plot_rate(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    n = max(1, math.ceil(fl.duration_s))
    # The last bin is as long as what is left of the log: its count is scaled to a rate.
    last = fl.duration_s - (n - 1) if fl.duration_s > n - 1 else 1.0
    for i, (topic, samples) in enumerate(sorted(fl.topics.items())):
        counts = [0.0] * n
        for smp in samples:
            counts[min(n - 1, int(smp.s))] += 1
        counts[-1] /= last
        edges = [*range(n), fl.duration_s if n > 1 else max(fl.duration_s, 1.0)]
        ax.step(edges, [*counts, counts[-1]], where="post", linewidth=1.1, label=topic,
                color=f"C{i % 10}")  # fmt: skip
    from matplotlib.ticker import FuncFormatter

    ax.set_yscale("symlog", linthresh=1)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))  # no mathtext: fast
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("messages per second")
    ax.grid(alpha=0.3)
    if fl.topics:
        ax.legend(loc="lower right", fontsize=8, ncol=4)
    return _svg(fig, "link rate")


def _plot_latency(rv: Review) -> str:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.6), dpi=100, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    fl = rv.flight
    lat = [t for t, e in rv.link.items() if e["measure"] == "latency"]
    for topic in lat:
        samples = fl.get(topic)
        t = [s.s for s in samples]
        ms = [1000 * (s.s + fl.start_ns / 1e9 - s.pub_s) for s in samples]
        t, ms = _thin(t, ms)
        top.plot(t, ms, marker=".", markersize=3, linewidth=0.6, label=topic)
    if lat:
        top.legend(loc="upper right", fontsize=8, ncol=3)
    else:
        _no_data(top, "no channel's publish time is on the recorder's clock")
    top.set_ylabel("latency (ms)")
    top.set_title("log time - publish time (channels on the recorder's clock)", fontsize=9)
    top.grid(alpha=0.3)
    for topic in ("state", "truth"):
        samples = fl.get(topic)
        if len(samples) >= 2 and rv.link[topic]["measure"] == "inter-arrival":
            # truth arrives with state from the simulator: one stream is enough
            t = [b.s for b in samples[1:]]
            ms = [1000 * (b.s - a.s) for a, b in zip(samples, samples[1:], strict=False)]
            t, ms = _thin(t, ms)
            bottom.plot(t, ms, linewidth=0.7, label=topic)
            break
    if bottom.lines:
        bottom.legend(loc="upper right", fontsize=8)
    else:
        _no_data(bottom, "no robot-clock stream to time")
    bottom.set_ylabel("inter-arrival (ms)")
    bottom.set_title("time between successive messages (robot-clock channels)", fontsize=9)
    bottom.set_xlabel("log time (s)")
    bottom.grid(alpha=0.3)
    return _svg(fig, "link latency")


# --- the page ----------------------------------------------------------------------------------

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1100px;
  padding: 16px 24px 40px; color: #222; background: #fff; }
h1 { font-size: 22px; margin: 8px 0 2px; } h2 { font-size: 17px; margin: 28px 0 6px;
  border-bottom: 1px solid #ddd; padding-bottom: 3px; }
.meta { color: #555; margin: 0 0 8px; }
.warn { background: #fff3cd; border: 1px solid #e0c36a; padding: 6px 10px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ddd; padding: 3px 7px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
td.na { color: #999; } .def { color: #555; text-align: left; font-size: 12px; }
.cards { display: flex; flex-wrap: wrap; gap: 8px; margin: 8px 0; }
.card { border: 1px solid #ddd; border-radius: 6px; padding: 6px 12px; min-width: 92px; }
.card b { display: block; font-size: 20px; } .card span { color: #555; font-size: 12px; }
.scroll { max-height: 420px; overflow: auto; display: inline-block; max-width: 100%; }
svg { max-width: 100%; height: auto; display: block; }
p.note { color: #555; font-size: 13px; margin: 4px 0; }
"""


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        text = f"{v:.{digits}f}"
        return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no -0.00
    return str(v)


def _cell(v: Any, digits: int = 3, scale: float = 1.0) -> str:
    if v is None:
        return '<td class="na">n/a</td>'
    if isinstance(v, float):
        v = v * scale
    return f"<td>{html.escape(_fmt(v, digits))}</td>"


_HOP_COLUMNS = (
    # (header, key, digits, scale)
    ("#", "n", 0, 1.0),
    ("hop", "hop", 0, 1.0),
    ("log time (s)", "time_s", 2, 1.0),
    ("target x (m)", "target_x", 3, 1.0),
    ("target z (m)", "target_z", 3, 1.0),
    ("foot x (m)", "foot_x", 3, 1.0),
    ("foot z (m)", "foot_z", 3, 1.0),
    ("error x (cm)", "error_x", 1, 100.0),
    ("vx cmd (m/s)", "vx_cmd", 2, 1.0),
    ("vx achieved (m/s)", "vx_lo", 2, 1.0),
    ("vz cmd (m/s)", "vz_cmd", 2, 1.0),
    ("vz achieved (m/s)", "vz_lo", 2, 1.0),
    ("TD pitch cmd (deg)", "td_angle_cmd", 1, 180 / math.pi),
    ("TD pitch (deg)", "td_angle", 1, 180 / math.pi),
    ("SHOVE (deg)", "shove_correction", 2, 180 / math.pi),
    ("stance (ms)", "stance_s", 0, 1000.0),
)


def _hop_table(rows: list[dict[str, Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h, *_ in _HOP_COLUMNS)
    body = "\n".join(
        '<tr class="hop">' + "".join(_cell(r[k], d, s) for _, k, d, s in _HOP_COLUMNS) + "</tr>"
        for r in rows
    )
    return f'<table id="hop-table"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _summary_section(rv: Review) -> str:
    """The headline numbers as cards (each with its definition as a tooltip)."""
    s = rv.summary
    err = s["foot_error_mean_abs_m"]
    err_text = "n/a" if err is None else f"{err * 100:.1f} cm"
    rate = s["state_rate_hz"]
    cards = [
        ("duration_s", "duration", f"{s['duration_s']:.1f} s"),
        ("hops", "hops", s["hops"]),
        ("falls", "falls", s["falls"]),
        ("estops", "E-stops", s["estops"]),
        ("mode_changes", "mode changes", s["mode_changes"]),
        ("link_losses", "link losses", s["link_losses"]),
        ("foot_error_mean_abs_m", "mean |foot error|", err_text),
        ("state_rate_hz", "state rate", "n/a" if rate is None else f"{rate:.0f} Hz"),
    ]
    card_html = "".join(
        f'<div class="card" data-key="{key}" title="{html.escape(SUMMARY_DEFINITIONS[key])}">'
        f"<b>{html.escape(str(v))}</b><span>{html.escape(label)}</span></div>"
        for key, label, v in cards
    )
    return (
        f'<section id="summary"><h2>Session summary</h2><div class="cards">{card_html}</div>'
        '<p class="note">Every number with its definition: <a href="#numbers">at the end'
        "</a>.</p></section>"
    )


def _numbers_section(rv: Review) -> str:
    s = rv.summary
    digits = {"duration_s": 3, "link_lost_s": 2, "state_rate_hz": 1}
    rows = "\n".join(
        f'<tr id="summary-{k}"><td class="l">{k}</td>{_cell(s[k], digits.get(k, 3))}'
        f'<td class="def">{html.escape(d)}</td></tr>'
        for k, d in SUMMARY_DEFINITIONS.items()
    )
    return (
        '<section id="numbers"><h2>The numbers, defined</h2>'
        '<table id="summary-table"><thead><tr><th class="l">number</th><th>value</th>'
        f'<th class="l">defined as</th></tr></thead><tbody>{rows}</tbody></table></section>'
    )


def _events_section(rv: Review) -> str:
    if not rv.events:
        body = (
            '<p class="note">No falls, E-stops, mode changes, parameter changes, refusals or '
            "link losses.</p>"
        )
    else:
        trs = "\n".join(
            f'<tr class="event {html.escape(kind)}"><td>{t:.2f}</td>'
            f'<td class="l">{html.escape(kind)}</td><td class="l">{html.escape(text)}</td></tr>'
            for t, kind, text in rv.events
        )
        body = (
            '<div class="scroll"><table id="event-table"><thead><tr><th>log time (s)</th>'
            f'<th class="l">kind</th><th class="l">what</th></tr></thead><tbody>{trs}'
            "</tbody></table></div>"
        )
    return f'<section id="events"><h2>Events</h2>{body}</section>'


def _link_section(rv: Review, rate_svg: str, latency_svg: str) -> str:
    trs = []
    for topic, e in rv.link.items():
        if e["measure"] == "latency":
            what = "latency: log time - publish time (the sender's Unix time)"
        elif e["measure"] == "inter-arrival" and topic in _EVENT_TOPICS:
            what = "events, not a periodic stream: time between them (robot clock)"
        elif e["measure"] == "inter-arrival":
            what = (
                "inter-arrival time (publish time is the robot's clock, not comparable); "
                f"jitter (rms about the median) {e['jitter_ms']:.1f} ms"
            )
        else:
            what = "too few messages to time"
        trs.append(
            f'<tr><td class="l">{html.escape(topic)}</td>{_cell(e["messages"])}'
            f"{_cell(e['rate_hz'], 1)}{_cell(e.get('median_ms'), 1)}{_cell(e.get('p95_ms'), 1)}"
            f'{_cell(e.get("max_ms"), 1)}<td class="def">{html.escape(what)}</td></tr>'
        )
    table = (
        '<table id="link-table"><thead><tr><th class="l">channel</th><th>messages</th>'
        "<th>mean rate (1/s)</th><th>median (ms)</th><th>p95 (ms)</th><th>max (ms)</th>"
        f'<th class="l">timed as</th></tr></thead><tbody>{"".join(trs)}</tbody></table>'
    )
    return (
        '<section id="link"><h2>Link</h2>'
        '<p class="note">Messages received per second of log time, per channel.</p>'
        f'<figure id="plot-rate">{rate_svg}</figure>'
        '<p class="note">Latency is log (receive) time minus publish time, shown only for '
        "channels whose publish time is the sender's Unix time (commands' t_sent, LinkStats' "
        "t): the recorder's and the sender's clocks are then comparable (same machine, or "
        "synchronised). Robot messages carry the robot's own clock, so for them the page shows "
        "the time between successive arrivals instead (its spread is the jitter).</p>"
        f'<figure id="plot-latency">{latency_svg}</figure>{table}</section>'
    )


def render_html(rv: Review, *, title: str, cut_short: str | None = None) -> str:
    """The whole page for a review (one string, nothing external)."""
    fl = rv.flight
    info = fl.info or {}
    start = datetime.fromtimestamp(fl.start_ns / 1e9, tz=UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    meta = [f"robot {fl.robot or 'n/a'}", f"recorded from {start}"]
    for key in ("kind", "scenario", "controller", "estimation"):
        if isinstance(info.get(key), str):
            meta.append(f"{key} {info[key]}")
    if fl.info is None:
        meta.append("no info message (terrain not drawn)")
    warn = ""
    if cut_short:
        warn = (
            f'<p class="warn">The log ends early: {html.escape(cut_short)}. The review covers '
            "the messages before that point; <code>hopper record --repair FILE</code> rewrites "
            "a log cut short as a whole one.</p>"
        )
    if fl.other_keys:
        others = ", ".join(f"{k} ({n})" for k, n in sorted(fl.other_keys.items()))
        warn += f'<p class="note">Not reviewed (other keys): {html.escape(others)}</p>'
    na_note = (
        "n/a: the log does not tell. A row describes a touchdown and the stance and flight "
        "that led to it: the target and error come from the HopEvent (no target: n/a); the "
        "achieved takeoff velocity is its vx_lo/vz_lo (n/a for the first touchdown after a "
        "start or reset, which has no liftoff before it); the commanded one is RobotState's "
        "cmd_vx/cmd_vz in force at the last stance sample before that liftoff, and the stance "
        "time runs from the estimator's touchdown to that liftoff (RobotState.phase), n/a when "
        "the state stream does not show that stance (its resolution is one state period); SHOVE "
        "is the correction after that liftoff (0 with SHOVE off)."
    )
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>Flight review: {html.escape(title)}</h1>",
        f'<p class="meta">{html.escape(" · ".join(meta))}</p>',
        warn,
        _summary_section(rv),
        _events_section(rv),
        '<section id="trajectory"><h2>Trajectory (x-z)</h2>'
        '<p class="note">CG path (truth and estimate), terrain from the robot\'s info, the '
        "foothold targets sent and each footfall, coloured by its foot error.</p>"
        f'<figure id="plot-trajectory">{_plot_trajectory(rv)}</figure></section>',
        f'<section id="hops"><h2>Hops ({len(rv.hops)})</h2><p class="note">{na_note}</p>'
        f'<div class="scroll">{_hop_table(rv.hops)}</div></section>',
        '<section id="foot-error"><h2>Foot error</h2>'
        f'<figure id="plot-foot-error">{_plot_error_histogram(rv)}</figure></section>',
        '<section id="pitch"><h2>Pitch: estimate vs truth</h2>'
        f'<figure id="plot-pitch">{_plot_pitch(rv)}</figure></section>',
        '<section id="velocity"><h2>Velocity: command vs estimate</h2>'
        f'<figure id="plot-velocity">{_plot_velocity(rv)}</figure></section>',
        _link_section(rv, _plot_rate(rv), _plot_latency(rv)),
        _numbers_section(rv),
        '<p class="note">Made by <code>hopper report</code>. Controllers and SHOVE after J. '
        'Yim, "Hopping Control and Estimation for a High-performance Monopedal Robot, '
        'Salto-1P", PhD dissertation, UC Berkeley, 2020.</p>',
        "</body></html>",
    ]
    return "\n".join(parts)


def write_report(path: str | Path, out: str | Path | None = None) -> tuple[Path, Review]:
    """Read the log at ``path``, write its page to ``out`` (default: ``path`` with .html)."""
    path = Path(path)
    out = Path(out) if out is not None else path.with_suffix(".html")
    if not out.parent.is_dir():  # said before the work of reading and drawing
        raise ReportError(f"cannot write {out}: no folder {out.parent}")
    if out.is_dir():
        raise ReportError(f"cannot write {out}: it is a directory")
    messages, cut_short = read_messages(path)
    rv = review(messages)
    page = render_html(rv, title=path.name, cut_short=cut_short)
    try:
        out.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"cannot write {out}: {exc.strerror or exc}") from None
    if cut_short:
        print(f"hopper report: warning: {path} ends early ({cut_short})", file=sys.stderr)
    return out, rv


def run_report(args: argparse.Namespace) -> int:
    """``hopper report FILE [--out HTML]``: 0 when written, 2 (one error line) when not."""
    try:
        out, rv = write_report(args.file, args.out)
    except ReportError as exc:
        print(f"hopper report: error: {exc}", file=sys.stderr)
        return 2
    s = rv.summary
    print(
        f"{out}: {s['duration_s']:.1f} s, {s['hops']} hops, {s['falls']} falls, "
        f"{s['estops']} E-stops, {s['link_losses']} link losses"
    )
    return 0
