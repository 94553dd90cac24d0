"""The robot's pilot lease as one station sees it (docs/architecture.md, "Safety rules").

The robot side keeps the lease (``robot_link.robot_side.lease``); the station asks for it on
behalf of each of its browsers, one lease client each (``robot_link.lease_link.LeaseClient``,
named ``station@HOST:PORT browser N``). The first browser to connect asks for it if free;
another takes it over only by an explicit action (``take``), from a browser of this station
or of another, from ``hopper pub`` or a script alike; it frees when its browser disconnects
and then waits for an explicit take (a watcher does not suddenly become the pilot).

Zenoh callbacks only store what arrives; :meth:`RobotLease.poll`, called from the station's
loop, notices changes and tells the listeners (on that thread): (previous local holder, new
local holder), browser ids or None when no browser of this station holds the lease.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from typing import Any, Protocol

import zenoh

from robot_link import DecodeError, LeaseAction, LeaseState, Topics, decode
from robot_link.lease_link import LeaseClient, since_text

LeaseListener = Callable[[int | None, int | None], None]
"""Called with (previous local holder, new local holder) after every change."""


class LeaseView(Protocol):
    """What the driver and the foothold planner need of the lease (RobotLease is one)."""

    @property
    def holder(self) -> int | None: ...

    def is_pilot(self, client_id: int | None) -> bool: ...

    def credentials(self, client_id: int | None) -> dict[str, Any]: ...

    def on_change(self, listener: LeaseListener) -> None: ...


class RobotLease:
    """The pilot lease of ``robot`` for the browsers of the station named ``name``."""

    def __init__(self, session: zenoh.Session, robot: str, *, name: str) -> None:
        self.name = name
        """The station's name in the lease (``station@HOST:PORT``); settable before browsers
        connect (``hopper station`` sets the public port of its TLS relay)."""
        self.robot = robot
        self._session = session
        self._lock = threading.Lock()
        self._clients: dict[int, LeaseClient] = {}
        self._holder: int | None = None
        self._lost: dict[int, str] = {}
        self._listeners: list[LeaseListener] = []
        self.state: LeaseState | None = None
        """The robot's newest LeaseState."""
        self._sub = session.declare_subscriber(Topics(robot).lease, self._on_state)

    def _on_state(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            self.state = decode(sample.payload.to_bytes(), LeaseState)

    # -- browsers -----------------------------------------------------------------------------

    def browser_name(self, client_id: int) -> str:
        return f"{self.name} browser {client_id}"

    def _client(self, client_id: int) -> LeaseClient:
        with self._lock:
            c = self._clients.get(client_id)
            if c is None:
                c = LeaseClient(self._session, self.robot, name=self.browser_name(client_id))
                self._clients[client_id] = c
            return c

    def acquire_if_free(self, client_id: int) -> None:
        """Ask the robot for the lease for this browser if nobody holds it (the answer comes
        later: :meth:`poll`)."""
        self._client(client_id).ask_later(LeaseAction.ACQUIRE)

    def take(self, client_id: int) -> None:
        """Take the lease over for this browser (explicit operator action), whoever holds it."""
        self._client(client_id).ask_later(LeaseAction.TAKE)

    def release(self, client_id: int) -> None:
        """Give the lease up if this browser holds it."""
        with self._lock:
            c = self._clients.get(client_id)
        if c is not None and c.held:
            c.release(timeout=0.0)

    def forget(self, client_id: int) -> None:
        """A browser went away: its lease (if it holds it) is released at once."""
        with self._lock:
            c = self._clients.pop(client_id, None)
        if c is not None:
            threading.Thread(target=c.close, name="lease-close", daemon=True).start()

    # -- reading ------------------------------------------------------------------------------

    @property
    def holder(self) -> int | None:
        """The browser of this station that holds the lease, or None."""
        return self._holder

    def is_pilot(self, client_id: int | None) -> bool:
        if client_id is None or client_id != self._holder:
            return False
        with self._lock:
            c = self._clients.get(client_id)
        return c is not None and c.held

    def credentials(self, client_id: int | None) -> dict[str, Any]:
        """What a command from this browser carries: its lease token (0 unless it holds the
        lease: an E-stop needs none), its name, and ``signer``, which signs it with the
        grant's key (None without a lease client)."""
        with self._lock:
            c = self._clients.get(client_id) if client_id is not None else None
        if c is None:
            name = self.name if client_id is None else self.browser_name(client_id)
            return {"lease": 0, "sender": name, "signer": None}
        return {**c.credentials(), "signer": c.sign}

    def pilot_text(self) -> str | None:
        """Who pilots the robot, for people: ``NAME since 14:03:27``, or None when nobody
        does (or nothing has been heard from the robot's lease yet)."""
        st = self.state
        if st is None or not st.holder:
            return None
        return f"{st.holder_name} since {since_text(st.since_unix)}"

    def lost_reason(self, client_id: int) -> str | None:
        """Why this browser lost the lease it held (``control taken by NAME``...)."""
        return self._lost.get(client_id)

    def on_change(self, listener: LeaseListener) -> None:
        self._listeners.append(listener)

    def poll(self) -> None:
        """Notice a change of the local holder and tell the listeners (the station's loop)."""
        with self._lock:
            clients = dict(self._clients)
        held = [(c.granted_at, cid) for cid, c in clients.items() if c.held]
        # two browsers of this station cannot both hold it: the robot has one holder, so an
        # older grant is stale until its LeaseState arrives; the newest grant wins
        new = max(held)[1] if held else None
        old = self._holder
        if new == old:
            return
        if old is not None and old in clients:
            # taken by a browser here: said at once (the old one's client may not have heard
            # the robot's LeaseState yet)
            taken_here = f"control taken by {self.browser_name(new)}" if new is not None else None
            self._lost[old] = taken_here or clients[old].lost or "lease lost"
        self._holder = new
        for listener in self._listeners:
            listener(old, new)

    def close(self) -> None:
        with self._lock:
            clients = list(self._clients.values())
            self._clients.clear()
        for c in clients:  # give every held lease back without waiting for the answers
            if c.held:
                with contextlib.suppress(zenoh.ZError):
                    c.release(timeout=0.0)
            c.close(release=False)
        self._sub.undeclare()
