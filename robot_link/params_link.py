"""The client side of live parameters (docs/parameters.md): list, set, watch changes.

:func:`list_params` asks ``params/list``; :func:`set_param` sends one signed ParamSet with a
:class:`~robot_link.lease_link.LeaseClient`'s grant and returns the ParamAnswer; a
``PENDING`` answer is followed by a ParamChanged on ``params/event`` when the change takes
effect (:func:`wait_changed`). Used by ``hopper param`` and the station.
"""

from __future__ import annotations

import json
import threading
import time

import zenoh

from robot_link._schema import DecodeError, decode, encode
from robot_link.lease_link import LeaseClient
from robot_link.messages import ParamAnswer, ParamChanged, ParamSet
from robot_link.topics import Topics

__all__ = ["ParamWatch", "list_params", "send_param_set", "set_param"]


def list_params(session: zenoh.Session, robot: str, timeout: float = 2.0) -> dict | None:
    """The robot's ``params/list`` object (``{"format", "version", "params": [...]}``), or
    None when nothing answers within ``timeout`` s (no robot side, or one without tunable
    parameters). A replay's answer (marked ``"replay"``: the parameters at its cursor) is
    taken only when no live robot side answers too."""
    deadline = time.monotonic() + timeout
    while (remaining := deadline - time.monotonic()) > 0:
        replies = session.get(
            Topics(robot).params_list,
            timeout=min(0.5, remaining),
            consolidation=zenoh.ConsolidationMode.NONE,
        )
        found = []
        for reply in replies:
            if reply.ok is not None:
                try:
                    listing = json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    continue
                if isinstance(listing, dict):
                    found.append(listing)
        if found:
            live = [x for x in found if "replay" not in x]
            return (live or found)[0]
    return None


def set_param(
    session: zenoh.Session,
    lease: LeaseClient,
    name: str,
    value: float,
    *,
    seq: int,
    timeout: float = 2.0,
) -> ParamAnswer | None:
    """Send one ParamSet signed with ``lease``'s grant; its ParamAnswer, or None when no
    answer came within ``timeout`` s."""
    req = ParamSet(seq=seq, t_sent=time.time(), name=name, value=float(value), sender=lease.name)
    return send_param_set(session, lease.robot, lease.sign(req), timeout=timeout)


def send_param_set(
    session: zenoh.Session, robot: str, req: ParamSet, *, timeout: float = 2.0
) -> ParamAnswer | None:
    """Send one ParamSet as it is (signed already) as a query on ``params/set``; the
    ParamAnswer to it, or None when none came within ``timeout`` s."""
    replies = session.get(Topics(robot).params_set, payload=encode(req), timeout=timeout)
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            answer = decode(reply.ok.payload.to_bytes(), ParamAnswer)
        except DecodeError:
            continue
        if answer.command_seq == req.seq and answer.name == req.name:
            return answer
    return None


class ParamWatch:
    """Collects the ParamChanged events of one robot (thread-safe)."""

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self.events: list[ParamChanged] = []
        self._sub = session.declare_subscriber(Topics(robot).params_event, self._on_event)

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            e = decode(sample.payload.to_bytes(), ParamChanged)
        except DecodeError:
            return
        with self._cond:
            self.events.append(e)
            self._cond.notify_all()

    def wait_changed(self, name: str, timeout: float) -> ParamChanged | None:
        """The first ParamChanged of ``name`` seen (already, or within ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for e in self.events:
                    if e.name == name:
                        return e
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)

    def close(self) -> None:
        self._sub.undeclare()
