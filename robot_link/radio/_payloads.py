"""Radio payloads between the ground adapter (``hopper xbee``) and the robot's firmware.

Tables as data: each message is a list of fixed-point fields (struct code, scale, unit), so
the codec, the range checks and ``docs/protocol.md`` come from one declaration. A payload is
``[version u8 = 1, type u8, fields little-endian]``; it rides in one XBee frame or one COBS
packet. Sizes are chosen for the line: at 57600 baud a serial line carries 5760 bytes/s, so
100 Hz telemetry must stay well under ~50 bytes per framed message (31 bytes here).

The robot streams TELEMETRY (its estimator's state) and a STANCE_EVENT at each touchdown and
liftoff; the ground sends SETPOINTS (touchdown attitude, push-off, SHOVE correction, mode) at
50 Hz and MODE commands, which the robot acknowledges with MODE_ACK (the ground retries).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "MODE",
    "MODE_ACK",
    "RADIO_MESSAGES",
    "RADIO_VERSION",
    "SETPOINTS",
    "STANCE_EVENT",
    "TELEMETRY",
    "RadioError",
    "RadioField",
    "RadioMessage",
    "decode_radio",
    "encode_radio",
    "protocol_markdown",
]

RADIO_VERSION = 2
"""First byte of every payload (2: MODE_ACK says the newest MODE seq applied)."""

_RANGES = {
    "B": (0, 255),
    "H": (0, 65535),
    "h": (-32768, 32767),
    "I": (0, 2**32 - 1),
}


class RadioError(ValueError):
    """A payload could not be built or read; the message says which field and why."""


@dataclass(frozen=True)
class RadioField:
    """One fixed-point field: ``value = raw * scale`` in ``unit``."""

    name: str
    code: str
    """struct code: B (u8), H (u16), h (i16), I (u32)."""
    scale: float
    """Physical units per least significant bit."""
    unit: str
    doc: str


@dataclass(frozen=True)
class RadioMessage:
    """A radio payload type."""

    name: str
    type_id: int
    direction: str
    """"robot -> ground" or "ground -> robot"."""
    doc: str
    fields: tuple[RadioField, ...]

    @property
    def layout(self) -> struct.Struct:
        return struct.Struct("<BB" + "".join(f.code for f in self.fields))

    @property
    def size(self) -> int:
        """Payload bytes, header included."""
        return self.layout.size


def _f(name: str, code: str, scale: float, unit: str, doc: str) -> RadioField:
    return RadioField(name, code, scale, unit, doc)


TELEMETRY = RadioMessage(
    "telemetry",
    0x01,
    "robot -> ground",
    "the firmware's estimator state, 100 Hz",
    (
        _f("seq", "H", 1, "", "message counter (wraps); gaps are losses"),
        _f("t", "I", 1e-3, "s", "robot clock since boot (ms resolution)"),
        _f("mode", "B", 1, "", "robot_link.Mode value"),
        _f("phase", "B", 1, "", "robot_link.Phase value"),
        _f("flags", "B", 1, "", "bit 0 e-stop latched, bit 1 setpoints fresh, bit 2 watchdog hold"),
        _f("x", "h", 1e-3, "m", "dead-reckoned CG x"),
        _f("z", "h", 1e-3, "m", "dead-reckoned CG z"),
        _f("pitch", "h", 1e-4, "rad", "pitch estimate about +y"),
        _f("pitch_rate", "h", 1e-3, "rad/s", "gyro pitch rate"),
        _f("vx", "h", 1e-3, "m/s", "CG velocity estimate, x"),
        _f("vz", "h", 1e-3, "m/s", "CG velocity estimate, z"),
        _f("leg_length", "H", 1e-5, "m", "CG-to-foot distance from the leg encoder"),
        _f("tail_angle", "h", 1e-3, "rad", "tail encoder, wrapped to +-pi"),
        _f("hops", "H", 1, "", "touchdowns since boot (wraps)"),
        _f("setpoint_seq", "H", 1, "", "seq of the last setpoints applied (round trip)"),
    ),
)

STANCE_EVENT = RadioMessage(
    "stance_event",
    0x02,
    "robot -> ground",
    "sent at each touchdown (kind 1) and liftoff (kind 2)",
    (
        _f("seq", "H", 1, "", "message counter"),
        _f("kind", "B", 1, "", "1 touchdown, 2 liftoff"),
        _f("hop", "H", 1, "", "touchdown index"),
        _f("t", "I", 1e-3, "s", "robot clock at the event"),
        _f("foot_x", "h", 1e-3, "m", "dead-reckoned foot position at touchdown, x"),
        _f("foot_z", "h", 1e-3, "m", "dead-reckoned foot position at touchdown, z"),
        _f("vx_lo", "h", 1e-3, "m/s", "liftoff velocity estimate, x (liftoff only)"),
        _f("vz_lo", "h", 1e-3, "m/s", "liftoff velocity estimate, z (liftoff only)"),
        _f("pitch_td", "h", 1e-4, "rad", "pitch estimate at the touchdown of this stance"),
        _f("td_pitch_cmd", "h", 1e-4, "rad", "touchdown pitch command in force at touchdown"),
    ),
)

MODE_ACK = RadioMessage(
    "mode_ack",
    0x03,
    "robot -> ground",
    "answer to a MODE command",
    (
        _f("seq", "H", 1, "", "seq of the MODE command answered"),
        _f("accepted", "B", 1, "", "1 carried out"),
        _f("mode", "B", 1, "", "robot_link.Mode after the request"),
        _f(
            "applied_seq",
            "H",
            1,
            "",
            "the newest MODE seq the robot applied: a request not newer than it is not applied "
            "again (a duplicate is answered again, an older one refused), e-stop excepted",
        ),
    ),
)

SETPOINTS = RadioMessage(
    "setpoints",
    0x10,
    "ground -> robot",
    "the brain's commands, 50 Hz; without any for 1 s the robot hops in place, then stops",
    (
        _f("seq", "H", 1, "", "message counter"),
        _f("mode", "B", 1, "", "robot_link.Mode to be in: STAND or HOP"),
        _f("td_pitch", "h", 1e-4, "rad", "touchdown pitch to hold in flight"),
        _f("push", "h", 1e-2, "rad", "push-off motor angle above the touchdown angle"),
        _f("correction", "h", 1e-5, "rad", "SHOVE pitch correction to add once"),
        _f("correction_seq", "B", 1, "", "changes when a new correction is to be added"),
    ),
)

MODE = RadioMessage(
    "mode",
    0x11,
    "ground -> robot",
    "a mode request (e-stop, clear, stand, hop); acknowledged, retried (5 tries, 0.1 s apart) "
    "until it is; applied in seq order (an e-stop always)",
    (
        _f("seq", "H", 1, "", "request counter, echoed in MODE_ACK"),
        _f("request", "B", 1, "", "robot_link.ModeRequest value"),
    ),
)

RADIO_MESSAGES: dict[int, RadioMessage] = {
    m.type_id: m for m in (TELEMETRY, STANCE_EVENT, MODE_ACK, SETPOINTS, MODE)
}
"""Every radio payload by type id."""


def encode_radio(
    msg: RadioMessage, values: Mapping[str, float], *, saturate: bool = False
) -> bytes:
    """Build a payload. Raises RadioError on a missing or unknown field, NaN/inf, or a value
    out of its field's range (``saturate=True`` clamps instead, for telemetry)."""
    unknown = set(values) - {f.name for f in msg.fields}
    if unknown:
        raise RadioError(f"{msg.name}: unknown field(s) {sorted(unknown)}")
    raw = []
    for f in msg.fields:
        if f.name not in values:
            raise RadioError(f"{msg.name}.{f.name}: missing")
        v = values[f.name]
        if isinstance(v, bool):
            v = int(v)
        if not isinstance(v, int | float) or not math.isfinite(v):
            raise RadioError(f"{msg.name}.{f.name}: must be a finite number, got {v!r}")
        q = round(v / f.scale)
        lo, hi = _RANGES[f.code]
        if not lo <= q <= hi:
            if not saturate:
                raise RadioError(
                    f"{msg.name}.{f.name}: {v!r} {f.unit} is outside "
                    f"{lo * f.scale:g}..{hi * f.scale:g}"
                )
            q = min(max(q, lo), hi)
        raw.append(q)
    return msg.layout.pack(RADIO_VERSION, msg.type_id, *raw)


def decode_radio(payload: bytes) -> tuple[RadioMessage, dict[str, float]]:
    """Read a payload; raises RadioError (only) on a bad version, type or length."""
    if len(payload) < 2:
        raise RadioError(f"payload of {len(payload)} bytes is too short")
    if payload[0] != RADIO_VERSION:
        raise RadioError(f"radio version {payload[0]} (expected {RADIO_VERSION})")
    msg = RADIO_MESSAGES.get(payload[1])
    if msg is None:
        raise RadioError(f"unknown radio message type 0x{payload[1]:02x}")
    if len(payload) != msg.size:
        raise RadioError(f"{msg.name}: {len(payload)} bytes, expected {msg.size}")
    raw = msg.layout.unpack(payload)[2:]
    out = {}
    for f, q in zip(msg.fields, raw, strict=True):
        out[f.name] = q if f.scale == 1 else q * f.scale
    return msg, out


def protocol_markdown() -> str:
    """``docs/protocol.md``: every radio payload, generated from the tables above."""
    lines = [
        "# Radio protocol (generated)",
        "",
        "Generated by `python -m robot_link.radio.protocol_doc` from",
        "`robot_link/radio/_payloads.py`; a test checks it is current. Payload =",
        "`[version u8 = 2, type u8, fields]`, little-endian, fixed point: value = raw x scale.",
        "Carried in XBee API frames (the legacy 802.15.4 0x01 out and 0x81 in, or 0x80 in when",
        "the robot's radio uses 64-bit addressing, MY = 0xFFFE; or 0x10/0x90) or, with radios",
        "in transparent mode, in COBS packets with a CRC-16.",
        "",
    ]
    for m in RADIO_MESSAGES.values():
        lines += [
            f"## `{m.name}` (type 0x{m.type_id:02x}, {m.direction}, {m.size} bytes)",
            "",
            m.doc[0].upper() + m.doc[1:] + ".",
            "",
            "| field | type | scale | unit | meaning |",
            "|---|---|---|---|---|",
        ]
        for f in m.fields:
            kind = {"B": "u8", "H": "u16", "h": "i16", "I": "u32"}[f.code]
            lines.append(f"| `{f.name}` | {kind} | {f.scale:g} | {f.unit or '-'} | {f.doc} |")
        lines.append("")
    return "\n".join(lines)
