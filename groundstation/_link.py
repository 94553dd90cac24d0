"""The station's side of the Zenoh link: latest telemetry in, operator commands out."""

from __future__ import annotations

import collections
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import zenoh

from robot_link import (
    Ack,
    Answered,
    DecodeError,
    Foothold,
    FootholdPlan,
    HopEvent,
    LinkStats,
    ModeCommand,
    ModeRequest,
    ParamAnswer,
    ParamChanged,
    ParamSet,
    RobotState,
    Topics,
    Truth,
    VelocityCommand,
    decode,
    encode,
)
from robot_link.params_link import list_params, send_param_set
from robot_link.zenoh_link import MODE_QOS

T = TypeVar("T")
Signer = Callable[[T], T]
"""Signs a command with the pilot lease's key (``LeaseClient.sign``)."""


@dataclass(frozen=True)
class LinkStatus:
    """What the HUD shows about the link."""

    alive: bool
    """The robot-side liveliness token is present."""
    state_age_s: float | None
    """Seconds since the last RobotState arrived (None: never)."""
    state_rate_hz: float
    """RobotState messages per second over the last second."""
    lost: int
    """RobotState messages missing from the sequence since start."""
    bad_messages: int
    """Undecodable messages dropped."""
    radio: LinkStats | None = None
    """The radio adapter's link statistics, if one published them in the last 2 s."""
    telemetry: bool = True
    """False: the robot's ``info`` says it streams no telemetry (salto1p firmware)."""
    max_gap_s: float | None = None
    """The longest wait between two RobotStates over the last ``QUALITY_WINDOW_S``, s (None:
    fewer than two arrived): how stale the picture got."""
    rtt_p50_ms: float | None = None
    """Command round trip (a velocity command sent -> the first RobotState echoing its seq),
    median over the last ``QUALITY_WINDOW_S``, ms (None: no command echoed there)."""
    rtt_p99_ms: float | None = None
    """The same, 99th percentile, ms."""
    rtt_samples: int = 0
    """Round trips timed over the last ``QUALITY_WINDOW_S``."""


QUALITY_WINDOW_S = 10.0
"""The HUD's link-quality figures (round trip, longest state gap) cover this long, s."""


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile ``q`` (0..1) of an ascending, non-empty sequence."""
    rank = max(1, math.ceil(q * len(sorted_values)))
    return sorted_values[rank - 1]


class _RoundTrips:
    """Send times of this station's velocity commands, matched against the seq the robot
    echoes in RobotState.cmd_seq. Both ends are this station's monotonic clock, so no clock
    has to agree with the robot's. Thread-safe (commands and states come on other threads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._sent: collections.OrderedDict[int, float] = collections.OrderedDict()
        self._samples: collections.deque[tuple[float, float]] = collections.deque()
        self._echoed = 0

    def sent(self, seq: int, t: float) -> None:
        with self._lock:
            self._sent[seq] = t
            while len(self._sent) > 512:  # never echoed (superseded, or not the pilot's)
                self._sent.popitem(last=False)

    def echoed(self, seq: int, t: float) -> None:
        """A RobotState arrived at ``t`` with cmd_seq ``seq``: the first one times it."""
        if seq == self._echoed:
            return
        with self._lock:
            self._echoed = seq
            sent = self._sent.pop(seq, None)
            if sent is None:
                return
            while self._sent and next(iter(self._sent)) < seq:  # older ones never will be
                self._sent.popitem(last=False)
            self._samples.append((t, (t - sent) * 1000.0))

    def window(self, now: float) -> list[float]:
        """The round trips (ms) of the last ``QUALITY_WINDOW_S``, ascending."""
        with self._lock:
            while self._samples and now - self._samples[0][0] > QUALITY_WINDOW_S:
                self._samples.popleft()
            return sorted(ms for _, ms in self._samples)


class RobotLink:
    """Subscribes to one robot's telemetry and publishes the operator's commands.

    Callbacks decode (a few microseconds) and store the newest message; the GUI thread reads
    the newest values. Nothing here blocks a Zenoh callback.
    """

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.topics = t = Topics(robot)
        self._session = session
        self.state: RobotState | None = None
        self.truth: Truth | None = None
        self.last_hop: HopEvent | None = None
        self.last_ack: Ack | None = None
        self.radio: LinkStats | None = None
        self._radio_arrival = 0.0
        self.info: dict | None = None
        self.alive = False
        self.bad_messages = 0
        self.lost = 0
        self.refused = 0
        """Commands built but not sent because the robot side is a replay."""
        self._state_arrival = 0.0
        self._truth_arrival = 0.0
        self._arrivals: collections.deque[float] = collections.deque(maxlen=1000)
        self._gaps: collections.deque[tuple[float, float]] = collections.deque(maxlen=4000)
        self.round_trips = _RoundTrips()
        self._lock = threading.Lock()
        # Commands go out from several threads (viser's event loop for gamepad frames, the
        # GUI thread pool, the station loop): one lock keeps seq in the order of the puts,
        # since the robot drops a command older than the newest it accepted.
        self._send_lock = threading.Lock()
        self._cmd_seq = 0
        self.listeners: dict[str, list[Callable[[object], None]]] = {
            "state": [],
            "truth": [],
            "hop": [],
            "param": [],
        }
        """Called on the Zenoh callback thread with each decoded message: keep them tiny."""
        self._pub_velocity = session.declare_publisher(t.cmd_velocity)
        self._pub_mode = session.declare_publisher(t.cmd_mode, **MODE_QOS)
        self._pub_estop = session.declare_publisher(t.cmd_estop, **MODE_QOS)
        self._pub_footholds = session.declare_publisher(t.cmd_footholds)
        self._subs = [
            session.declare_subscriber(t.state, self._on_state),
            session.declare_subscriber(t.truth, self._on_truth),
            session.declare_subscriber(t.hop, self._on_hop),
            session.declare_subscriber(t.ack, self._on_ack),
            session.declare_subscriber(t.link, self._on_radio),
            session.declare_subscriber(t.params_event, self._on_param),
        ]
        self._alive_sub = session.liveliness().declare_subscriber(
            t.alive, self._on_alive, history=True
        )

    # -- callbacks ----------------------------------------------------------------------------

    def _decode(self, sample: zenoh.Sample, cls: type):
        try:
            return decode(sample.payload.to_bytes(), cls)
        except DecodeError:
            self.bad_messages += 1
            return None

    def _on_state(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, RobotState)
        if msg is None:
            return
        now = time.monotonic()
        with self._lock:
            prev = self.state
            if prev is not None and msg.seq > prev.seq + 1:
                self.lost += msg.seq - prev.seq - 1
            if prev is not None:
                self._gaps.append((now, now - self._state_arrival))
            self.state = msg
            self._state_arrival = now
            self._arrivals.append(now)
        self.round_trips.echoed(msg.cmd_seq, now)
        self._notify("state", msg)

    def _on_radio(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, LinkStats)
        if msg is not None:
            self.radio, self._radio_arrival = msg, time.monotonic()

    def _notify(self, kind: str, msg: object) -> None:
        for fn in self.listeners[kind]:
            try:
                fn(msg)
            except Exception as exc:  # a plotting bug must not stop the link
                print(f"ground station: {kind} listener failed: {exc!r}", file=sys.stderr)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, Truth)
        if msg is not None:
            self.truth = msg
            self._truth_arrival = time.monotonic()
            self._notify("truth", msg)

    def _on_hop(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, HopEvent)
        if msg is not None:
            self.last_hop = msg
            self._notify("hop", msg)

    def _on_param(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, ParamChanged)
        if msg is not None:
            self._notify("param", msg)

    def _on_ack(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, Ack)
        if msg is not None and msg.answers is Answered.MODE:  # lease Acks: groundstation._lease
            self.last_ack = msg

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self.alive = sample.kind == zenoh.SampleKind.PUT
        if not self.alive:
            self.info = None  # a restarted robot may describe itself differently

    # -- reading ------------------------------------------------------------------------------

    def status(self) -> LinkStatus:
        now = time.monotonic()
        with self._lock:
            age = now - self._state_arrival if self.state is not None else None
            rate = sum(1 for a in self._arrivals if now - a <= 1.0)
            gaps = [g for t, g in self._gaps if now - t <= QUALITY_WINDOW_S]
        if age is not None and gaps:
            gaps.append(age)  # a stall still going on counts too
        radio = self.radio if now - self._radio_arrival <= 2.0 else None
        telemetry = self.telemetry
        rtts = self.round_trips.window(now)
        return LinkStatus(
            self.alive,
            age,
            float(rate),
            self.lost,
            self.bad_messages,
            radio,
            telemetry,
            max_gap_s=max(gaps) if gaps else None,
            rtt_p50_ms=percentile(rtts, 0.5) if rtts else None,
            rtt_p99_ms=percentile(rtts, 0.99) if rtts else None,
            rtt_samples=len(rtts),
        )

    @property
    def state_arrival(self) -> float:
        """time.monotonic() when the newest RobotState arrived (-inf: none yet)."""
        return self._state_arrival if self.state is not None else -math.inf

    @property
    def telemetry(self) -> bool:
        """False when the robot's ``info`` says it streams no telemetry (salto1p firmware)."""
        return not (self.info is not None and self.info.get("telemetry") is False)

    def fresh_truth(self, max_age_s: float = 0.5) -> Truth | None:
        """The newest Truth if it is recent (simulator only), else None."""
        if self.truth is not None and time.monotonic() - self._truth_arrival <= max_age_s:
            return self.truth
        return None

    def fetch_info(self, timeout_s: float = 1.0) -> dict | None:
        """Ask ``hopper/{robot}/info`` once; keep and return the description. When several
        robot sides answer, a live one's wins over a replay's (docs/safety.md, invariant 5:
        a replay must not make the station give up commanding, E-stop included, a robot
        that is alive)."""
        found: list[dict] = []
        # every answer, not Zenoh's default of one per key: a replay and a live robot answer
        # on the same key
        replies = self._session.get(
            self.topics.info, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE
        )
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                info = json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                self.bad_messages += 1
                continue
            if isinstance(info, dict):
                found.append(info)
        if not found:
            return None
        live = [i for i in found if i.get("kind") != "replay"]
        self.info = (live or found)[0]
        return self.info

    # -- commanding ---------------------------------------------------------------------------

    @property
    def read_only(self) -> bool:
        """The robot side is a replay of a flight log (its info says ``"kind": "replay"``):
        the send methods below build their command but do not publish it."""
        info = self.info
        return isinstance(info, dict) and info.get("kind") == "replay"

    def _put(self, pub: zenoh.Publisher, msg: T, signer: Signer | None) -> T:
        """Sign (the pilot's commands) and publish ``msg``; the message sent."""
        if signer is not None:
            msg = signer(msg)
        if self.read_only:
            self.refused += 1
            return msg
        pub.put(encode(msg))
        return msg

    def _next_seq(self) -> int:
        self._cmd_seq += 1
        return self._cmd_seq

    def send_velocity(
        self,
        vx: float,
        vz: float,
        *,
        vy: float = 0.0,
        yaw_rate: float = 0.0,
        lease: int = 0,
        sender: str = "",
        signer: Signer | None = None,
    ) -> VelocityCommand:
        """Publish a liftoff velocity command (m/s, yaw rate rad/s) with seq and send time
        (not to a replay: :attr:`read_only`), signed by ``signer`` (the pilot's
        ``LeaseClient.sign``)."""
        with self._send_lock:
            cmd = VelocityCommand(
                seq=self._next_seq(),
                t_sent=time.time(),
                vx=vx,
                vy=vy,
                vz=vz,
                yaw_rate=yaw_rate,
                lease=lease,
                sender=sender,
            )
            cmd = self._put(self._pub_velocity, cmd, signer)
            self.round_trips.sent(cmd.seq, time.monotonic())
        return cmd

    def send_mode(
        self,
        mode: ModeRequest,
        *,
        lease: int = 0,
        sender: str = "",
        signer: Signer | None = None,
    ) -> ModeCommand:
        """Publish a mode request; the robot answers with an Ack (``last_ack``). ``lease``
        and ``signer``: the pilot's token and signature (an E-stop needs neither, and goes
        unsigned on ``cmd/estop``, the key watchers may publish on too); ``sender``: who
        asks."""
        with self._send_lock:
            # a clear names the latch it clears: the newest the robot reported
            state = self.state
            epoch = state.estop_epoch if state is not None else 0
            cmd = ModeCommand(
                seq=self._next_seq(),
                t_sent=time.time(),
                mode=mode,
                lease=lease,
                sender=sender,
                estop_epoch=epoch if mode is ModeRequest.CLEAR_ESTOP else 0,
            )
            if mode is ModeRequest.ESTOP:  # sent even to a replay: never held back
                self._pub_estop.put(encode(cmd))
                return cmd
            return self._put(self._pub_mode, cmd, signer)

    def list_params(self, timeout_s: float = 1.0) -> dict | None:
        """The robot's ``params/list`` JSON, or None (no answer: no robot, or none to tune)."""
        return list_params(self._session, self.topics.robot, timeout=timeout_s)

    def set_param(
        self,
        name: str,
        value: float,
        *,
        lease: int = 0,
        sender: str = "",
        signer: Signer | None = None,
        timeout_s: float = 2.0,
    ) -> ParamAnswer | None:
        """Ask the robot to set one parameter (signed by ``signer``, the pilot's
        ``LeaseClient.sign``); its ParamAnswer, or None without an answer in ``timeout_s``.
        Blocks: call it off viser's threads."""
        with self._send_lock:
            msg = ParamSet(
                seq=self._next_seq(), t_sent=time.time(), name=name, value=value, lease=lease,
                sender=sender,
            )  # fmt: skip
            msg = signer(msg) if signer is not None else msg
        return send_param_set(self._session, self.topics.robot, msg, timeout=timeout_s)

    def send_footholds(
        self,
        footholds: Sequence[Foothold],
        *,
        lease: int = 0,
        sender: str = "",
        signer: Signer | None = None,
    ) -> FootholdPlan:
        """Publish the whole foothold queue (it replaces the robot's previous plan)."""
        with self._send_lock:
            plan = FootholdPlan(
                seq=self._next_seq(),
                t_sent=time.time(),
                footholds=tuple(footholds),
                lease=lease,
                sender=sender,
            )
            return self._put(self._pub_footholds, plan, signer)

    def close(self) -> None:
        self._alive_sub.undeclare()
        for sub in self._subs:
            sub.undeclare()
