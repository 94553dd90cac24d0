"""``hopper/{robot}/info``: the robot's description, one declaration for every robot side.

A station draws and limits its page from it (terrain, command limits, what the robot can do),
``hopper echo`` prints it, the flight log keeps it. :class:`RobotInfo` is that declaration;
:func:`info_schema` is its JSON Schema (as the messages have theirs), and a field left
``None`` is absent from the JSON (a robot that does not know it says nothing).
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from onboard.limits import CommandLimits
from robot_link.robot_side.lease import LeaseParams
from robot_link.robot_side.supervisor import SafetyParams

__all__ = ["KINDS", "CommandLimits", "LeaseTiming", "RobotInfo", "info_schema", "limits_of"]

KINDS = ("simulator", "xbee", "replay")
"""What answers: the simulator, the radio adapter of a real robot, or a flight log's replay."""


def limits_of(params: SafetyParams) -> CommandLimits:
    """The command limits a supervisor clamps to, as ``info`` says them."""
    return CommandLimits(vx_max=params.vx_max, vz_min=params.vz_min, vz_max=params.vz_max)


@dataclass(frozen=True, kw_only=True)
class LeaseTiming:
    """How clients keep the pilot lease."""

    lapse_s: float = field(metadata={"unit": "s", "doc": "no heartbeat for this long: lapsed"})
    heartbeat_s: float = field(metadata={"unit": "s", "doc": "how often the holder heartbeats"})

    @classmethod
    def of(cls, params: LeaseParams) -> LeaseTiming:
        return cls(lapse_s=params.lapse_s, heartbeat_s=params.heartbeat_s)


def _doc(text: str, unit: str = "") -> dict[str, str]:
    return {"doc": text, "unit": unit}


@dataclass(frozen=True, kw_only=True)
class RobotInfo:
    """The robot's description (every field's meaning and unit in its metadata)."""

    robot: str = field(metadata=_doc("the robot's name, the {robot} of its keys"))
    kind: str = field(metadata=_doc("who answers: " + ", ".join(KINDS)))
    planar: bool = field(metadata=_doc("the robot lives in the x-z plane (y = 0, pitch only)"))
    terrain: tuple[dict[str, Any], ...] = field(
        metadata=_doc("the terrain's pieces (kind, position and size, m), for drawing")
    )
    limits: CommandLimits = field(metadata=_doc("command limits"))
    vz_nominal: float = field(metadata=_doc("takeoff vz of hopping in place", "m/s"))
    has_truth: bool = field(metadata=_doc("hopper/{robot}/truth is published (a simulator)"))
    footholds: bool = field(metadata=_doc("the robot follows foothold plans"))
    lease: LeaseTiming = field(metadata=_doc("how clients keep the pilot lease"))
    estop_confirmed: bool = field(
        default=True,
        metadata=_doc(
            "the robot reports its E-stop latch (RobotState.estop); False: an E-stop is sent "
            "but cannot be confirmed (the salto1p lab firmware)"
        ),
    )
    rate_hz: float | None = field(default=None, metadata=_doc("state publish rate", "Hz"))
    scenario: str | None = field(default=None, metadata=_doc("the simulator's scenario"))
    controller: str | None = field(default=None, metadata=_doc("velocity controller"))
    estimation: str | None = field(default=None, metadata=_doc("mocap or onboard"))
    sensors: str | None = field(default=None, metadata=_doc("sensor model"))
    estimator: str | None = field(default=None, metadata=_doc("onboard estimator"))
    friction_mu: float | None = field(default=None, metadata=_doc("foot-ground friction"))
    protocol: str | None = field(default=None, metadata=_doc("radio protocol (xbee)"))
    telemetry: bool | None = field(default=None, metadata=_doc("the robot streams telemetry"))
    notes: str | None = field(default=None, metadata=_doc("what a user must know, in words"))
    t: float | None = field(default=None, metadata=_doc("robot clock at the answer", "s"))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object served (``None`` fields left out)."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if dataclasses.is_dataclass(value):
                value = dataclasses.asdict(value)
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    def to_json(self) -> bytes:
        return json.dumps(self.to_dict()).encode()


_JSON_TYPES = {str: "string", bool: "boolean", float: "number", int: "integer"}


def _schema_of(tp: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(tp):
        return _object_schema(tp)
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return _schema_of(inner)
    if origin is tuple:
        return {"type": "array", "items": {"type": "object"}}
    return {"type": _JSON_TYPES[tp]}


def _object_schema(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    props, required = {}, []
    for f in dataclasses.fields(cls):
        prop = _schema_of(hints[f.name])
        doc, unit = f.metadata.get("doc", ""), f.metadata.get("unit", "")
        prop["description"] = f"{doc} ({unit})" if unit else doc
        props[f.name] = prop
        if f.default is dataclasses.MISSING:
            required.append(f.name)
    return {"type": "object", "properties": props, "required": required}


def info_schema() -> dict[str, Any]:
    """The JSON Schema of the ``info`` object (extra keys allowed: a replay adds its own)."""
    schema = _object_schema(RobotInfo)
    schema["title"] = "RobotInfo"
    schema["properties"]["kind"]["enum"] = list(KINDS)
    return schema
