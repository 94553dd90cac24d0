"""The robot side's parameter desk: live parameters over Zenoh (docs/parameters.md).

``params/list`` (queryable) answers every parameter's declaration
(:class:`onboard.parameters.ParamSpec`) with its value in force, as JSON. ``params/set``
(queries through the CommandInbox, answered on the process's loop) takes a signed
:class:`~robot_link.messages.ParamSet` from the lease holder and answers a ParamAnswer: the
value that will be in force (clamped to the range, or refused with the reason; a set that
changes nothing says so). A change waits for its safe point (``safe_now()``: the robot is in
flight or not hopping, never mid-stance), then is applied by the process's ``apply`` and
published as a :class:`~robot_link.messages.ParamChanged` on ``params/event``. Every answered
set, whoever sent it, is published with its answer as a
:class:`~robot_link.messages.ParamSetAnswered` on ``params/answered`` (without the set's lease
token or signature), so the flight log holds each set and what became of it.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import threading
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from onboard.parameters import Applies, ParamError, ParamSpec, check_value
from robot_link._schema import encode
from robot_link.messages import (
    ParamAnswer,
    ParamChanged,
    ParamSet,
    ParamSetAnswered,
    ParamStatus,
)
from robot_link.robot_side.supervisor import Supervisor
from robot_link.topics import Topics

__all__ = ["LIST_FORMAT", "ParamBinding", "ParamDesk", "answered"]

LIST_FORMAT = 1
"""Version of the ``params/list`` JSON (``{"format", "version", "params": [...]}``)."""


def answered(req: ParamSet, answer: ParamAnswer) -> ParamSetAnswered:
    """The record of one set and its answer: who asked what, and the answer; the set's
    lease token and signature (``lease``, ``auth_seq``, ``auth``) stay out."""
    return ParamSetAnswered(
        seq=answer.seq,
        t=answer.t,
        sender=req.sender,
        sent_unix=req.t_sent,
        command_seq=req.seq,
        name=req.name,
        requested=req.value,
        status=answer.status,
        value=answer.value,
        clamped=answer.clamped,
        reason=answer.reason,
    )


@dataclass(frozen=True)
class ParamBinding:
    """How a robot process exposes its parameters: their declarations, ``read()`` (the
    values in force by name), ``apply(changes)`` (put them in force: called at a safe point,
    on the process's loop) and ``safe_now()`` (a change may take effect now)."""

    specs: tuple[ParamSpec, ...]
    read: Callable[[], dict[str, float]]
    apply: Callable[[dict[str, float]], object]
    safe_now: Callable[[], bool]


class ParamDesk:
    """Serves one robot's parameters. ``clock()`` is the robot clock of answers and events,
    ``unix()`` the robot side's Unix time (for the lease's words)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        binding: ParamBinding,
        supervisor: Supervisor,
        *,
        clock: Callable[[], float],
        unix: Callable[[], float],
    ) -> None:
        self.binding = binding
        self._unix = unix
        self.specs = {s.name: s for s in binding.specs}
        self.supervisor = supervisor
        self._clock = clock
        self._lock = threading.Lock()
        self._values = dict(binding.read())
        """The values in force (the loop's copy, read by the list queryable's thread)."""
        self.start_values = dict(self._values)
        """The values this robot side started with: the listing's ``default`` (what
        "changed" means to its operator; e.g. the estimator preset's SHOVE gains), beside
        the declaration's ``declared_default`` (the dataclass default)."""
        self._pending: dict[str, tuple[float, str]] = {}
        """name -> (value, who): accepted, waiting for the safe point."""
        self.version = 0
        """+1 per change put in force since start."""
        self._seq = itertools.count(1)
        self._event_seq = itertools.count(1)
        self._pub = session.declare_publisher(topics.params_event)
        self._answered = session.declare_publisher(topics.params_answered)
        self._list = session.declare_queryable(topics.params_list, self._answer_list)

    # -- list (any thread) ----------------------------------------------------------------

    def listing(self) -> dict:
        """The ``params/list`` JSON object."""
        with self._lock:
            values, pending = dict(self._values), dict(self._pending)
        return {
            "format": LIST_FORMAT,
            "version": self.version,
            "params": [
                spec.to_json()
                | {
                    "declared_default": spec.default,
                    "default": self.start_values[name],
                    "value": values[name],
                }
                | ({"pending": pending[name][0]} if name in pending else {})
                for name, spec in self.specs.items()
            ],
        }

    def _answer_list(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, json.dumps(self.listing()).encode())

    # -- set (the process's loop) ---------------------------------------------------------

    def on_request(self, req: ParamSet, arrived: float, query: zenoh.Query) -> None:
        """A ParamSet from the inbox: answer it in the query's reply."""
        answer = self.decide(req)
        self._answered.put(encode(answered(req, answer)))  # the set first, then its effect
        if answer.status is ParamStatus.APPLIED:
            self.apply_due()  # a safe point now: in force before the asker hears "applied"
        query.reply(query.key_expr, encode(answer))

    def decide(self, req: ParamSet) -> ParamAnswer:
        """The answer to ``req`` (an accepted change is queued for its safe point; APPLIED:
        the safe point is now, and the caller puts it in force with :meth:`apply_due`)."""
        spec = self.specs.get(req.name)
        now = self._values.get(req.name, 0.0)

        def answer(status: ParamStatus, value: float, reason: str = "", clamped=False):
            return ParamAnswer(
                seq=next(self._seq),
                t=self._clock(),
                command_seq=req.seq,
                name=req.name,
                status=status,
                requested=req.value,
                value=value,
                clamped=clamped,
                reason=reason,
            )

        if not self.supervisor.lease.authorize(req):
            who = self.supervisor.lease.describe(self._unix())
            return answer(ParamStatus.REFUSED, now, f"only the lease holder may set ({who})")
        if spec is None:
            return answer(ParamStatus.REFUSED, 0.0, f"unknown parameter {req.name!r}")
        if spec.applies is Applies.RESTART:
            return answer(ParamStatus.REFUSED, now, "read at start only: restart to change it")
        try:
            value, clamped = check_value(spec, req.value)
        except ParamError as exc:
            return answer(ParamStatus.REFUSED, now, str(exc))
        clamp = f"clamped to [{spec.minimum:g}, {spec.maximum:g}] {spec.unit}" if clamped else ""
        with self._lock:
            if value == now:
                self._pending.pop(req.name, None)  # asked back to what is in force
                return answer(ParamStatus.UNCHANGED, now, clamp or "already in force", clamped)
            self._pending[req.name] = (value, req.sender)
        if self.binding.safe_now():
            return answer(ParamStatus.APPLIED, value, clamp, clamped)
        why = f"takes effect at the {spec.applies.value}"
        return answer(ParamStatus.PENDING, value, f"{clamp}; {why}" if clamp else why, clamped)

    def apply_due(self) -> list[ParamChanged]:
        """From the process's loop: put pending changes in force if now is a safe point;
        the ParamChanged events published."""
        if not self._pending or not self.binding.safe_now():
            return []
        with self._lock:
            pending, self._pending = self._pending, {}
        self.binding.apply({name: value for name, (value, _) in pending.items()})
        events = []
        with self._lock:
            for name, (value, who) in pending.items():
                old = self._values[name]
                self._values[name] = value
                self.version += 1
                events.append(
                    ParamChanged(
                        seq=next(self._event_seq),
                        t=self._clock(),
                        name=name,
                        old=old,
                        new=value,
                        by=who,
                        version=self.version,
                    )
                )
        for e in events:
            self._pub.put(encode(e))
        return events

    def close(self) -> None:
        for d in (self._list, self._pub, self._answered):
            with contextlib.suppress(zenoh.ZError):
                d.undeclare()
