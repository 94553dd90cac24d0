"""The message catalogue: one declaration per message (fields, units, frames).

Frames (docs/architecture.md): world x forward, y left, z up, metres, seconds, radians.
Attitude is ZXY Euler (yaw psi, roll phi, pitch theta; thesis section 1.4). Pitch theta is the
rotation about world +y: positive pitch swings the foot backward (-x) and the head forward, so
a forward-leaning leg (foot ahead of the CG, the touchdown angle that brakes forward motion)
has negative pitch. The planar simulator lives in the x-z plane (y = 0, pitch only).

Times: ``t`` is the robot's own clock (s since the robot-side process started); ``t_sent`` is
the sender's Unix time (s), which the robot side uses to drop stale commands.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from onboard.phase import Phase
from robot_link._schema import item, message, wire


class Mode(enum.IntEnum):
    """What the robot is doing (reported in RobotState and Ack)."""

    IDLE = 0
    STAND = 1
    HOP = 2
    FOOTHOLDS = 3
    LEAP = 4
    LAND = 5
    ESTOP = 6


class ModeRequest(enum.IntEnum):
    """What the operator asks for (ModeCommand). E-stop latches until CLEAR_ESTOP."""

    STAND = 1
    HOP = 2
    FOOTHOLDS = 3
    LEAP = 4
    LAND = 5
    ESTOP = 6
    CLEAR_ESTOP = 7


class LeaseAction(enum.IntEnum):
    """What a client asks of the robot's pilot lease (LeaseRequest)."""

    ACQUIRE = 1
    """Become the pilot if nobody is (refused while another client holds the lease)."""
    TAKE = 2
    """Become the pilot whoever holds the lease now (explicit takeover; the holder is told)."""
    RELEASE = 3
    """Give the lease up (refused unless this client holds it)."""
    HEARTBEAT = 4
    """The holder is still there: without one for ``lapse_s`` (1 s) the lease lapses."""


class LeaseChange(enum.IntEnum):
    """How the pilot lease last changed hands (LeaseState)."""

    NONE = 0
    """Nobody has held it since the robot side started."""
    GRANTED = 1
    """Acquired while free."""
    TAKEN = 2
    """Taken over from the previous holder."""
    RELEASED = 3
    """Given up by its holder."""
    LAPSED = 4
    """Its holder sent no heartbeat for the lapse time (gone, frozen or cut off)."""


class Answered(enum.IntEnum):
    """What an Ack answers."""

    MODE = 1
    """A ModeCommand."""
    LEASE = 2
    """A LeaseRequest."""


@message(type_id=1, topic="state")
@dataclass(frozen=True, kw_only=True, slots=True)
class RobotState:
    """Estimator state, robot -> station at 100-200 Hz. 70 bytes encoded."""

    seq: int = wire("u32", doc="message counter, +1 per message; gaps are losses", default=0)
    t: float = wire("f64", unit="s", doc="robot clock", default=0.0)
    mode: Mode = wire("enum", enum_type=Mode, doc="current mode", default=Mode.IDLE)
    phase: Phase = wire("enum", enum_type=Phase, doc="gait phase", default=Phase.IDLE)
    x: float = wire("f32", unit="m", doc="dead-reckoned CG position, world x", default=0.0)
    z: float = wire("f32", unit="m", doc="CG height, world z", default=0.0)
    pitch: float = wire("f32", unit="rad", doc="pitch estimate (about world +y)", default=0.0)
    pitch_rate: float = wire("f32", unit="rad/s", doc="pitch rate estimate", default=0.0)
    vx: float = wire("f32", unit="m/s", doc="CG velocity estimate, world x", default=0.0)
    vz: float = wire("f32", unit="m/s", doc="CG velocity estimate, world z", default=0.0)
    leg_length: float = wire("f32", unit="m", doc="CG-to-foot distance", default=0.0)
    tail_angle: float = wire("f32", unit="rad", doc="tail wheel angle rel. body", default=0.0)
    cmd_vx: float = wire("f32", unit="m/s", doc="liftoff vx in force (clamped)", default=0.0)
    cmd_vz: float = wire("f32", unit="m/s", doc="liftoff vz in force (clamped)", default=0.0)
    clamped: bool = wire("bool", doc="the last command was clamped to limits", default=False)
    estop: bool = wire("bool", doc="E-stop latched", default=False)
    hops: int = wire("u32", doc="touchdowns since start", default=0)
    cmd_seq: int = wire(
        "u32",
        doc="seq of the newest velocity command the robot side accepted (0: none), echoed so "
        "the sender can time the command round trip",
        default=0,
    )
    estop_epoch: int = wire(
        "u32",
        doc="E-stop requests accepted since start: the latch a clear_estop must name",
        default=0,
    )


@message(type_id=2, topic="hop")
@dataclass(frozen=True, kw_only=True, slots=True)
class HopEvent:
    """One per touchdown, robot -> station."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="robot clock at touchdown", default=0.0)
    hop: int = wire("u32", doc="touchdown index", default=0)
    has_target: bool = wire("bool", doc="a foothold target was set", default=False)
    target_x: float = wire("f32", unit="m", doc="target foothold, world x", default=0.0)
    target_z: float = wire("f32", unit="m", doc="target foothold, world z", default=0.0)
    foot_x: float = wire("f32", unit="m", doc="achieved foot placement, world x", default=0.0)
    foot_z: float = wire("f32", unit="m", doc="achieved foot placement, world z", default=0.0)
    error_x: float = wire("f32", unit="m", doc="foot_x - target_x (0 without target)", default=0.0)
    vx_lo: float = wire("f32", unit="m/s", doc="previous liftoff velocity, x", default=0.0)
    vz_lo: float = wire("f32", unit="m/s", doc="previous liftoff velocity, z", default=0.0)
    td_angle_cmd: float = wire("f32", unit="rad", doc="commanded touchdown pitch", default=0.0)
    td_angle: float = wire("f32", unit="rad", doc="achieved touchdown pitch", default=0.0)
    shove_correction: float = wire(
        "f32", unit="rad", doc="SHOVE pitch correction at liftoff (0 if off)", default=0.0
    )
    # The stance before this flight (as vx_lo, vz_lo): what it was asked and how it went.
    vx_cmd: float = wire(
        "f32", unit="m/s", doc="takeoff velocity commanded of that stance, x", default=0.0
    )
    vz_cmd: float = wire(
        "f32", unit="m/s", doc="takeoff velocity commanded of that stance, z", default=0.0
    )
    stance_time: float = wire(
        "f32", unit="s", doc="touchdown to liftoff of that stance (0: none yet)", default=0.0
    )
    slip: float = wire(
        "f32",
        unit="m",
        doc="toe travel along the ground in that stance (simulator truth; 0: not measured)",
        default=0.0,
    )
    params_version: int = wire(
        "u32",
        doc="the robot side's parameter version (ParamChanged.version) in force at this "
        "touchdown: which gains the hop ran with (0: as started)",
        default=0,
    )


@message(type_id=3, topic="truth")
@dataclass(frozen=True, kw_only=True, slots=True)
class Truth:
    """Ground truth from the simulator or emulator (never from the real robot)."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="simulation time", default=0.0)
    x: float = wire("f32", unit="m", doc="CG, world x", default=0.0)
    z: float = wire("f32", unit="m", doc="CG, world z", default=0.0)
    pitch: float = wire("f32", unit="rad", doc="pitch about world +y", default=0.0)
    pitch_rate: float = wire("f32", unit="rad/s", doc="pitch rate", default=0.0)
    vx: float = wire("f32", unit="m/s", doc="CG velocity, world x", default=0.0)
    vz: float = wire("f32", unit="m/s", doc="CG velocity, world z", default=0.0)
    leg_length: float = wire("f32", unit="m", doc="CG-to-foot distance", default=0.0)
    tail_angle: float = wire("f32", unit="rad", doc="tail angle relative to body", default=0.0)
    foot_x: float = wire("f32", unit="m", doc="foot, world x", default=0.0)
    foot_z: float = wire("f32", unit="m", doc="foot, world z", default=0.0)
    in_stance: bool = wire("bool", doc="foot touching the terrain", default=False)
    fallen: bool = wire("bool", doc="chassis touched the terrain", default=False)


IGNORED_TYPES_SHOWN = 4
"""How many ignored frame types ``LinkStats.ignored_types`` lists (the most frequent)."""


@item
@dataclass(frozen=True, kw_only=True, slots=True)
class FrameTypeCount:
    """Frames of one XBee API type, counted (an item of ``LinkStats.ignored_types``)."""

    api_id: int = wire("u8", doc="XBee API frame type, e.g. 0x88 AT Command Response", default=0)
    count: int = wire("u32", doc="frames of that type since the adapter started", default=0)


@message(type_id=4, topic="link")
@dataclass(frozen=True, kw_only=True, slots=True)
class LinkStats:
    """Radio link health, from the robot-side process (``hopper xbee``), 2 Hz. Travels Zenoh
    only, never the radio: 54 bytes encoded, up to 329 with every ignored type and the longest
    ``serial_error``."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="adapter's Unix time", default=0.0)
    connected: bool = wire("bool", doc="the serial port is open", default=False)
    alive: bool = wire("bool", doc="telemetry arrived within 0.5 s", default=False)
    frames_per_s: float = wire(
        "f32", unit="1/s", doc="radio frames received per second", default=0.0
    )
    bytes_per_s: float = wire("f32", unit="B/s", doc="bytes received per second", default=0.0)
    tx_bytes_per_s: float = wire(
        "f32", unit="B/s", doc="bytes written to the serial port per second", default=0.0
    )
    checksum_errors: int = wire("u32", doc="frames dropped for bad checksums (total)", default=0)
    lost_frames: int = wire("u32", doc="telemetry frames missing from seq gaps (total)", default=0)
    rssi_dbm: float = wire("f32", unit="dBm", doc="last RSSI (0: not reported)", default=0.0)
    rtt_ms: float = wire("f32", unit="ms", doc="setpoints round trip, last", default=0.0)
    reopens: int = wire("u32", doc="times the serial port was reopened", default=0)
    ignored_frames: int = wire(
        "u32",
        doc="well-formed radio frames carrying no robot data (0x88 AT responses, 0x83 I/O "
        "samples, 0x8A modem status, unknown types), total",
        default=0,
    )
    ignored_types: tuple[FrameTypeCount, ...] = wire(
        "list",
        item=FrameTypeCount,
        doc=f"the ignored frames by type, the {IGNORED_TYPES_SHOWN} most frequent, most first",
    )
    serial_error: str = wire(
        "str",
        doc="why the serial port is not open, e.g. 'serial port /dev/ttyUSB0 not found' "
        "('' while it is open)",
        default="",
    )


def _lease_token() -> Any:
    """The lease field every command carries (velocity, footholds, mode)."""
    return wire(
        "u32",
        doc="the sender's pilot lease token (Ack.lease of its grant); without the current one "
        "the robot drops the command and counts it (E-stop needs none)",
        default=0,
    )


def _auth_seq() -> Any:
    """The replay counter of a signed command (robot_link.lease_auth)."""
    return wire(
        "u32",
        doc="the holder's counter for this kind of command under its grant: it must increase, "
        "so a command seen once is never accepted again (0: unsigned)",
        default=0,
    )


def _auth() -> Any:
    """The signature of a signed command (robot_link.lease_auth)."""
    return wire(
        "str",
        doc="HMAC-SHA256 of the command with auth '' under the grant's secret key, its first "
        "16 bytes as 32 hex digits ('' unsigned: an E-stop needs none)",
        default="",
    )


def _sender_name() -> Any:
    """The sender field every command carries, so a dropped command can be named."""
    return wire(
        "str",
        doc="who sent it, for people (e.g. 'pub@host pid 1234'); named in LeaseState when "
        "the command is dropped",
        default="",
    )


@message(type_id=10, topic="cmd/velocity")
@dataclass(frozen=True, kw_only=True, slots=True)
class VelocityCommand:
    """Commanded liftoff velocity, station -> robot; stale after 0.3 s (docs/architecture.md,
    "Safety rules")."""

    seq: int = wire(
        "u32", doc="sender's counter; older seq than the last seen is dropped", default=0
    )
    t_sent: float = wire("f64", unit="s", doc="sender's Unix time", default=0.0)
    vx: float = wire("f32", unit="m/s", doc="liftoff velocity, world x (forward)", default=0.0)
    vy: float = wire("f32", unit="m/s", doc="liftoff velocity, world y (3D robots)", default=0.0)
    vz: float = wire("f32", unit="m/s", doc="takeoff vertical velocity", default=3.0)
    yaw_rate: float = wire("f32", unit="rad/s", doc="yaw rate (3D robots)", default=0.0)
    lease: int = _lease_token()
    sender: str = _sender_name()
    auth_seq: int = _auth_seq()
    auth: str = _auth()


@item
@dataclass(frozen=True, kw_only=True, slots=True)
class Foothold:
    """One target of a FootholdPlan."""

    x: float = wire("f32", unit="m", doc="world x", default=0.0)
    y: float = wire("f32", unit="m", doc="world y", default=0.0)
    z: float = wire("f32", unit="m", doc="world z (terrain top)", default=0.0)
    yaw: float = wire("f32", unit="rad", doc="heading on arrival", default=0.0)
    vz: float = wire("f32", unit="m/s", doc="takeoff vertical velocity toward it", default=3.0)


@message(type_id=11, topic="cmd/footholds")
@dataclass(frozen=True, kw_only=True, slots=True)
class FootholdPlan:
    """The whole foothold queue, station -> robot; replaces the previous plan."""

    seq: int = wire("u32", doc="sender's counter", default=0)
    t_sent: float = wire("f64", unit="s", doc="sender's Unix time", default=0.0)
    footholds: tuple[Foothold, ...] = wire("list", item=Foothold, doc="targets in order")
    lease: int = _lease_token()
    sender: str = _sender_name()
    auth_seq: int = _auth_seq()
    auth: str = _auth()


@message(type_id=12, topic="cmd/mode")
@dataclass(frozen=True, kw_only=True, slots=True)
class ModeCommand:
    """Mode change request, station -> robot; answered by an Ack."""

    seq: int = wire("u32", doc="sender's counter, echoed in the Ack", default=0)
    t_sent: float = wire("f64", unit="s", doc="sender's Unix time", default=0.0)
    mode: ModeRequest = wire("enum", enum_type=ModeRequest, doc="requested mode")
    lease: int = _lease_token()
    sender: str = _sender_name()
    estop_epoch: int = wire(
        "u32",
        doc="clear_estop: the E-stop latch it clears (RobotState.estop_epoch); a clear naming "
        "another epoch is refused, so a late or retried clear never undoes a newer E-stop",
        default=0,
    )
    auth_seq: int = _auth_seq()
    auth: str = _auth()


@message(type_id=13, topic="ack")
@dataclass(frozen=True, kw_only=True, slots=True)
class Ack:
    """Robot -> station answer to a ModeCommand or a LeaseRequest (one Ack each)."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="robot clock", default=0.0)
    command_seq: int = wire("u32", doc="seq of the request answered", default=0)
    accepted: bool = wire("bool", doc="the request was carried out", default=False)
    mode: Mode = wire("enum", enum_type=Mode, doc="mode after the request", default=Mode.IDLE)
    reason: str = wire("str", doc="why, when not accepted or when it matters", default="")
    answers: Answered = wire(
        "enum", enum_type=Answered, doc="what was answered", default=Answered.MODE
    )
    client: str = wire(
        "str",
        doc="whom: the LeaseRequest's client id, or the ModeCommand's sender (with "
        "command_seq it names the request: every client counts its own seq)",
        default="",
    )
    lease: int = wire(
        "u32",
        doc="an accepted acquire, take or heartbeat: the lease token the client's commands "
        "must carry (0 otherwise)",
        default=0,
    )


@message(type_id=14, topic="cmd/lease")
@dataclass(frozen=True, kw_only=True, slots=True)
class LeaseRequest:
    """A client asks for, takes over, keeps or gives up the robot's pilot lease: the payload
    of a query on ``cmd/lease``, answered by a LeaseGrant in the reply (to the querier only).
    Heartbeat and release are signed with the grant's key (docs/safety.md, invariant 2)."""

    seq: int = wire("u32", doc="sender's counter, echoed in the Ack", default=0)
    t_sent: float = wire("f64", unit="s", doc="sender's Unix time", default=0.0)
    action: LeaseAction = wire("enum", enum_type=LeaseAction, doc="what is asked")
    client: str = wire(
        "str",
        doc="the client's unique id (one per process or browser, e.g. 'pub@host pid 1234 "
        "#1f2e'); the lease belongs to it",
        default="",
    )
    name: str = wire(
        "str",
        doc="the client's name for people, e.g. 'station@host:8080 browser 3', 'pub@host pid 1234'",
        default="",
    )
    lease: int = wire(
        "u32",
        doc="heartbeat and release: the token of the grant they keep or give up (0 otherwise)",
        default=0,
    )
    auth_seq: int = _auth_seq()
    auth: str = _auth()


@message(type_id=16, topic="cmd/lease/reply")
@dataclass(frozen=True, kw_only=True, slots=True)
class LeaseGrant:
    """The robot side's answer to one LeaseRequest, in the reply to its query (never
    published: the key reaches only the client that asked)."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="robot clock", default=0.0)
    command_seq: int = wire("u32", doc="seq of the LeaseRequest answered", default=0)
    accepted: bool = wire("bool", doc="the request was carried out", default=False)
    reason: str = wire("str", doc="why, when refused or when it matters", default="")
    client: str = wire("str", doc="the LeaseRequest's client id", default="")
    lease: int = wire(
        "u32",
        doc="the grant's token, which the holder's commands carry (0 when refused)",
        default=0,
    )
    key: str = wire(
        "str",
        doc="an accepted acquire or take: the grant's secret key, 32 hex digits, with which "
        "the holder signs its commands ('' otherwise)",
        default="",
    )


@message(type_id=15, topic="lease")
@dataclass(frozen=True, kw_only=True, slots=True)
class LeaseState:
    """Who pilots the robot, robot side -> everyone: on every change and at 2 Hz."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="robot clock", default=0.0)
    t_unix: float = wire("f64", unit="s", doc="the robot side's Unix time", default=0.0)
    holder: str = wire("str", doc="the holder's client id ('' when free)", default="")
    holder_name: str = wire("str", doc="the holder's name ('' when free)", default="")
    since: float = wire(
        "f64", unit="s", doc="robot clock when the holder got the lease (or it freed)", default=0.0
    )
    since_unix: float = wire("f64", unit="s", doc="the same instant, Unix time", default=0.0)
    change: LeaseChange = wire(
        "enum",
        enum_type=LeaseChange,
        doc="how the lease last changed hands",
        default=LeaseChange.NONE,
    )
    previous_name: str = wire(
        "str", doc="the holder before the last change ('' if none)", default=""
    )
    rejected: int = wire(
        "u32",
        doc="commands dropped for not carrying the current lease token, since start",
        default=0,
    )
    last_rejected: str = wire(
        "str", doc="the sender of the last dropped command ('' if none)", default=""
    )


class ParamStatus(enum.IntEnum):
    """What became of a ParamSet (ParamAnswer.status)."""

    PENDING = 1
    """Accepted; ``value`` takes effect at the parameter's safe point (a ParamChanged says
    when)."""
    APPLIED = 2
    """Accepted and in force now (the robot was not hopping)."""
    UNCHANGED = 3
    """The value asked is the one in force: nothing changes."""
    REFUSED = 4
    """Not carried out: ``reason`` says why (not the lease holder, unknown name, not a
    number of its kind, not settable while running)."""


@message(type_id=17, topic="params/set")
@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSet:
    """Set one parameter, station -> robot: the payload of a query on ``params/set``,
    answered by a ParamAnswer in the reply. Only the lease holder's (signed) sets are
    carried out (docs/safety.md, invariant 2)."""

    seq: int = wire("u32", doc="sender's counter, echoed in the ParamAnswer", default=0)
    t_sent: float = wire("f64", unit="s", doc="sender's Unix time", default=0.0)
    name: str = wire("str", doc="the parameter, e.g. 'shove.k_x' (hopper param list)", default="")
    value: float = wire(
        "f64", doc="the value asked, in the parameter's unit (a switch: 0 or 1)", default=0.0
    )
    lease: int = _lease_token()
    sender: str = _sender_name()
    auth_seq: int = _auth_seq()
    auth: str = _auth()


@message(type_id=18, topic="params/set/reply")
@dataclass(frozen=True, kw_only=True, slots=True)
class ParamAnswer:
    """The robot side's answer to one ParamSet, in the reply to its query."""

    seq: int = wire("u32", doc="message counter", default=0)
    t: float = wire("f64", unit="s", doc="robot clock", default=0.0)
    command_seq: int = wire("u32", doc="seq of the ParamSet answered", default=0)
    name: str = wire("str", doc="the parameter", default="")
    status: ParamStatus = wire(
        "enum", enum_type=ParamStatus, doc="what became of the set", default=ParamStatus.REFUSED
    )
    requested: float = wire("f64", doc="the value asked", default=0.0)
    value: float = wire(
        "f64",
        doc="the value in force once the answer's status holds: the one asked, clamped to "
        "the range, or (refused, unchanged) the one in force now",
        default=0.0,
    )
    clamped: bool = wire("bool", doc="the value asked was outside the range", default=False)
    reason: str = wire("str", doc="why, when refused, clamped or pending", default="")


@message(type_id=19, topic="params/event")
@dataclass(frozen=True, kw_only=True, slots=True)
class ParamChanged:
    """A parameter took a new value, robot side -> everyone (and the flight log): published
    when the change takes effect, at its safe point."""

    seq: int = wire("u32", doc="message counter, +1 per message; gaps are losses", default=0)
    t: float = wire("f64", unit="s", doc="robot clock when it took effect", default=0.0)
    name: str = wire("str", doc="the parameter", default="")
    old: float = wire("f64", doc="the value before", default=0.0)
    new: float = wire("f64", doc="the value now in force", default=0.0)
    by: str = wire("str", doc="who set it (the ParamSet's sender)", default="")
    version: int = wire(
        "u32", doc="the robot side's parameter version: +1 per change since start", default=0
    )


@message(type_id=20, topic="params/answered")
@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSetAnswered:
    """One ParamSet and the robot side's answer to it, robot side -> everyone (and the flight
    log): published as each set is answered, whoever sent it (refused ones too). The set's
    lease token and signature are not repeated: only who asked, what, and the answer."""

    seq: int = wire(
        "u32",
        doc="message counter: the answer's own (ParamAnswer.seq), +1 per answered set; gaps "
        "are losses",
        default=0,
    )
    t: float = wire("f64", unit="s", doc="robot clock when the set was answered", default=0.0)
    sender: str = wire("str", doc="the ParamSet's sender (a name, as it gave it)", default="")
    sent_unix: float = wire(
        "f64", unit="s", doc="the ParamSet's t_sent: the sender's Unix time", default=0.0
    )
    command_seq: int = wire("u32", doc="the ParamSet's seq (sender's counter)", default=0)
    name: str = wire("str", doc="the parameter asked", default="")
    requested: float = wire("f64", doc="the value asked", default=0.0)
    status: ParamStatus = wire(
        "enum", enum_type=ParamStatus, doc="the answer: what became of the set",
        default=ParamStatus.REFUSED,
    )  # fmt: skip
    value: float = wire(
        "f64",
        doc="the answer's value: in force once its status holds (the value asked, clamped, or "
        "for refused and unchanged the one in force)",
        default=0.0,
    )
    clamped: bool = wire("bool", doc="the value asked was outside the range", default=False)
    reason: str = wire("str", doc="the answer's reason (refused, clamped, pending)", default="")
