"""The pilot lease over Zenoh, the clients' side (docs/architecture.md, "Safety rules"); the
robot side's desk is :mod:`robot_link.robot_side.lease_desk`.

* :class:`LeaseClient`, one client of one robot (``hopper pub``, a script, each browser of a
  station): asks for the lease, heartbeats while it holds it, stamps commands with its token,
  and notices losing it (taken over, lapsed) from the refused heartbeat or the LeaseState.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import secrets
import socket
import threading
import time
from typing import Any

import zenoh

from robot_link._schema import DecodeError, decode, encode
from robot_link.messages import (
    Ack,
    Answered,
    LeaseAction,
    LeaseChange,
    LeaseRequest,
    LeaseState,
)
from robot_link.robot_side.lease import LeaseParams
from robot_link.topics import Topics

__all__ = ["LeaseClient", "pub_name", "since_text"]


def since_text(unix_s: float) -> str:
    """A Unix time as the local wall clock, ``14:03:27``."""
    return time.strftime("%H:%M:%S", time.localtime(unix_s))


def pub_name(tool: str = "pub") -> str:
    """The name of a command-line client: ``pub@HOST pid 1234``."""
    return f"{tool}@{socket.gethostname()} pid {os.getpid()}"


class LeaseClient:
    """One client's hold on one robot's pilot lease.

    ``name`` is for people (``station@host:8080 browser 3``, :func:`pub_name`); the client id
    adds a random suffix so that a restarted client is a new one. While it holds the lease a
    thread sends a heartbeat every ``heartbeat_s``. Zenoh callbacks only decode and store.
    ``lost`` says why a held lease was lost (``control taken by NAME``, ``lease lapsed``...)
    until the next grant.
    """

    def __init__(
        self,
        session: zenoh.Session,
        robot: str,
        *,
        name: str,
        client_id: str | None = None,
        heartbeat_s: float = LeaseParams.heartbeat_s,
    ) -> None:
        self.topics = t = Topics(robot)
        self.robot = robot
        self.name = name
        self.client_id = client_id or f"{name} #{secrets.token_hex(3)}"
        self.heartbeat_s = heartbeat_s
        self.state: LeaseState | None = None
        """The robot's newest LeaseState."""
        self.token = 0
        """The token of the lease this client holds (0: it holds none)."""
        self.lost: str | None = None
        self._granted_t = -1.0
        self._cond = threading.Condition()
        self._acks: dict[int, Ack] = {}
        self._seq = itertools.count(1)
        self._send_lock = threading.Lock()
        self._pub = session.declare_publisher(t.cmd_lease)
        self._subs = [
            session.declare_subscriber(t.ack, self._on_ack),
            session.declare_subscriber(t.lease, self._on_state),
        ]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._heartbeats, name="lease", daemon=True)
        self._thread.start()

    # -- reading ------------------------------------------------------------------------------

    @property
    def held(self) -> bool:
        """This client holds the lease (as far as it knows: a grant not yet lost)."""
        return self.token != 0

    @property
    def granted_at(self) -> float:
        """Robot clock of the grant of the token held (its Ack's time), s."""
        return self._granted_t

    def credentials(self) -> dict[str, Any]:
        """The fields a command of this client carries: ``lease`` and ``sender``."""
        return {"lease": self.token, "sender": self.name}

    def holder_text(self) -> str:
        """``piloted by NAME since 14:03:27`` or ``free``, from the newest LeaseState."""
        st = self.state
        if st is None:
            return "lease state unknown (no LeaseState from the robot yet)"
        if not st.holder:
            return "free"
        return f"piloted by {st.holder_name} since {since_text(st.since_unix)}"

    # -- requests -----------------------------------------------------------------------------

    def send(self, action: LeaseAction) -> int:
        """Send one request; its seq (the Ack comes to :meth:`wait`)."""
        with self._send_lock:
            seq = next(self._seq)
            req = LeaseRequest(
                seq=seq, t_sent=time.time(), action=action, client=self.client_id, name=self.name
            )
            self._pub.put(encode(req))
        return seq

    def wait(self, seq: int, timeout: float) -> Ack | None:
        """The Ack of request ``seq``, or None after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while seq not in self._acks:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._acks.pop(seq)

    def ask(self, action: LeaseAction, timeout: float = 2.0, *, retry_s: float = 0.5) -> Ack | None:
        """Send ``action`` and wait for its Ack, resending every ``retry_s`` (the first request
        of a new session may go out before the robot's subscriber matched it)."""
        deadline = time.monotonic() + timeout
        while not self._pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)  # a fresh session: the robot's subscriber is not matched yet
        while (remaining := deadline - time.monotonic()) > 0:
            ack = self.wait(self.send(action), min(retry_s, remaining))
            if ack is not None:
                return ack
        return None

    def ask_later(self, action: LeaseAction, timeout: float = 2.0) -> None:
        """:meth:`ask` on a thread of its own: for callers that must not wait (the answer
        shows in :attr:`held` and :attr:`state`)."""
        threading.Thread(target=self.ask, args=(action, timeout), daemon=True).start()

    def acquire(self, timeout: float = 2.0) -> Ack | None:
        return self.ask(LeaseAction.ACQUIRE, timeout)

    def take(self, timeout: float = 2.0) -> Ack | None:
        return self.ask(LeaseAction.TAKE, timeout)

    def release(self, timeout: float = 1.0) -> Ack | None:
        """Give the lease up (if held); the Ack, or None."""
        if not self.held:
            return None
        self.token = 0
        return self.wait(self.send(LeaseAction.RELEASE), timeout)

    def wait_held(self, timeout: float) -> bool:
        """Wait until this client holds the lease (e.g. after a non-blocking ``send``)."""
        deadline = time.monotonic() + timeout
        while not self.held and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.held

    # -- callbacks (Zenoh threads: decode and store only) --------------------------------------

    def _on_ack(self, sample: zenoh.Sample) -> None:
        try:
            ack = decode(sample.payload.to_bytes(), Ack)
        except DecodeError:
            return
        if ack.answers is not Answered.LEASE or ack.client != self.client_id:
            return
        with self._cond:
            if ack.accepted and ack.lease:
                if self.token != ack.lease:
                    self._granted_t = ack.t
                    self.lost = None
                self.token = ack.lease
            elif not ack.accepted and self.token and ack.reason.startswith("lease lost"):
                self.token = 0
                self.lost = ack.reason
            self._acks[ack.command_seq] = ack
            if len(self._acks) > 64:
                self._acks.pop(next(iter(self._acks)))
            self._cond.notify_all()

    def _on_state(self, sample: zenoh.Sample) -> None:
        try:
            st = decode(sample.payload.to_bytes(), LeaseState)
        except DecodeError:
            return
        with self._cond:
            self.state = st
            if self.token and st.holder != self.client_id and st.t >= self._granted_t:
                self.token = 0
                self.lost = _loss_reason(st)

    def _heartbeats(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            st = self.state
            # also when the robot says this client holds it but the grant's Ack was missed:
            # the heartbeat's Ack carries the token
            if self.token or (st is not None and st.holder == self.client_id):
                try:
                    self.send(LeaseAction.HEARTBEAT)
                except zenoh.ZError:  # the session is closing
                    return

    def close(self, *, release: bool = True) -> None:
        """Stop the heartbeats (releasing a held lease first unless told not to). Closing
        twice is closing once."""
        if self._stop.is_set():
            return
        try:
            if release:
                self.release(timeout=0.5)
        except zenoh.ZError:  # the session closed first: the lease lapses on its own
            pass
        self._stop.set()
        self._thread.join(timeout=2)
        for declared in (*self._subs, self._pub):
            with contextlib.suppress(zenoh.ZError):
                declared.undeclare()


def _loss_reason(st: LeaseState) -> str:
    if st.holder and st.change is LeaseChange.TAKEN:
        return f"control taken by {st.holder_name}"
    if st.holder:
        return f"the lease is now held by {st.holder_name}"
    if st.change is LeaseChange.LAPSED:
        return "lease lapsed (no heartbeat reached the robot for a second)"
    return "lease released"
