"""robot_link: the contract between the ground station and the robot side.

Public surface: the message catalogue and its codec, the topics, the Zenoh helpers.
"""

from robot_link._schema import (
    CATALOGUE,
    PROTOCOL_VERSION,
    DecodeError,
    MessageError,
    decode,
    describe,
    encode,
    from_json_dict,
    json_schema,
    to_json_dict,
    validate,
)
from robot_link.messages import (
    Ack,
    Foothold,
    FootholdPlan,
    HopEvent,
    LinkStats,
    Mode,
    ModeCommand,
    ModeRequest,
    Phase,
    RobotState,
    Truth,
    VelocityCommand,
)
from robot_link.topics import DEFAULT_ROBOT, Topics, message_type_for_key
from robot_link.zenoh_link import (
    DEFAULT_ENDPOINT,
    SessionError,
    open_session,
    operator_side_config,
    robot_side_config,
    zenoh_config,
)

__all__ = [
    "CATALOGUE",
    "DEFAULT_ENDPOINT",
    "DEFAULT_ROBOT",
    "PROTOCOL_VERSION",
    "Ack",
    "DecodeError",
    "Foothold",
    "FootholdPlan",
    "LinkStats",
    "HopEvent",
    "MessageError",
    "Mode",
    "ModeCommand",
    "ModeRequest",
    "Phase",
    "RobotState",
    "SessionError",
    "Topics",
    "Truth",
    "VelocityCommand",
    "decode",
    "describe",
    "encode",
    "from_json_dict",
    "json_schema",
    "message_type_for_key",
    "open_session",
    "operator_side_config",
    "robot_side_config",
    "to_json_dict",
    "validate",
    "zenoh_config",
]
