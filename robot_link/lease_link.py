"""The pilot lease over Zenoh, the clients' side (docs/architecture.md, "Safety rules"); the
robot side's desk is :mod:`robot_link.robot_side.lease_desk`.

* :class:`LeaseClient`, one client of one robot (``hopper pub``, a script, each browser of a
  station): asks for the lease (a query: the grant's key comes back to it alone), heartbeats
  while it holds it, signs its commands with the key, and notices losing it (taken over,
  lapsed) from the refused heartbeat or the LeaseState.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import itertools
import os
import secrets
import socket
import threading
import time
from typing import Any, TypeVar

import zenoh

from robot_link._schema import DecodeError, decode, encode
from robot_link.lease_auth import sign
from robot_link.messages import (
    LeaseAction,
    LeaseChange,
    LeaseGrant,
    LeaseRequest,
    LeaseState,
)
from robot_link.robot_side.lease import LeaseParams
from robot_link.topics import Topics

__all__ = ["LeaseClient", "pub_name", "since_text"]

T = TypeVar("T")


def since_text(unix_s: float) -> str:
    """A Unix time as the local wall clock, ``14:03:27``."""
    return time.strftime("%H:%M:%S", time.localtime(unix_s))


def pub_name(tool: str = "pub") -> str:
    """The name of a command-line client: ``pub@HOST pid 1234``."""
    return f"{tool}@{socket.gethostname()} pid {os.getpid()}"


class LeaseClient:
    """One client's hold on one robot's pilot lease.

    ``name`` is for people (``station@host:8080 browser 3``, :func:`pub_name`); the client id
    adds a random suffix so that a restarted client is a new one. Requests are queries on
    ``cmd/lease``: the grant's token and secret key come back in the reply, to this client
    alone. While it holds the lease a thread sends a signed heartbeat every ``heartbeat_s``;
    :meth:`sign` signs each command it sends (robot_link.lease_auth). Zenoh callbacks only
    decode and store. ``lost`` says why a held lease was lost (``control taken by NAME``,
    ``lease lapsed``...) until the next grant.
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
        self._key = b""
        self._granted_t = -1.0
        self._auth_seq: collections.Counter[type] = collections.Counter()
        self._lock = threading.Lock()
        self._seq = itertools.count(1)
        self._session = session
        self._subs = [session.declare_subscriber(t.lease, self._on_state)]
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
        """Robot clock of the grant of the token held (its LeaseGrant's time), s."""
        return self._granted_t

    def credentials(self) -> dict[str, Any]:
        """The fields a command of this client carries before :meth:`sign`: ``lease`` and
        ``sender``."""
        return {"lease": self.token, "sender": self.name}

    def sign(self, msg: T) -> T:
        """``msg`` (a command or a heartbeat/release) with this grant's token, the next
        ``auth_seq`` of its kind and its signature; unsigned (token 0) when no lease is held.
        Send signed commands of one kind in the order they were signed."""
        with self._lock:
            if not self.token:
                return dataclasses.replace(msg, lease=0, auth_seq=0, auth="")
            self._auth_seq[type(msg)] += 1
            return sign(msg, self._key, lease=self.token, auth_seq=self._auth_seq[type(msg)])

    def holder_text(self) -> str:
        """``piloted by NAME since 14:03:27`` or ``free``, from the newest LeaseState."""
        st = self.state
        if st is None:
            return "lease state unknown (no LeaseState from the robot yet)"
        if not st.holder:
            return "free"
        return f"piloted by {st.holder_name} since {since_text(st.since_unix)}"

    # -- requests -----------------------------------------------------------------------------

    def _request(self, action: LeaseAction) -> LeaseRequest:
        req = LeaseRequest(
            seq=next(self._seq),
            t_sent=time.time(),
            action=action,
            client=self.client_id,
            name=self.name,
        )
        if action in (LeaseAction.HEARTBEAT, LeaseAction.RELEASE):
            req = self.sign(req)
        return req

    def _query(self, req: LeaseRequest, timeout: float) -> LeaseGrant | None:
        """Send one request; its LeaseGrant, or None after ``timeout`` s."""
        replies = self._session.get(
            self.topics.cmd_lease, payload=encode(req), timeout=max(timeout, 0.001)
        )
        if timeout <= 0:
            return None
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                grant = decode(reply.ok.payload.to_bytes(), LeaseGrant)
            except DecodeError:
                continue
            if grant.client == self.client_id and grant.command_seq == req.seq:
                self._on_grant(req.action, grant)
                return grant
        return None

    def ask(
        self, action: LeaseAction, timeout: float = 2.0, *, retry_s: float = 0.5
    ) -> LeaseGrant | None:
        """Send ``action`` and wait for its LeaseGrant, asking again every ``retry_s`` (the
        first query of a new session may go out before the robot's queryable is matched)."""
        deadline = time.monotonic() + timeout
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                grant = self._query(self._request(action), min(retry_s, remaining))
            except zenoh.ZError:  # the session is closing
                return None
            if grant is not None:
                return grant
        return None

    def ask_later(self, action: LeaseAction, timeout: float = 2.0) -> None:
        """:meth:`ask` on a thread of its own: for callers that must not wait (the answer
        shows in :attr:`held` and :attr:`state`)."""
        threading.Thread(target=self.ask, args=(action, timeout), daemon=True).start()

    def acquire(self, timeout: float = 2.0) -> LeaseGrant | None:
        return self.ask(LeaseAction.ACQUIRE, timeout)

    def take(self, timeout: float = 2.0) -> LeaseGrant | None:
        return self.ask(LeaseAction.TAKE, timeout)

    def release(self, timeout: float = 1.0) -> LeaseGrant | None:
        """Give the lease up (if held); the LeaseGrant answering it, or None (``timeout`` 0:
        sent, not waited for)."""
        if not self.held:
            return None
        req = self._request(LeaseAction.RELEASE)
        with self._lock:
            self.token, self._key = 0, b""
        return self._query(req, timeout)

    def wait_held(self, timeout: float) -> bool:
        """Wait until this client holds the lease (e.g. after :meth:`ask_later`)."""
        deadline = time.monotonic() + timeout
        while not self.held and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.held

    # -- answers ------------------------------------------------------------------------------

    def _on_grant(self, action: LeaseAction, grant: LeaseGrant) -> None:
        with self._lock:
            if grant.accepted and grant.key and action in (LeaseAction.ACQUIRE, LeaseAction.TAKE):
                try:
                    key = bytes.fromhex(grant.key)
                except ValueError:
                    return
                self.token, self._key = grant.lease, key
                self._granted_t = grant.t
                self._auth_seq.clear()
                self.lost = None
            elif not grant.accepted and self.token and action is LeaseAction.HEARTBEAT:
                self.token, self._key = 0, b""
                self.lost = grant.reason

    def _on_state(self, sample: zenoh.Sample) -> None:
        try:
            st = decode(sample.payload.to_bytes(), LeaseState)
        except DecodeError:
            return
        with self._lock:
            self.state = st
            if self.token and st.holder != self.client_id and st.t >= self._granted_t:
                self.token, self._key = 0, b""
                self.lost = _loss_reason(st)

    def _heartbeats(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            st = self.state
            try:
                if self.token:
                    self._query(self._request(LeaseAction.HEARTBEAT), self.heartbeat_s)
                elif st is not None and st.holder == self.client_id and st.t > self._granted_t:
                    # the robot says this client holds it but the grant's reply never came:
                    # without its key nothing can be signed; ask for a new grant
                    self._query(self._request(LeaseAction.ACQUIRE), self.heartbeat_s)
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
        for declared in self._subs:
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
