"""The robot side's command subscribers, shared by every robot-side process (the simulator
node, the XBee adapter).

Zenoh callbacks only queue the raw bytes (a slow callback would delay the whole session,
docs/architecture.md, "Libraries"); :meth:`CommandInbox.drain`, called from the process's own
loop, decodes and dispatches. Bad bytes are counted and reported on stderr, never raised.
"""

from __future__ import annotations

import collections
import sys
import time
from collections.abc import Callable

import zenoh

from robot_link._schema import DecodeError, decode
from robot_link.messages import FootholdPlan, LeaseRequest, ModeCommand, VelocityCommand
from robot_link.topics import Topics

__all__ = ["CommandInbox"]


class CommandInbox:
    """Subscribes to cmd/velocity, cmd/mode, cmd/footholds and cmd/lease of ``topics``.

    ``on_velocity(cmd, arrived_unix_s)``, ``on_mode(cmd)``, ``on_footholds(plan)``,
    ``on_lease(request, arrived_unix_s)`` run on the thread that calls :meth:`drain`. ``name``
    prefixes the stderr lines.
    """

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        *,
        on_velocity: Callable[[VelocityCommand, float], object],
        on_mode: Callable[[ModeCommand], object],
        on_footholds: Callable[[FootholdPlan], object],
        on_lease: Callable[[LeaseRequest, float], object],
        name: str,
    ) -> None:
        self.name = name
        self.bad_messages = 0
        """Commands dropped because their bytes did not decode."""
        self._queue: collections.deque[tuple[str, bytes, float]] = collections.deque(maxlen=256)
        self._routes = {
            topics.cmd_velocity: (VelocityCommand, lambda m, at: on_velocity(m, at)),
            topics.cmd_mode: (ModeCommand, lambda m, at: on_mode(m)),
            topics.cmd_footholds: (FootholdPlan, lambda m, at: on_footholds(m)),
            topics.cmd_lease: (LeaseRequest, lambda m, at: on_lease(m, at)),
        }
        self._subs = [session.declare_subscriber(k, self._enqueue) for k in self._routes]

    def _enqueue(self, sample: zenoh.Sample) -> None:
        self._queue.append((str(sample.key_expr), sample.payload.to_bytes(), time.time()))

    def drain(self) -> None:
        """Decode and dispatch everything queued so far."""
        while self._queue:
            key, payload, arrived = self._queue.popleft()
            cls, handler = self._routes[key]
            try:
                msg = decode(payload, cls)
            except DecodeError as exc:
                self.bad_messages += 1
                print(
                    f"{self.name}: dropped bad message on {key}: {exc}", file=sys.stderr, flush=True
                )
                continue
            handler(msg, arrived)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
