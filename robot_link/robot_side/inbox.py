"""The robot side's command subscribers (and the lease queryable), one bounded inbox per key.

Zenoh callbacks only queue the raw bytes (a slow callback would delay the whole session,
docs/architecture.md, "Libraries"); :meth:`CommandInbox.drain`, called from the process's own
loop, decodes and dispatches. Bad bytes are counted and reported on stderr, never raised.

Each key has its own bounded queue, so a flood on one key (lease requests, velocity) never
pushes out another key's messages (docs/safety.md, invariant 4), and E-stops have a lane of
their own, drained first, that a flood of other mode commands cannot fill
(the callback reads the request byte of a ModeCommand; nothing else is decoded there). A full
inbox drops the arriving message and counts it in ``dropped[key]``. Lease requests are
queries (the reply carries the grant's key to the asker alone): their query objects wait in the
inbox with the bytes and are answered from the loop.
"""

from __future__ import annotations

import collections
import contextlib
import sys
import time
from collections.abc import Callable

import zenoh

from robot_link._schema import DecodeError, decode
from robot_link.messages import (
    FootholdPlan,
    LeaseAction,
    LeaseRequest,
    ModeCommand,
    ModeRequest,
    ParamSet,
    VelocityCommand,
)
from robot_link.topics import Topics

__all__ = ["ESTOP_LANE", "HOLDER_LANE", "INBOX_SIZES", "PER_DRAIN", "CommandInbox"]

ESTOP_LANE = "estop"
"""The inbox of E-stop requests (ModeCommands asking ESTOP), drained before everything."""
HOLDER_LANE = "holder"
"""The inbox of heartbeats and releases (a flood of acquire or take requests never delays
the holder's heartbeats, so it cannot make the holder's lease lapse)."""
INBOX_SIZES = {
    ESTOP_LANE: 16,
    HOLDER_LANE: 16,
    "lease": 64,
    "params": 16,
    "footholds": 8,
    "mode": 64,
    "velocity": 32,
}
"""Messages each inbox holds before it drops what arrives (a drain runs every control tick,
5 ms in the simulator, 10 ms in the adapter: these are floods, not bursts)."""
PER_DRAIN = {HOLDER_LANE: 8, "lease": 4, "params": 4}
"""At most this many of these are handled per drain (each is answered with a reply): a
flood waits in its inbox, then is dropped and counted, and the control tick stays on time.
The other inboxes are drained whole."""
_DRAIN_ORDER = (ESTOP_LANE, HOLDER_LANE, "lease", "params", "footholds", "mode", "velocity")
"""A plan before the mode that follows it, a grant before the commands it allows."""
_KIND_BYTE = 2 + 4 + 8
"""Offset of a ModeCommand's ``mode`` byte and of a LeaseRequest's ``action`` byte: header
(version, type), seq u32, t_sent f64."""


class CommandInbox:
    """Subscribes to cmd/velocity, cmd/mode, cmd/estop and cmd/footholds of ``topics`` and
    answers queries on cmd/lease.

    ``on_velocity(cmd, arrived)``, ``on_mode(cmd, arrived)``, ``on_footholds(plan)``,
    ``on_lease(request, arrived, query)`` and (if given: a robot with tunable parameters)
    ``on_param(set, arrived, query)``, answering queries on params/set, run on the thread
    that calls :meth:`drain`; ``arrived`` is the receive time on ``clock`` (monotonic by
    default); ``on_lease`` and ``on_param`` must reply to ``query``. ``name`` prefixes the
    stderr lines. A message on cmd/estop that is not an E-stop request is dropped as a bad
    message.
    """

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        *,
        on_velocity: Callable[[VelocityCommand, float], object],
        on_mode: Callable[[ModeCommand, float], object],
        on_footholds: Callable[[FootholdPlan], object],
        on_lease: Callable[[LeaseRequest, float, zenoh.Query], object],
        on_param: Callable[[ParamSet, float, zenoh.Query], object] | None = None,
        name: str,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self.bad_messages = 0
        """Commands dropped because their bytes did not decode."""
        self.dropped = dict.fromkeys(_DRAIN_ORDER, 0)
        """Commands dropped because their key's inbox was full, by inbox."""
        self._clock = clock
        self._routes: dict[str, tuple[type, Callable]] = {
            "mode": (ModeCommand, on_mode),
            "lease": (LeaseRequest, on_lease),
            "footholds": (FootholdPlan, lambda m, at: on_footholds(m)),
            "velocity": (VelocityCommand, on_velocity),
            "params": (ParamSet, on_param),
        }
        self._routes[ESTOP_LANE] = self._routes["mode"]
        self._routes[HOLDER_LANE] = self._routes["lease"]
        self._queues: dict[str, collections.deque[tuple[bytes, float, object]]] = {
            lane: collections.deque() for lane in _DRAIN_ORDER
        }
        keys = {
            "mode": topics.cmd_mode,
            "footholds": topics.cmd_footholds,
            "velocity": topics.cmd_velocity,
        }
        self._keys = {**keys, ESTOP_LANE: topics.cmd_estop, "lease": topics.cmd_lease}
        self._keys[HOLDER_LANE] = topics.cmd_lease
        self._keys["params"] = topics.params_set
        self._subs = [
            session.declare_subscriber(key, self._enqueuer(lane)) for lane, key in keys.items()
        ]
        self._subs.append(session.declare_subscriber(topics.cmd_estop, self._on_estop_key))
        self._subs.append(session.declare_queryable(topics.cmd_lease, self._query_to("lease")))
        if on_param is not None:
            self._subs.append(
                session.declare_queryable(topics.params_set, self._query_to("params"))
            )

    def _enqueuer(self, lane: str) -> Callable[[zenoh.Sample], None]:
        def enqueue(sample: zenoh.Sample) -> None:
            self.put(lane, sample.payload.to_bytes())

        return enqueue

    def _on_estop_key(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        if len(payload) > _KIND_BYTE and payload[_KIND_BYTE] == ModeRequest.ESTOP:
            self.put(ESTOP_LANE, payload)
        else:  # only E-stops travel there (the key watchers may put on)
            self.bad_messages += 1
            print(
                f"{self.name}: dropped a message on {self._keys[ESTOP_LANE]} that is no E-stop",
                file=sys.stderr,
                flush=True,
            )

    def _query_to(self, lane: str) -> Callable[[zenoh.Query], None]:
        def enqueue(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            if not self.put(lane, payload, query):
                query.drop()

        return enqueue

    def put(self, lane: str, payload: bytes, query: object = None) -> bool:
        """Queue one message as its subscriber does; False if its inbox was full (counted)."""
        kind = payload[_KIND_BYTE] if len(payload) > _KIND_BYTE else -1
        if lane == "mode" and kind == ModeRequest.ESTOP:
            lane = ESTOP_LANE
        elif lane == "lease" and kind in (LeaseAction.HEARTBEAT, LeaseAction.RELEASE):
            lane = HOLDER_LANE
        queue = self._queues[lane]
        if len(queue) >= INBOX_SIZES[lane]:
            self.dropped[lane] += 1
            return False
        queue.append((payload, self._clock(), query))
        return True

    def queued(self, lane: str = "lease") -> int:
        """Messages waiting in one inbox (lease: both lease inboxes)."""
        if lane == "lease":
            return len(self._queues["lease"]) + len(self._queues[HOLDER_LANE])
        return len(self._queues[lane])

    def drain(self) -> None:
        """Decode and dispatch everything queued so far: E-stops first, then lease requests,
        foothold plans, mode and velocity commands (each key in its arrival order)."""
        for lane in _DRAIN_ORDER:
            queue = self._queues[lane]
            cls, handler = self._routes[lane]
            for _ in range(PER_DRAIN.get(lane, len(queue))):
                if not queue:
                    break
                payload, arrived, query = queue.popleft()
                try:
                    msg = decode(payload, cls)
                except DecodeError as exc:
                    self.bad_messages += 1
                    print(
                        f"{self.name}: dropped bad message on {self._keys[lane]}: {exc}",
                        file=sys.stderr,
                        flush=True,
                    )
                    if query is not None:
                        with contextlib.suppress(zenoh.ZError):
                            query.reply_err(f"not a {cls.__name__}: {exc}".encode())
                        query.drop()
                    continue
                if query is None:
                    handler(msg, arrived)
                    continue
                try:
                    handler(msg, arrived, query)
                finally:
                    query.drop()

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
