"""The pilot lease, kept by the robot side (docs/architecture.md, "Safety rules").

Pure code: times are passed in, nothing is read from a clock or sent. ``now`` is the robot
side's monotonic clock (the lapse is judged on it, so a wall-clock step changes nothing);
``now_unix`` and ``now_robot`` only label the changes ("since 14:03"). The robot-side process
(simulator node, XBee adapter) feeds it LeaseRequests through
:class:`~robot_link.robot_side.supervisor.Supervisor` and publishes what it says.

Rules:

* one client holds the lease at a time; ``acquire`` gets it only while it is free, ``take``
  gets it whoever holds it (the previous holder is named in the state, so it can be told);
  ``release`` frees it (its holder only);
* each grant gives a new token (u32, never 0) and a new secret key, which reaches only the
  client that asked (the reply to its query); velocity, foothold and mode commands, and the
  holder's heartbeats and release, must carry the current token, be signed with the key and
  carry an ``auth_seq`` above the last one accepted of their kind (robot_link.lease_auth);
  the rest are dropped, counted by reason and their sender named;
* an acquire or take from the holder's own client id (a retry whose reply was lost, or
  anyone: the id is public in LeaseState) is a new grant, with a new token and key, and is
  announced like any other;
* the holder sends a heartbeat at least every ``heartbeat_s``; after ``lapse_s`` without one
  (or an accepted request of its own) the lease lapses;
* E-stop needs no lease (accepted from anyone: the supervisor's rule), clearing it does;
* the holder's clock offset is measured from its own requests (their ``t_sent`` against the
  robot's receive time): the smallest of the last ``offset_window_s``, by which the
  supervisor judges the age of its commands.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

from robot_link.lease_auth import new_key, verify
from robot_link.messages import LeaseAction, LeaseChange, LeaseRequest

__all__ = ["Holder", "LeaseDecision", "LeaseParams", "PilotLease"]

TOKEN_MASK = 0xFFFFFFFF


@dataclass(frozen=True)
class LeaseParams:
    """Liveness of the holder."""

    lapse_s: float = 1.0
    """Without a heartbeat for this long the lease lapses, s."""
    heartbeat_s: float = 0.25
    """How often a holder is asked to send a heartbeat, s (told in ``info``)."""
    offset_window_s: float = 2.0
    """The holder's clock offset is the smallest seen over this long, s (a clock step of
    the holder's backward makes its commands look old for at most this long: they are
    dropped and the robot holds, the safe side)."""


@dataclass(frozen=True)
class Holder:
    """Who pilots the robot now."""

    client: str
    """The client's unique id (LeaseRequest.client)."""
    name: str
    """Its name for people."""
    token: int
    """The token its commands carry."""
    key: bytes
    """The grant's secret: its commands are signed with it."""
    since: float
    """Robot clock at the grant, s."""
    since_unix: float
    """Unix time at the grant, s."""
    heard: float
    """Monotonic time of its last heartbeat or accepted request, s."""


@dataclass(frozen=True)
class LeaseDecision:
    """What the lease did with one request: the Ack's content."""

    accepted: bool
    reason: str
    token: int = 0
    """The holder's token after an accepted acquire, take or heartbeat (0 otherwise)."""
    key: bytes = b""
    """The grant's key after an accepted acquire or take (empty otherwise)."""
    changed: bool = False
    """The holder changed (publish the lease state at once)."""


class PilotLease:
    """The lease and its books. ``first_token`` seeds the tokens (pass a random one, so that a
    restarted robot side does not hand out the tokens a client of its previous run kept)."""

    def __init__(self, params: LeaseParams | None = None, *, first_token: int = 1) -> None:
        self.params = params if params is not None else LeaseParams()
        self.holder: Holder | None = None
        self.change = LeaseChange.NONE
        """How the lease last changed hands."""
        self.previous_name = ""
        """The holder before the last change."""
        self.since = 0.0
        """Robot clock of the last change, s."""
        self.since_unix = 0.0
        """Unix time of the last change, s."""
        self.rejected = 0
        """Commands dropped for not being the holder's (no lease, a wrong token, a bad
        signature, a replay)."""
        self.rejected_by_reason: collections.Counter[str] = collections.Counter()
        """The same, by reason: "no lease", "not the current grant", "bad signature",
        "replayed"."""
        self.last_rejected = ""
        """The sender of the last dropped command."""
        self._last_auth: dict[type, int] = {}
        """The newest auth_seq accepted of each kind of command under the current grant."""
        self.changes = 0
        """Holder changes so far (the process publishes the state when this moves)."""
        self._next_token = (first_token & TOKEN_MASK) or 1
        self._offsets: collections.deque[tuple[float, float]] = collections.deque()
        """(monotonic receive time, receive Unix time - t_sent) of the holder's requests."""

    # -- requests -----------------------------------------------------------------------------

    def request(
        self, req: LeaseRequest, *, now: float, now_unix: float, now_robot: float
    ) -> LeaseDecision:
        """Apply one LeaseRequest that arrived at monotonic ``now`` (Unix ``now_unix``, robot
        clock ``now_robot``)."""
        self.lapse(now, now_unix, now_robot)
        action, client = req.action, req.client
        if not client:
            return LeaseDecision(False, "a lease request needs a client id")
        name = req.name or client
        h = self.holder
        mine = h is not None and h.client == client
        if action in (LeaseAction.HEARTBEAT, LeaseAction.RELEASE):
            if not mine:
                if action is LeaseAction.HEARTBEAT:
                    return LeaseDecision(False, f"lease lost: {self.describe(now_unix)}")
                return LeaseDecision(False, f"not the holder: {self.describe(now_unix)}")
            if not self.authorize(req):
                return LeaseDecision(False, "refused: not signed with the holder's key")
            if action is LeaseAction.RELEASE:
                self._set(None, LeaseChange.RELEASED, now_unix, now_robot)
                return LeaseDecision(True, "lease released", changed=True)
            self._heard(now, now_unix, req.t_sent)
            return LeaseDecision(True, "", token=h.token)
        if action is LeaseAction.ACQUIRE and h is not None and not mine:
            return LeaseDecision(False, self.describe(now_unix))
        if action not in (LeaseAction.ACQUIRE, LeaseAction.TAKE):
            return LeaseDecision(False, f"unknown lease action {action!r}")
        token = self._new_token()
        holder = Holder(client, name, token, new_key(), now_robot, now_unix, now)
        if h is None:
            self._set(holder, LeaseChange.GRANTED, now_unix, now_robot)
            why = "you are the pilot"
        elif mine:  # its reply was lost, or someone else uses its id: a new grant, announced
            self._set(holder, LeaseChange.GRANTED, now_unix, now_robot)
            why = "a new grant for this client (the previous key is void)"
        else:
            self._set(holder, LeaseChange.TAKEN, now_unix, now_robot)
            why = f"control taken from {h.name}"
        self._heard(now, now_unix, req.t_sent)
        return LeaseDecision(True, why, token=token, key=holder.key, changed=True)

    def lapse(self, now: float, now_unix: float, now_robot: float) -> bool:
        """Let the lease lapse if its holder has been silent too long (monotonic ``now``);
        True if it did now."""
        h = self.holder
        if h is None or now - h.heard <= self.params.lapse_s:
            return False
        self._set(None, LeaseChange.LAPSED, now_unix, now_robot)
        return True

    @property
    def clock_offset(self) -> float | None:
        """The holder's clock offset: receive Unix time minus its ``t_sent``, the smallest
        over the last ``offset_window_s`` (None without a holder or a measurement), s."""
        if self.holder is None or not self._offsets:
            return None
        return min(sample for _, sample in self._offsets)

    # -- commands -----------------------------------------------------------------------------

    def authorize(self, cmd: object) -> bool:
        """Whether ``cmd`` (a command or a heartbeat/release LeaseRequest) comes from the
        holder: the current token, the grant's signature, an ``auth_seq`` above the last one
        of its kind. If not, it is counted by reason and its sender named."""
        h = self.holder
        if h is None:
            why = "no lease"
        elif cmd.lease != h.token:
            why = "not the current grant"
        elif not verify(cmd, h.key):
            why = "bad signature"
        elif cmd.auth_seq <= self._last_auth.get(type(cmd), 0):
            why = "replayed"
        else:
            self._last_auth[type(cmd)] = cmd.auth_seq
            return True
        self.rejected += 1
        self.rejected_by_reason[why] += 1
        sender = getattr(cmd, "sender", None) or getattr(cmd, "name", "")
        self.last_rejected = sender or "a sender with no name"
        return False

    def describe(self, now_unix: float) -> str:
        """Who pilots, in words: "piloted by NAME for 12 s" or "nobody holds the lease"."""
        h = self.holder
        if h is None:
            return "nobody holds the lease (acquire it first)"
        return f"piloted by {h.name} for {max(0.0, now_unix - h.since_unix):.0f} s"

    # -- internals ----------------------------------------------------------------------------

    def _new_token(self) -> int:
        token = self._next_token
        self._next_token = ((token + 1) & TOKEN_MASK) or 1
        return token

    def _heard(self, now: float, now_unix: float, t_sent: float | None) -> None:
        h = self.holder
        if h is None:
            return
        self.holder = Holder(h.client, h.name, h.token, h.key, h.since, h.since_unix, now)
        if t_sent is not None and math.isfinite(t_sent):
            self._offsets.append((now, now_unix - t_sent))
            while (
                len(self._offsets) > 1 and now - self._offsets[0][0] > self.params.offset_window_s
            ):
                self._offsets.popleft()

    def _set(
        self, holder: Holder | None, change: LeaseChange, now_unix: float, now_robot: float
    ) -> None:
        self.previous_name = self.holder.name if self.holder is not None else ""
        self.holder = holder
        self._offsets.clear()  # a new holder: a new sender's clock
        self._last_auth.clear()
        self.change = change
        self.since, self.since_unix = now_robot, now_unix
        self.changes += 1
