"""One robot-side core, run by every robot-side process (``hopper sim``, ``hopper xbee``,
``hopper replay``): what a robot owes the bus (docs/safety.md).

:class:`RobotSide` declares the robot's publishers and numbers their messages, answers
``info`` from a :class:`~robot_link.robot_side.info.RobotInfo`, holds the liveliness token
``alive``, and, for a robot that takes commands, runs the supervisor (command ages, hold,
clamps, the E-stop latch and its epoch), the lease desk and the per-key command inboxes, and
publishes every Ack. The process around it owns the loop: it calls :meth:`RobotSide.drain`
and :meth:`RobotSide.tick` from it, and handles what only it can do (move the robot).
"""

from __future__ import annotations

import collections
import contextlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import zenoh

from robot_link._schema import encode
from robot_link.messages import Ack, FootholdPlan, ModeCommand, VelocityCommand
from robot_link.robot_side.inbox import CommandInbox
from robot_link.robot_side.info import RobotInfo
from robot_link.robot_side.lease_desk import LeaseDesk, RobotClock
from robot_link.robot_side.params import ParamBinding, ParamDesk
from robot_link.robot_side.supervisor import Supervisor
from robot_link.topics import Topics
from robot_link.zenoh_link import MODE_QOS

__all__ = ["CommandHandlers", "RobotSide", "RobotSideError"]


class RobotSideError(RuntimeError):
    """The robot side cannot start (its reason is one line for the user)."""


@dataclass(frozen=True)
class CommandHandlers:
    """What the process does with the commands the supervisor lets through. Each gets the
    decoded command and its monotonic arrival time."""

    on_mode: Callable[[ModeCommand, float], object]
    on_footholds: Callable[[FootholdPlan], object]
    on_holder_change: Callable[[], object] | None = None
    """The lease changed hands: drop what the previous holder asked for (its foothold
    plan); the supervisor has ended its velocity and foothold mode already."""


class RobotSide:
    """The robot's face on one Zenoh session.

    ``publishes`` names the keys of :class:`~robot_link.topics.Topics` this robot publishes
    besides ``ack`` and ``lease`` (e.g. ``("state", "truth", "hop")``). ``info()`` describes
    the robot when asked (a replay's is the recorded JSON object, marked as a replay).
    ``supervisor`` and ``commands`` together make a commanded robot; without them (a replay)
    nothing is subscribed and no Ack is sent. ``clock()`` is the robot clock of Ack.t and
    LeaseState.t. ``exclusive``: refuse to start while another robot side of this name is
    alive (a replay must not pose as a live robot, docs/safety.md). ``params``: a commanded
    robot's tunable parameters (``params/list``, ``params/set``, ``params/event``).
    """

    def __init__(
        self,
        session: zenoh.Session,
        robot: str,
        *,
        info: Callable[[], RobotInfo | Mapping[str, Any]],
        publishes: tuple[str, ...],
        clock: Callable[[], float],
        name: str,
        supervisor: Supervisor | None = None,
        commands: CommandHandlers | None = None,
        exclusive: bool = False,
        params: ParamBinding | None = None,
    ) -> None:
        self.topics = t = Topics(robot)
        self.robot = robot
        self.name = name
        self.supervisor = supervisor
        self.times = RobotClock()
        self._clock = clock
        self._describe = info
        self._seq: collections.Counter[str] = collections.Counter()
        if exclusive and self._someone_alive(session):
            raise RobotSideError(
                f"a live robot side named {robot!r} is on this bus ({t.alive} is held): "
                "choose another name (--robot) or stop it first"
            )
        self._pubs = {key: session.declare_publisher(getattr(t, key)) for key in publishes}
        self.lease: LeaseDesk | None = None
        self.inbox: CommandInbox | None = None
        self.params: ParamDesk | None = None
        if supervisor is not None and commands is not None:
            self._pubs["ack"] = session.declare_publisher(t.ack, **MODE_QOS)
            self.lease = LeaseDesk(session, t, supervisor, clock=clock, times=self.times)
            if params is not None:
                self.params = ParamDesk(
                    session, t, params, supervisor, clock=clock, unix=self.times.unix
                )
            self.inbox = CommandInbox(
                session,
                t,
                on_velocity=self._on_velocity,
                on_mode=commands.on_mode,
                on_footholds=commands.on_footholds,
                on_lease=self.lease.on_request,
                on_param=self.params.on_request if self.params is not None else None,
                name=name,
                clock=self.times.monotonic,
            )
        self._commands = commands
        self._holder_changes = 0
        self._info = session.declare_queryable(t.info, self._answer_info)
        self._alive = session.liveliness().declare_token(t.alive)

    def _someone_alive(self, session: zenoh.Session) -> bool:
        replies = session.liveliness().get(self.topics.alive, timeout=1.0)
        return any(reply.ok is not None for reply in replies)

    # -- info ---------------------------------------------------------------------------------

    def _answer_info(self, query: zenoh.Query) -> None:
        info = self._describe()
        payload = info.to_json() if isinstance(info, RobotInfo) else json.dumps(info).encode()
        query.reply(query.key_expr, payload)

    # -- publishing ---------------------------------------------------------------------------

    def next_seq(self, key: str) -> int:
        """The next message counter of ``key``: 1, 2, 3... (a gap is a loss)."""
        self._seq[key] += 1
        return self._seq[key]

    def put(self, key: str, msg: object) -> None:
        """Publish an encoded message on one of this robot's keys."""
        self._pubs[key].put(encode(msg))

    def ack(self, **fields) -> None:
        """Publish an Ack (a ModeCommand's or, through the lease desk, a LeaseRequest's);
        ``mode`` defaults to the supervisor's."""
        assert self.supervisor is not None
        fields.setdefault("mode", self.supervisor.mode)
        self.put("ack", Ack(seq=self.next_seq("ack"), t=self._clock(), **fields))

    # -- commands -----------------------------------------------------------------------------

    def _on_velocity(self, cmd: VelocityCommand, arrived: float) -> None:
        assert self.supervisor is not None
        self.supervisor.on_velocity(cmd, arrived, self.times.unix(arrived))

    def drain(self) -> None:
        """Handle every command queued since the last call (from the process's loop)."""
        if self.inbox is not None:
            self.inbox.drain()
            self._holder_news()

    def tick(self) -> None:
        """From the process's loop: lapse a silent pilot's lease, publish LeaseState, put
        parameter changes in force at their safe point."""
        if self.lease is not None:
            self.lease.tick()
            self._holder_news()
        if self.params is not None:
            self.params.apply_due()

    def _holder_news(self) -> None:
        sup, handlers = self.supervisor, self._commands
        if sup is None or sup.holder_changes == self._holder_changes:
            return
        self._holder_changes = sup.holder_changes
        if handlers is not None and handlers.on_holder_change is not None:
            handlers.on_holder_change()

    def setpoint(self):
        """The velocity in force now (hop in place when commands stop)."""
        assert self.supervisor is not None
        return self.supervisor.setpoint(self.times.monotonic())

    @property
    def bad_messages(self) -> int:
        return self.inbox.bad_messages if self.inbox is not None else 0

    def close(self) -> None:
        """Undeclare everything (the session itself is closed by its owner). Twice is once."""
        declared = [self._alive, self._info, *self._pubs.values()]
        self._pubs = {}
        self._alive = self._info = None
        if self.inbox is not None:
            self.inbox.close()
            self.inbox = None
        if self.lease is not None:
            self.lease.close()
            self.lease = None
        if self.params is not None:
            self.params.close()
            self.params = None
        for d in declared:
            if d is not None:
                with contextlib.suppress(zenoh.ZError):
                    d.undeclare()
