"""The review of a flight log, for ``hopper report`` and ``hopper report A B``:
:func:`read_messages` reads a log (the one I/O here), :func:`review` turns its messages into
numbers (pure: a summary keyed as in :data:`SUMMARY_DEFINITIONS`, one row per hop, the
events, link statistics). :mod:`flightlog._report_page` draws them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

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
    "param_sets": "ParamSetAnswered messages: a parameter set the robot side answered "
    "(applied, pending, unchanged or refused), whoever sent it",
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


def _g(value: Any) -> str:
    """A number as the report prints parameters (6 significant digits); anything else as
    ``?`` (a log written by another tool)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return "?"
    return f"{value:.6g}"


def param_set_text(d: Any) -> str:
    """One ParamSetAnswered's JSON form in the Events table's words: ``shove.k_x 0.03 asked
    by NAME (set #4): applied 0.03`` (``pending``, ``unchanged``, ``refused``; ``, clamped``;
    the reason in parentheses). Any JSON value gives a line, never an error."""
    d = d if isinstance(d, dict) else {}

    def text(key: str, default: str) -> str:
        v = d.get(key)
        return v if isinstance(v, str) and v else default

    seq = d.get("command_seq")
    number = f" (set #{seq})" if isinstance(seq, int) and not isinstance(seq, bool) else ""
    status = text("status", "?")
    answer = f"{status} {_g(d.get('value'))}" if status != "refused" else "refused"
    clamped = ", clamped" if d.get("clamped") is True else ""
    reason = f" ({text('reason', '')})" if text("reason", "") else ""
    return (
        f"{text('name', '?')} {_g(d.get('requested'))} asked by {text('sender', 'unnamed')}"
        f"{number}: {answer}{clamped}{reason}"
    )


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
            (smp.s, "param", f"{d.get('name')} {_g(d.get('old'))} -> {_g(d.get('new'))} "
             f"(by {d.get('by') or 'unnamed'})")
        )  # fmt: skip
    sets = flight.get("params/answered")
    events += [(smp.s, "set", param_set_text(smp.data)) for smp in sets]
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
        "param_sets": len(sets),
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
