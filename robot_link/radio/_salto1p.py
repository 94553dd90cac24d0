"""The ``salto1p`` profile: radio payloads for robots running the original lab firmware.

Facts (docs/robot.md, "Radio"): the ground computer sends legacy
802.15.4 0x01 frames (16-bit destination) whose payload is::

    status u8 | command u8 | little-endian packed data

Commands implemented here (the table ``SALTO1P_COMMANDS``):

- ``velocity`` 0xA6, onboard mode, sent at 50 Hz: 4 x int16 ``vx, vy, vz, yaw_rate``.
  vx, vy, vz in counts of 1/2000 m/s (0.5 m/s -> 1000 -> ``e8 03``; range +-16.38 m/s).
  ``yaw_rate``: the facts name this field only "yaw"; this module takes it as a yaw *rate* in
  counts of 1/2000 rad/s (range +-16.38 rad/s), the same scale as the velocities. That unit is
  this project's assumption, not a documented firmware fact: check it against your firmware
  before commanding nonzero yaw (0 is 0 in any unit).
- ``start`` 0x9A and ``stop`` 0xA0, no data. The firmware never acknowledges them, so a sender
  repeats stop ``SALTO1P_STOP_REPEATS`` times.

Frames: x forward, y left, z up (docs/architecture.md); velocities in m/s, yaw rate in rad/s
about +z.
Values are rounded to the nearest count; NaN, infinities and values outside int16 raise
``ValueError`` naming the field. Pure code, no I/O.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

SALTO1P_VELOCITY_RATE_HZ = 50.0
"""Rate at which the lab's ground computer streamed 0xA6 velocity commands (Hz)."""
SALTO1P_STOP_REPEATS = 3
"""Times a stop (0xA0, never acknowledged) is sent."""

_INT16_MIN, _INT16_MAX = -32768, 32767


@dataclass(frozen=True, kw_only=True, slots=True)
class Salto1pField:
    """One int16 field of a command: SI value = counts / ``counts_per_unit``."""

    name: str
    counts_per_unit: float
    unit: str
    doc: str


@dataclass(frozen=True, kw_only=True, slots=True)
class Salto1pCommand:
    """One command of the original firmware: its byte and its little-endian int16 fields."""

    name: str
    code: int
    fields: tuple[Salto1pField, ...]
    doc: str

    @property
    def data_struct(self) -> str:
        return "<" + "h" * len(self.fields)

    @property
    def payload_size(self) -> int:
        """Bytes of payload: status + command + 2 per field."""
        return 2 + 2 * len(self.fields)


SALTO1P_COMMANDS: dict[str, Salto1pCommand] = {
    c.name: c
    for c in (
        Salto1pCommand(
            name="velocity",
            code=0xA6,
            fields=(
                Salto1pField(name="vx", counts_per_unit=2000.0, unit="m/s", doc="forward"),
                Salto1pField(name="vy", counts_per_unit=2000.0, unit="m/s", doc="left"),
                Salto1pField(name="vz", counts_per_unit=2000.0, unit="m/s", doc="up (takeoff)"),
                Salto1pField(
                    name="yaw_rate",
                    counts_per_unit=2000.0,
                    unit="rad/s",
                    doc="about +z; unit assumed (the facts say only 'yaw')",
                ),
            ),
            doc="set velocity (onboard mode), sent at 50 Hz",
        ),
        Salto1pCommand(name="start", code=0x9A, fields=(), doc="start hopping"),
        Salto1pCommand(
            name="stop", code=0xA0, fields=(), doc="stop (not acknowledged: send 3 times)"
        ),
    )
}
"""Command name -> layout; the protocol table encode and decode go through."""

SALTO1P_BY_CODE: dict[int, Salto1pCommand] = {c.code: c for c in SALTO1P_COMMANDS.values()}


def _check_u8(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFF:
        raise ValueError(f"{name} must be an int in 0..255, got {value!r}")
    return value


def _counts(field: Salto1pField, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{field.name} must be a number in {field.unit}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{field.name} must be finite, got {v}")
    counts = round(v * field.counts_per_unit)
    if not _INT16_MIN <= counts <= _INT16_MAX:
        lo, hi = _INT16_MIN / field.counts_per_unit, _INT16_MAX / field.counts_per_unit
        raise ValueError(
            f"{field.name} = {v} {field.unit} is outside the int16 range"
            f" [{lo:.4f}, {hi:.4f}] {field.unit}"
        )
    return counts


def encode_salto1p(name: str, *, status: int = 0, **values: float) -> bytes:
    """Payload of command ``name`` from SI values (every field of the command required)."""
    cmd = SALTO1P_COMMANDS.get(name)
    if cmd is None:
        raise ValueError(f"unknown salto1p command {name!r}")
    _check_u8("status", status)
    names = [f.name for f in cmd.fields]
    if sorted(values) != sorted(names):
        raise ValueError(f"{name} takes fields {names}, got {sorted(values)}")
    counts = [_counts(f, values[f.name]) for f in cmd.fields]
    return bytes((status, cmd.code)) + struct.pack(cmd.data_struct, *counts)


def velocity_payload(vx: float, vy: float, vz: float, yaw_rate: float, *, status: int = 0) -> bytes:
    """0xA6 set velocity: vx, vy, vz in m/s (1/2000 m/s counts), yaw_rate in rad/s (1/2000
    rad/s counts, assumed unit). 10 bytes."""
    return encode_salto1p("velocity", status=status, vx=vx, vy=vy, vz=vz, yaw_rate=yaw_rate)


def start_payload(*, status: int = 0) -> bytes:
    """0x9A start: ``bytes([status, 0x9A])``."""
    return encode_salto1p("start", status=status)


def stop_payload(*, status: int = 0) -> bytes:
    """0xA0 stop: ``bytes([status, 0xA0])``; send it ``SALTO1P_STOP_REPEATS`` times."""
    return encode_salto1p("stop", status=status)


def decode_salto1p_payload(payload: bytes) -> tuple[str, dict[str, float | int]]:
    """(command name, fields) of a payload, for tests and logs. Fields hold ``status`` (int)
    and each data field in SI units (float). Raises ``ValueError`` on a short payload, an
    unknown command byte or a data length that does not match the command."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ValueError(f"expected bytes, got {type(payload).__name__}")
    payload = bytes(payload)
    if len(payload) < 2:
        raise ValueError(f"salto1p payload is {len(payload)} bytes, need >= 2 (status, command)")
    status, code = payload[0], payload[1]
    cmd = SALTO1P_BY_CODE.get(code)
    if cmd is None:
        raise ValueError(f"unknown salto1p command byte 0x{code:02X}")
    if len(payload) != cmd.payload_size:
        raise ValueError(
            f"salto1p {cmd.name} payload is {len(payload)} bytes, expected {cmd.payload_size}"
        )
    counts = struct.unpack_from(cmd.data_struct, payload, 2)
    fields: dict[str, float | int] = {"status": status}
    for f, c in zip(cmd.fields, counts, strict=True):
        fields[f.name] = c / f.counts_per_unit
    return cmd.name, fields
