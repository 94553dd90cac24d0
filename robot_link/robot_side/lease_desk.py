"""The robot side's lease desk: the pilot lease over Zenoh (docs/safety.md).

It answers each LeaseRequest (a query on ``cmd/lease``) with a LeaseGrant in the query's
reply, lets a silent holder's lease lapse, and publishes LeaseState on ``lease`` at every
change and at ``STATE_HZ``. It runs on the process's own loop (requests come through its
CommandInbox); clients are :class:`robot_link.lease_link.LeaseClient`.
"""

from __future__ import annotations

import contextlib
import itertools
import time
from collections.abc import Callable

import zenoh

from robot_link._schema import encode
from robot_link.messages import LeaseGrant, LeaseRequest, LeaseState
from robot_link.robot_side.lease import PilotLease
from robot_link.robot_side.supervisor import Supervisor
from robot_link.topics import Topics

__all__ = ["STATE_HZ", "LeaseDesk", "RobotClock"]

STATE_HZ = 2.0
"""LeaseState messages per second besides the ones sent at each change."""
REJECTED_NEWS_S = 0.1
"""A change of the rejected-command count alone is published at most this often, s."""


class RobotClock:
    """The robot side's clocks: ``monotonic()`` for every timeout, and ``unix(mono)``, the Unix
    time of a monotonic instant, anchored once at the start so that a step of the wall clock
    while running changes no age and no timeout."""

    def __init__(self) -> None:
        self._mono0 = time.monotonic()
        self._unix0 = time.time()

    @staticmethod
    def monotonic() -> float:
        return time.monotonic()

    def unix(self, mono: float | None = None) -> float:
        mono = time.monotonic() if mono is None else mono
        return self._unix0 + (mono - self._mono0)


class LeaseDesk:
    """The robot side's lease desk. ``clock()`` is the robot clock (s) of LeaseGrant.t and
    LeaseState.t; ``times`` the monotonic and Unix clocks."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        supervisor: Supervisor,
        *,
        clock: Callable[[], float],
        times: RobotClock,
    ) -> None:
        self.supervisor = supervisor
        self._clock = clock
        self._times = times
        self._pub = session.declare_publisher(topics.lease)
        self._seq = itertools.count(1)
        self._grant_seq = itertools.count(1)
        self.answered = 0
        """Lease requests answered so far."""
        self._next_periodic = 0.0
        self._last_publish = 0.0
        self._published_rejected = 0

    @property
    def lease(self) -> PilotLease:
        return self.supervisor.lease

    def on_request(self, req: LeaseRequest, arrived: float, query: zenoh.Query) -> None:
        """A LeaseRequest (the payload of ``query``) that arrived at monotonic ``arrived``:
        decide, answer in the query's reply (the grant's key goes to the asker alone),
        publish the new state."""
        unix = self._times.unix(arrived)
        decision = self.supervisor.on_lease(req, arrived, unix, self._clock())
        grant = LeaseGrant(
            seq=next(self._grant_seq),
            t=self._clock(),
            command_seq=req.seq,
            accepted=decision.accepted,
            reason=decision.reason[:255],
            client=req.client[:255],
            lease=decision.token,
            key=decision.key.hex(),
        )
        with contextlib.suppress(zenoh.ZError):  # the asker may have given up
            query.reply(query.key_expr, encode(grant))
        self.answered += 1
        if decision.changed:
            self.publish()

    def tick(self, now: float | None = None) -> None:
        """From the process's loop (``now`` monotonic): lapse a silent holder, publish when
        due."""
        now = time.monotonic() if now is None else now
        lapsed = self.supervisor.tick(now, self._times.unix(now), self._clock())
        rejected_news = (
            self.lease.rejected != self._published_rejected
            and now - self._last_publish >= REJECTED_NEWS_S
        )
        if lapsed or rejected_news or now >= self._next_periodic:
            self.publish(now)

    def state(self, now: float | None = None) -> LeaseState:
        lease = self.lease
        h = lease.holder
        return LeaseState(
            seq=next(self._seq),
            t=self._clock(),
            t_unix=self._times.unix(now),
            holder=h.client if h else "",
            holder_name=h.name if h else "",
            since=lease.since,
            since_unix=lease.since_unix,
            change=lease.change,
            previous_name=lease.previous_name,
            rejected=min(lease.rejected, 0xFFFFFFFF),
            last_rejected=lease.last_rejected[:255],
        )

    def publish(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        self._pub.put(encode(self.state(now)))
        self._last_publish = now
        self._next_periodic = now + 1.0 / STATE_HZ
        self._published_rejected = self.lease.rejected

    def close(self) -> None:
        self._pub.undeclare()
