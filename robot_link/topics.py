"""Zenoh key expressions of one robot (docs/architecture.md, "Topics")."""

from __future__ import annotations

from dataclasses import dataclass

from robot_link._schema import CATALOGUE, MessageError

CATALOGUE_BY_NAME = {cls.__name__: cls for cls in CATALOGUE}

DEFAULT_ROBOT = "salto"


@dataclass(frozen=True)
class Topics:
    """All keys of robot ``robot``: ``Topics("salto").state == "hopper/salto/state"``."""

    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        if not self.robot or any(c in self.robot for c in "/*$?#"):
            raise ValueError(f"robot id {self.robot!r} must be one key chunk (no / * $ ? #)")

    def key(self, suffix: str) -> str:
        return f"hopper/{self.robot}/{suffix}"

    @property
    def state(self) -> str:
        return self.key("state")

    @property
    def hop(self) -> str:
        return self.key("hop")

    @property
    def truth(self) -> str:
        return self.key("truth")

    @property
    def cmd_velocity(self) -> str:
        return self.key("cmd/velocity")

    @property
    def cmd_footholds(self) -> str:
        return self.key("cmd/footholds")

    @property
    def cmd_mode(self) -> str:
        return self.key("cmd/mode")

    @property
    def cmd_estop(self) -> str:
        """E-stop requests only (ModeCommand, mode estop): the one command key the router
        lets watchers publish on (docs/safety.md, invariant 10)."""
        return self.key("cmd/estop")

    @property
    def ack(self) -> str:
        return self.key("ack")

    @property
    def cmd_lease(self) -> str:
        """Pilot lease requests (acquire, take, release, heartbeat): queries, each answered
        by a LeaseGrant in its reply."""
        return self.key("cmd/lease")

    @property
    def lease(self) -> str:
        """The robot side's pilot lease: who holds it, since when, rejected commands."""
        return self.key("lease")

    @property
    def link(self) -> str:
        """Radio link statistics (robot-side radio adapters only)."""
        return self.key("link")

    @property
    def params_list(self) -> str:
        """Queryable: every tunable parameter as JSON, with its value in force."""
        return self.key("params/list")

    @property
    def params_set(self) -> str:
        """Parameter sets: queries (ParamSet), each answered by a ParamAnswer in its reply."""
        return self.key("params/set")

    @property
    def params_event(self) -> str:
        """ParamChanged: a parameter took a new value."""
        return self.key("params/event")

    @property
    def params_answered(self) -> str:
        """ParamSetAnswered: each set the robot side answered, and its answer (the flight
        log's record of every set)."""
        return self.key("params/answered")

    @property
    def info(self) -> str:
        """Queryable: robot description as JSON (planar, limits, terrain geometry)."""
        return self.key("info")

    @property
    def alive(self) -> str:
        """Liveliness token of the robot-side process."""
        return self.key("alive")


ALIVE_PATTERN = "hopper/*/alive"
"""Liveliness key expression matching every robot side's token (finding robots)."""


def robot_of_key(key: str) -> str:
    """The robot id of ``hopper/{robot}/...``."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != "hopper" or not parts[1]:
        raise MessageError(f"{key!r} is not a hopper/ROBOT/... key")
    return parts[1]


def message_type_for_key(key: str) -> type:
    """The message class that travels on ``key`` (``hopper/{robot}/{topic}``)."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != "hopper" or not parts[1]:
        raise MessageError(f"{key!r} is not a hopper/ROBOT/TOPIC key")
    if parts[2] == "cmd/estop":  # E-stop requests: ModeCommands on a key of their own
        return CATALOGUE_BY_NAME["ModeCommand"]
    for cls, spec in CATALOGUE.items():
        if spec.topic == parts[2]:
            return cls
    known = ", ".join(sorted([*(s.topic for s in CATALOGUE.values()), "cmd/estop"]))
    raise MessageError(f"no message travels on {parts[2]!r}; known topics: {known}")
