"""``hopper replay FILE``: a flight log played back as a robot side, like ``hopper sim``.

It republishes the robot-to-station keys of the log (state, truth, hop, ack, link; never
``cmd/*``, nor the pilot lease: no ``lease`` state and no Ack of a lease request, since a
recording grants nobody the lease; who held it at the replayed time goes in the status as
``pilot`` instead) in the catalogue's binary form at their recorded pace
(log-time spacing / speed), holds the liveliness token ``hopper/{robot}/alive`` and answers
``hopper/{robot}/info`` with the recorded description marked ``"kind": "replay"``, so the
station and ``hopper echo`` see it like a live robot. It takes no commands.

Its own keys are JSON and sit outside ``hopper/{robot}/**`` (so a recorder or an echo of
``hopper/salto/**``, which decode the binary catalogue, never meet them):

* ``hopper-replay/{robot}/control``: queryable. The query's payload is one JSON object:
  ``{"cmd": "play"}``, ``{"cmd": "pause"}``, ``{"cmd": "speed", "speed": 2.0}``,
  ``{"cmd": "seek", "t": 12.5}`` (seconds from the log's start) or ``{"cmd": "status"}``
  (also an empty payload). The reply is the status after the command; a bad command gets an
  error reply ``{"error": "..."}``. A seek publishes at once the newest state, truth and link
  message at or before that time (playing or paused), then playback goes on from there.
* ``hopper-replay/{robot}/status``: JSON published at ``STATUS_HZ`` and after each command:
  ``{"t": s, "duration": s, "playing": bool, "speed": x, "loop": bool, "file": name,
  "pilot": name, "params_version": n}``: ``pilot`` is the recorded lease holder's name at
  ``t`` (``""``: nobody held it; ``null``: the log has no lease record, e.g. it was recorded
  before protocol 3); ``params_version`` the recorded robot's parameter version in force at
  ``t`` (``null``: the log holds no parameters).

A log with live parameters is also answered on ``hopper/{robot}/params/list``: the
parameters in force at the replay's cursor (the start set with the recorded changes up to
``t``, ``flightlog._params_at``), marked ``"replay": {"changes": n}``. There is no
``params/set``: a replay is read only.

At the end of the log it starts again with ``--loop``; else it pauses there (still up, so the
station can seek back; ``play`` then starts from the beginning).
"""

from __future__ import annotations

import json
import math
import queue
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from flightlog._params_at import ParamsInLog
from flightlog._seq_gaps import ROBOT_SENT
from robot_link import (
    Ack,
    LeaseState,
    LinkStats,
    MessageError,
    ParamChanged,
    ParamSetAnswered,
    RobotState,
    Topics,
    Truth,
    encode,
    from_json_dict,
    message_type_for_key,
    open_session,
    robot_side_config,
)
from robot_link.robot_side.core import RobotSide, RobotSideError

READ_ONLY = (LeaseState,)
"""Read from the log as it plays, never republished: the recorded pilot goes in the status."""
PARAM_EVENTS = (ParamChanged, ParamSetAnswered)
"""Never republished: a replay answers ``params/list`` at its cursor instead."""
REPLAYED = tuple(cls for cls in ROBOT_SENT if cls not in READ_ONLY + PARAM_EVENTS)
"""The message types a replay republishes: what a robot side sends (no commands), but the
lease."""
HELD = (RobotState, Truth, LinkStats, LeaseState)
"""After a seek, the newest message of each of these at or before the new time goes out at
once, so a paused replay shows the robot where the log had it."""
HELD_WINDOW_S = 2.0
"""How far back a seek looks for those messages, s."""
STATUS_HZ = 5.0
"""Replay status messages per second."""
MAX_SPEED = 100.0
"""Largest playback speed factor."""
LAG_RESET_S = 0.5
"""Further behind the recorded pace than this (a busy machine), playback re-anchors instead
of sending the backlog in a burst."""


def control_key(robot: str) -> str:
    """The replay's control queryable: ``hopper-replay/{robot}/control``."""
    Topics(robot)  # validates the robot id
    return f"hopper-replay/{robot}/control"


def status_key(robot: str) -> str:
    """Where the replay publishes its position: ``hopper-replay/{robot}/status``."""
    Topics(robot)
    return f"hopper-replay/{robot}/status"


class LogError(ValueError):
    """A file that cannot be replayed (missing, not MCAP, cut short, no robot keys)."""


# -- reading the log ------------------------------------------------------------------------


@dataclass
class FlightLog:
    """An MCAP flight log opened for replay: what is in it, and its messages by time."""

    path: Path
    robot: str
    start_ns: int
    end_ns: int
    info: dict | None
    """The recorded ``hopper/{robot}/info`` description (None if the log has none)."""
    counts: dict[str, int] = field(default_factory=dict)
    """Messages per replayed key."""

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def keys(self) -> list[str]:
        """The replayed keys present in the log."""
        return sorted(self.counts)

    @classmethod
    def open(cls, path: str | Path) -> FlightLog:
        """Read what the log holds; raises :class:`LogError` naming what is wrong."""
        path = Path(path)
        if not path.exists():
            raise LogError(f"{path}: no such file")
        if not path.is_file():
            raise LogError(f"{path}: not a file")
        try:
            return cls._scan(path)
        except LogError:
            raise
        except Exception as exc:  # mcap raises several kinds on a damaged file
            raise LogError(f"{path}: not a readable MCAP flight log ({_reason(exc)})") from None

    @classmethod
    def _scan(cls, path: Path) -> FlightLog:
        from mcap.reader import make_reader

        with path.open("rb") as f:
            magic = f.read(8)
            if not magic:
                raise LogError(f"{path}: empty file")
            if magic != b"\x89MCAP0\r\n":
                raise LogError(f"{path}: not an MCAP file (no MCAP magic at its start)")
            f.seek(0)
            reader = make_reader(f)
            try:
                summary = reader.get_summary()
            except Exception:
                raise LogError(
                    f"{path}: cut short (no MCAP footer: the recorder was killed?); "
                    f"rewrite it whole with `hopper record --repair {path}`"
                ) from None
            stats = summary.statistics if summary is not None else None
            channels = summary.channels if summary is not None else {}
            if stats is not None and channels and stats.message_count:
                counts = {
                    channels[cid].topic: n
                    for cid, n in stats.channel_message_counts.items()
                    if cid in channels
                }
                start_ns, end_ns = stats.message_start_time, stats.message_end_time
            else:  # no statistics: count by reading it all
                counts, start_ns, end_ns = {}, None, None
                for _schema, channel, message in reader.iter_messages(log_time_order=False):
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
                    t = message.log_time
                    start_ns = t if start_ns is None else min(start_ns, t)
                    end_ns = t if end_ns is None else max(end_ns, t)
            robots = sorted({k.split("/")[1] for k in counts if _is_robot_key(k)})
            if not robots:
                raise LogError(f"{path}: no hopper/ROBOT/... messages in this log")
            if len(robots) > 1:
                raise LogError(f"{path}: holds several robots ({', '.join(robots)}); one only")
            robot = robots[0]
            topics = Topics(robot)
            info = None
            if counts.get(topics.info):
                for _schema, _channel, message in reader.iter_messages(topics=[topics.info]):
                    try:
                        info = json.loads(message.data)
                    except ValueError:
                        raise LogError(f"{path}: its {topics.info} message is not JSON") from None
                    break
            replayed = {k: n for k, n in counts.items() if _replayed_type(k) is not None}
            if not any(_replayed_type(k) in REPLAYED for k in replayed):
                raise LogError(f"{path}: no robot telemetry (state, truth, hop, ack, link) in it")
            if start_ns is None or end_ns is None:
                raise LogError(f"{path}: no messages")
            return cls(
                path, robot, start_ns, end_ns, info if isinstance(info, dict) else None, replayed
            )

    def messages(self, after_ns: int) -> Iterator[tuple[str, int, bytes]]:
        """(key, log time ns, JSON data) of the replayed keys from log time AFTER_NS on (at or
        after), in log-time order. Opens its own file handle."""
        from mcap.reader import make_reader

        with self.path.open("rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(
                topics=self.keys, start_time=after_ns
            ):
                yield channel.topic, message.log_time, message.data

    def newest_at(self, t_ns: int, keys: list[str]) -> dict[str, tuple[int, bytes]]:
        """For each of KEYS, its newest message at or before log time T_NS (within
        ``HELD_WINDOW_S``): key -> (log time ns, JSON data)."""
        from mcap.reader import make_reader

        found: dict[str, tuple[int, bytes]] = {}
        keys = [k for k in keys if k in self.counts]
        if not keys:
            return found
        with self.path.open("rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(
                topics=keys, start_time=t_ns - int(HELD_WINDOW_S * 1e9), end_time=t_ns + 1
            ):
                found[channel.topic] = (message.log_time, message.data)
        return found


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _is_robot_key(key: str) -> bool:
    parts = key.split("/")
    return len(parts) >= 3 and parts[0] == "hopper" and bool(parts[1])


def _replayed_type(key: str) -> type | None:
    if not _is_robot_key(key):
        return None
    try:
        cls = message_type_for_key(key)
    except MessageError:
        return None
    return cls if cls in REPLAYED or cls in READ_ONLY else None


def replay_info(log: FlightLog) -> dict[str, Any]:
    """The ``info`` a replay answers: the recorded one, marked as a replay."""
    info = dict(log.info) if log.info is not None else {"robot": log.robot}
    recorded_kind = info.get("kind")
    info["kind"] = "replay"
    info["replay"] = {
        "file": str(log.path),
        "duration_s": round(log.duration_s, 6),
        "recorded_kind": recorded_kind,
        "control": control_key(log.robot),
        "status": status_key(log.robot),
    }
    if log.info is None:
        info["has_truth"] = Topics(log.robot).truth in log.counts
    return info


# -- playing --------------------------------------------------------------------------------


class CommandError(ValueError):
    """A replay control command that cannot be applied."""


def parse_command(payload: bytes) -> dict[str, Any]:
    """A control query's payload -> ``{"cmd": ..., ...}`` (empty: status); raises
    :class:`CommandError` naming what is wrong."""
    if not payload.strip():
        return {"cmd": "status"}
    try:
        cmd = json.loads(payload)
    except ValueError as exc:
        raise CommandError(f"not JSON: {exc}") from None
    if not isinstance(cmd, dict) or not isinstance(cmd.get("cmd"), str):
        raise CommandError('expected a JSON object like {"cmd": "seek", "t": 12.5}')
    name = cmd["cmd"]
    if name in ("play", "pause", "status"):
        return {"cmd": name}
    if name == "speed":
        speed = cmd.get("speed")
        if not _number(speed) or not 0 < speed <= MAX_SPEED:
            raise CommandError(f"speed must be a number in (0, {MAX_SPEED:g}], got {speed!r}")
        return {"cmd": "speed", "speed": float(speed)}
    if name == "seek":
        t = cmd.get("t")
        if not _number(t):
            raise CommandError(f"seek needs t, seconds from the log's start, got {t!r}")
        return {"cmd": "seek", "t": float(t)}
    raise CommandError(f"unknown command {name!r}: play, pause, speed, seek or status")


def _number(value: object) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


@dataclass
class _Pending:
    command: dict[str, Any]
    done: threading.Event = field(default_factory=threading.Event)
    status: dict[str, Any] | None = None


class Replayer:
    """Plays one log on one Zenoh session. ``run()`` until ``stop()``; all publishing and
    file reading happen on the thread that runs it, commands are handed to it."""

    def __init__(
        self,
        session: zenoh.Session,
        log: FlightLog,
        *,
        speed: float = 1.0,
        start_s: float = 0.0,
        loop: bool = False,
    ) -> None:
        self.log = log
        self.topics = Topics(log.robot)
        self.speed = speed
        self.loop = loop
        self.playing = True
        self.published = 0
        """Messages republished so far."""
        self.bad = 0
        """Log messages that did not rebuild into a catalogue message (skipped)."""
        self._info = replay_info(log)
        self.params = ParamsInLog.from_log(log.path, log.robot)
        """The recorded parameters (None: the log has none), answered at the cursor."""
        self._stop = threading.Event()
        self._commands: queue.SimpleQueue[_Pending] = queue.SimpleQueue()
        self._types = {k: _replayed_type(k) for k in log.keys}
        self._pubs = {
            k: session.declare_publisher(k) for k in log.keys if self._types[k] in REPLAYED
        }
        has_lease = any(t in READ_ONLY for t in self._types.values())
        self.pilot: str | None = "" if has_lease else None
        """The recorded lease holder's name at the replayed time ("": nobody; None: the log
        has no lease record). A seek keeps it until a recorded LeaseState (2 Hz) says."""
        self._status_pub = session.declare_publisher(status_key(log.robot))
        self._pos_ns = log.start_ns  # log time reached (paused: where it stands)
        self._anchor_wall = time.monotonic()
        self._anchor_log = log.start_ns
        self._it: Iterator[tuple[str, int, bytes]] | None = None
        self._next: tuple[str, int, bytes] | None = None
        self._at_end = False
        self._seek(start_s)
        # info and alive from the robot side's core; never beside a live robot of this name
        self._side = RobotSide(
            session,
            log.robot,
            info=lambda: self._info,
            publishes=(),
            clock=lambda: 0.0,
            name="hopper replay",
            exclusive=True,
        )
        self._control_q = session.declare_queryable(control_key(log.robot), self._answer_control)
        self._params_q = (
            session.declare_queryable(self.topics.params_list, self._answer_params)
            if self.params is not None
            else None
        )

    # -- Zenoh callbacks: hand off and wait ---------------------------------------------------

    def _answer_control(self, query: zenoh.Query) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            command = parse_command(payload)
        except CommandError as exc:
            query.reply_err(json.dumps({"error": str(exc)}).encode())
            return
        pending = _Pending(command)
        self._commands.put(pending)
        if pending.done.wait(2.0) and pending.status is not None:
            query.reply(query.key_expr, json.dumps(pending.status).encode())
        else:
            query.reply_err(json.dumps({"error": "the replay did not answer in 2 s"}).encode())

    def _answer_params(self, query: zenoh.Query) -> None:
        """The parameters in force at the cursor (read-only data: no hand-off needed)."""
        assert self.params is not None
        query.reply(query.key_expr, json.dumps(self.params.at(self._position())).encode())

    # -- the playing thread -------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """Where the replay stands: t and duration (s), playing, speed, loop, file."""
        return {
            "t": round((self._position() - self.log.start_ns) / 1e9, 6),
            "duration": round(self.log.duration_s, 6),
            "playing": self.playing,
            "speed": self.speed,
            "loop": self.loop,
            "file": self.log.path.name,
            "pilot": self.pilot,
            "params_version": (
                self.params.version_at(self._position()) if self.params is not None else None
            ),
        }

    def _position(self) -> int:
        if not self.playing:
            return self._pos_ns
        now = self._anchor_log + int((time.monotonic() - self._anchor_wall) * self.speed * 1e9)
        return min(max(now, self._pos_ns), self.log.end_ns)

    def _reanchor(self) -> None:
        self._anchor_wall = time.monotonic()
        self._anchor_log = self._pos_ns

    def _seek(self, t_s: float) -> None:
        t_s = min(max(t_s, 0.0), self.log.duration_s)
        pos = self.log.start_ns + round(t_s * 1e9)
        held = [k for k in self.log.keys if self._types[k] in HELD]
        for key, (_t, data) in sorted(
            self.log.newest_at(pos, held).items(), key=lambda kv: kv[1][0]
        ):
            self._publish(key, data)
        self._pos_ns = pos
        self._it = self.log.messages(pos + 1)
        self._advance()
        self._at_end = self._next is None
        self._reanchor()

    def _advance(self) -> None:
        """The next message to play (None: the end, or a damaged part, said once)."""
        try:
            self._next = next(self._it, None) if self._it is not None else None
        except Exception as exc:  # a damaged chunk: play what came before it
            self._next = None
            t = (self._pos_ns - self.log.start_ns) / 1e9
            print(
                f"hopper replay: {self.log.path.name} is damaged after {t:.2f} s "
                f"({_reason(exc)}): treated as its end",
                file=sys.stderr,
                flush=True,
            )

    def _publish(self, key: str, data: bytes) -> None:
        try:
            fields = json.loads(data)
            if self._types[key] is Ack and fields.get("answers") == "lease":
                return  # a recorded lease grant must not look like one to a live client
            msg = from_json_dict(self._types[key], fields)
            if isinstance(msg, LeaseState):  # who piloted then: the status says it
                self.pilot = msg.holder_name if msg.holder else ""
                return
            self._pubs[key].put(encode(msg))
        except (ValueError, MessageError) as exc:
            self.bad += 1
            if self.bad == 1:
                print(
                    f"hopper replay: skipping log messages that do not rebuild ({key}: {exc})",
                    file=sys.stderr,
                    flush=True,
                )
            return
        self.published += 1

    def _apply(self, command: dict[str, Any]) -> None:
        name = command["cmd"]
        if name == "play" and not self.playing:
            if self._at_end:
                self._seek(0.0)
            self.playing = True
            self._reanchor()
        elif name == "pause" and self.playing:
            self._pos_ns = self._position()
            self.playing = False
        elif name == "speed":
            self._pos_ns = self._position()
            self.speed = command["speed"]
            self._reanchor()
        elif name == "seek":
            self._seek(command["t"])

    def _publish_status(self) -> None:
        self._status_pub.put(json.dumps(self.status()).encode())

    def stop(self) -> None:
        self._stop.set()
        self._commands.put(_Pending({"cmd": "status"}))  # wake the thread

    def run(self) -> None:
        """Play until ``stop()``: messages at their recorded pace, commands as they come."""
        next_status = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_status:
                self._publish_status()
                next_status = now + 1.0 / STATUS_HZ
            wait = next_status - now
            if self.playing and self._next is not None:
                key, t_ns, data = self._next
                due = self._anchor_wall + (t_ns - self._anchor_log) / 1e9 / self.speed
                if due <= now:
                    if now - due > LAG_RESET_S:  # far behind: do not burst the backlog
                        self._anchor_wall += now - due
                    self._publish(key, data)
                    self._pos_ns = t_ns
                    self._advance()
                    continue
                wait = min(wait, due - now)
            elif self.playing:  # the end of the log
                self._pos_ns = self.log.end_ns
                if self.loop:
                    self._seek(0.0)
                    continue
                self.playing = False
                self._at_end = True
                print(
                    "Replay: end of the log, paused (seek or play to go on; Ctrl-C quits)",
                    file=sys.stderr,
                    flush=True,
                )
                self._publish_status()
                continue
            try:
                pending = self._commands.get(timeout=max(0.0, wait))
            except queue.Empty:
                continue
            try:
                self._apply(pending.command)
            finally:
                pending.status = self.status()
                pending.done.set()
            self._publish_status()
            next_status = time.monotonic() + 1.0 / STATUS_HZ

    def close(self) -> None:
        self._side.close()
        self._control_q.undeclare()
        if self._params_q is not None:
            self._params_q.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self._status_pub.undeclare()


@dataclass(frozen=True, kw_only=True)
class ReplayOptions:
    """How ``hopper replay`` runs (the command line builds it from its flags)."""

    file: str
    """The MCAP flight log."""
    speed: float = 1.0
    """Playback speed, x real time (0 < speed <= MAX_SPEED)."""
    start: float = 0.0
    """Where to start, s from the log's start."""
    loop: bool = False
    """Start again at the end instead of pausing."""
    listen: str | None = None
    """Zenoh listen endpoint(s) (default tcp/127.0.0.1:7447)."""
    connect: str | None = None
    """Zenoh endpoint(s) to connect to."""
    zenoh_config: str | None = None
    """A full Zenoh JSON5 config file."""


def run_replay(options: ReplayOptions) -> int:
    """``hopper replay``: check the file and options, then play until Ctrl-C or SIGTERM."""

    def fail(message: str) -> int:
        print(f"hopper replay: error: {message}", file=sys.stderr, flush=True)
        return 2

    if not (math.isfinite(options.speed) and 0 < options.speed <= MAX_SPEED):
        return fail(f"--speed must be in (0, {MAX_SPEED:g}], got {options.speed:g}")
    try:
        log = FlightLog.open(options.file)
    except LogError as exc:
        return fail(str(exc))
    if not (math.isfinite(options.start) and 0 <= options.start <= log.duration_s):
        return fail(f"--start {options.start:g} is outside the log (0 to {log.duration_s:.1f} s)")
    cfg = robot_side_config(
        listen=options.listen, connect=options.connect, config_file=options.zenoh_config
    )
    with open_session(cfg) as session:
        try:
            replayer = Replayer(
                session, log, speed=options.speed, start_s=options.start, loop=options.loop
            )
        except (LogError, RobotSideError) as exc:
            return fail(str(exc))
        print(
            f"Replay: {log.path.name}, robot {log.robot!r}, {log.duration_s:.1f} s "
            f"({', '.join(k.split('/', 2)[2] for k in log.keys if _replayed_type(k) in REPLAYED)})"
            f", speed {options.speed:g}, "
            f"listening on {options.listen or 'tcp/127.0.0.1:7447'}",
            flush=True,
        )
        try:
            replayer.run()
        finally:
            replayer.close()
    return 0
