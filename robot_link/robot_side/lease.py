"""The pilot lease, kept by the robot side (docs/architecture.md, "Safety rules").

Pure code: times are passed in (Unix seconds for heartbeats, as the clients' clocks are Unix
clocks; the robot clock only to report "since"), nothing is read from a clock or sent. The
robot-side process (simulator node, XBee adapter) feeds it LeaseRequests through
:class:`~robot_link.robot_side.supervisor.Supervisor` and publishes what it says.

Rules:

* one client holds the lease at a time; ``acquire`` gets it only while it is free, ``take``
  gets it whoever holds it (the previous holder is named in the state, so it can be told);
  ``release`` frees it (its holder only);
* each grant gives a new token (u32, never 0); velocity, foothold and mode commands must carry
  the current one, the rest are dropped, counted and their sender named;
* the holder sends a heartbeat at least every ``heartbeat_s``; after ``lapse_s`` without one
  (or an accepted request of its own) the lease lapses;
* E-stop needs no lease (accepted from anyone: the supervisor's rule), clearing it does.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_link.messages import LeaseAction, LeaseChange

__all__ = ["Holder", "LeaseDecision", "LeaseParams", "PilotLease"]

TOKEN_MASK = 0xFFFFFFFF


@dataclass(frozen=True)
class LeaseParams:
    """Liveness of the holder."""

    lapse_s: float = 1.0
    """Without a heartbeat for this long the lease lapses, s."""
    heartbeat_s: float = 0.25
    """How often a holder is asked to send a heartbeat, s (told in ``info``)."""


@dataclass(frozen=True)
class Holder:
    """Who pilots the robot now."""

    client: str
    """The client's unique id (LeaseRequest.client)."""
    name: str
    """Its name for people."""
    token: int
    """The token its commands carry."""
    since: float
    """Robot clock at the grant, s."""
    since_unix: float
    """Unix time at the grant, s."""
    heard: float
    """Unix time of its last heartbeat or accepted request, s."""


@dataclass(frozen=True)
class LeaseDecision:
    """What the lease did with one request: the Ack's content."""

    accepted: bool
    reason: str
    token: int = 0
    """The holder's token after an accepted acquire, take or heartbeat (0 otherwise)."""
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
        """Commands dropped for not carrying the current token."""
        self.last_rejected = ""
        """The sender of the last dropped command."""
        self.changes = 0
        """Holder changes so far (the process publishes the state when this moves)."""
        self._next_token = (first_token & TOKEN_MASK) or 1

    # -- requests -----------------------------------------------------------------------------

    def request(
        self, action: LeaseAction, client: str, name: str, *, now_unix: float, now_robot: float
    ) -> LeaseDecision:
        """Apply one LeaseRequest that arrived at ``now_unix`` (robot clock ``now_robot``)."""
        self.lapse(now_unix, now_robot)
        if not client:
            return LeaseDecision(False, "a lease request needs a client id")
        name = name or client
        h = self.holder
        mine = h is not None and h.client == client
        if action is LeaseAction.HEARTBEAT:
            if not mine:
                return LeaseDecision(False, f"lease lost: {self.describe(now_unix)}")
            self._heard(now_unix)
            return LeaseDecision(True, "", token=h.token)
        if action is LeaseAction.RELEASE:
            if not mine:
                return LeaseDecision(False, f"not the holder: {self.describe(now_unix)}")
            self._set(None, LeaseChange.RELEASED, now_unix, now_robot)
            return LeaseDecision(True, "lease released", changed=True)
        if mine:  # acquire or take by the holder itself: a repeat (its Ack may have been lost)
            self._heard(now_unix)
            return LeaseDecision(True, "already the pilot", token=h.token)
        if action is LeaseAction.ACQUIRE and h is not None:
            return LeaseDecision(False, self.describe(now_unix))
        if action not in (LeaseAction.ACQUIRE, LeaseAction.TAKE):
            return LeaseDecision(False, f"unknown lease action {action!r}")
        token = self._new_token()
        holder = Holder(client, name, token, now_robot, now_unix, now_unix)
        if h is None:
            self._set(holder, LeaseChange.GRANTED, now_unix, now_robot)
            return LeaseDecision(True, "you are the pilot", token=token, changed=True)
        self._set(holder, LeaseChange.TAKEN, now_unix, now_robot)
        return LeaseDecision(True, f"control taken from {h.name}", token=token, changed=True)

    def lapse(self, now_unix: float, now_robot: float) -> bool:
        """Let the lease lapse if its holder has been silent too long; True if it did now."""
        h = self.holder
        if h is None or now_unix - h.heard <= self.params.lapse_s:
            return False
        self._set(None, LeaseChange.LAPSED, now_unix, now_robot)
        return True

    # -- commands -----------------------------------------------------------------------------

    def authorize(self, token: int, sender: str) -> bool:
        """Whether a command carrying ``token`` comes from the holder; if not, it is counted
        and ``sender`` named."""
        h = self.holder
        if h is not None and token == h.token:
            return True
        self.rejected += 1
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

    def _heard(self, now_unix: float) -> None:
        h = self.holder
        if h is not None:
            self.holder = Holder(h.client, h.name, h.token, h.since, h.since_unix, now_unix)

    def _set(
        self, holder: Holder | None, change: LeaseChange, now_unix: float, now_robot: float
    ) -> None:
        self.previous_name = self.holder.name if self.holder is not None else ""
        self.holder = holder
        self.change = change
        self.since, self.since_unix = now_robot, now_unix
        self.changes += 1
