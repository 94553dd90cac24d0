"""XBee API frames: API mode 1 (plain) and API mode 2 (escaped), pure code, no I/O.

Wire format (Digi XBee API; docs/robot.md, "Radio")::

    0x7E | length (u16 big-endian) | frame data (API id u8, fields, payload) | checksum u8

``length`` counts the frame data only; ``checksum = 0xFF - (sum(frame data) & 0xFF)``, so the
frame data plus the checksum sum to 0xFF (mod 256). Multi-byte fields are big-endian.

API mode 2 escapes every byte after the start delimiter (length and checksum included) that is
0x7E, 0x7D, 0x11 or 0x13 as 0x7D followed by the byte XOR 0x20; length and checksum are computed
on the unescaped bytes. In mode 2 a raw 0x7E therefore only ever starts a frame; in mode 1 it may
also appear inside a frame, so a mode-1 receiver can only resynchronise by trying the next 0x7E.

The frame types are data (``FRAME_TYPES``: API id -> class, header layout). Units: addresses and
ids are plain integers; ``Rx16Packet.rssi`` and ``Rx64Packet.rssi`` are the module's raw byte,
the received power in -dBm (``rssi_dbm`` gives dBm, e.g. rssi 0x28 -> -40 dBm).

Receive frames of the legacy 802.15.4 firmware: a module sends 0x81 (``Rx16Packet``) when the
sender has a 16-bit address (its MY is not 0xFFFE) and 0x80 (``Rx64Packet``) when the sender
uses 64-bit addressing (MY = 0xFFFE), so a receiver must take both. Frame types not in the
table (0x88 AT Command Response, 0x83 I/O sample, ...) are counted by ``XBeeStreamDecoder`` in
``ignored``, by type.

Errors: constructing a frame with an out-of-range field raises ``ValueError``; ``encode_frame``
raises ``FrameError`` on a payload over the limit; ``decode_frame`` raises only ``FrameError``;
``XBeeStreamDecoder.feed`` never raises on any bytes and counts what it dropped.
"""

from __future__ import annotations

import collections
import struct
from dataclasses import dataclass, fields
from typing import ClassVar

START = 0x7E
"""Start delimiter."""
ESCAPE = 0x7D
"""Escape byte (mode 2): the next byte is the original XOR 0x20."""
XON = 0x11
XOFF = 0x13
ESCAPE_XOR = 0x20
ESCAPED_BYTES = frozenset((START, ESCAPE, XON, XOFF))
"""Bytes that API mode 2 escapes."""

DEFAULT_MAX_PAYLOAD = 100
"""Bytes of RF payload per frame: XBee Series 1 (802.15.4) and XBee 3 in legacy 802.15.4 mode.
XBee 3 802.15.4 takes 116 and DigiMesh 2.4 73 (facts file): pass ``max_payload`` for those."""

BROADCAST64 = 0x000000000000FFFF
"""64-bit broadcast address."""
UNKNOWN16 = 0xFFFE
"""16-bit address 'unknown / use the 64-bit one' (default for 0x10 frames)."""
BROADCAST16 = 0xFFFF
"""16-bit broadcast address (802.15.4)."""

_MAX_FRAME_DATA = 0xFFFF


class FrameError(ValueError):
    """Bytes that are not a valid XBee API frame (the only error ``decode_frame`` raises)."""


def _check_uint(name: str, value: object, bits: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an int, got {type(value).__name__}")
    if not 0 <= value < (1 << bits):
        raise ValueError(f"{name} must be in 0..{(1 << bits) - 1}, got {value}")


class _Frame:
    """Shared behaviour: field range checks from the layout in ``FRAME_TYPES``."""

    __slots__ = ()
    API_ID: ClassVar[int]

    def __post_init__(self) -> None:
        layout = FRAME_TYPES[self.API_ID]
        for name, bits in zip(layout.header_fields, layout.header_bits, strict=True):
            _check_uint(f"{type(self).__name__}.{name}", getattr(self, name), bits)
        if layout.has_payload:
            payload = self.payload  # type: ignore[attr-defined]
            if not isinstance(payload, bytes | bytearray | memoryview):
                raise ValueError(
                    f"{type(self).__name__}.payload must be bytes, got {type(payload).__name__}"
                )
            object.__setattr__(self, "payload", bytes(payload))


@dataclass(frozen=True, kw_only=True, slots=True)
class TransmitRequest(_Frame):
    """0x10 Transmit Request (XBee 3 / Zigbee / DigiMesh / 802.15.4 firmware 2003+).

    ``frame_id`` 0 asks for no Transmit Status; ``dest64`` 0xFFFF is broadcast; ``dest16``
    0xFFFE means unknown; ``broadcast_radius`` 0 is the maximum number of hops; ``options`` is
    the transmit options bitfield (0 = module default)."""

    API_ID: ClassVar[int] = 0x10
    frame_id: int = 1
    dest64: int
    dest16: int = UNKNOWN16
    broadcast_radius: int = 0
    options: int = 0
    payload: bytes = b""


@dataclass(frozen=True, kw_only=True, slots=True)
class TransmitStatus(_Frame):
    """0x8B Transmit Status, the module's answer to a 0x10 with ``frame_id`` != 0.

    ``delivery_status`` 0 is success (0x01 MAC ACK failure, 0x21 network ACK failure, 0x74
    payload too large, ...); ``discovery_status`` 0 is no discovery overhead."""

    API_ID: ClassVar[int] = 0x8B
    frame_id: int
    dest16: int = UNKNOWN16
    retry_count: int = 0
    delivery_status: int = 0
    discovery_status: int = 0


@dataclass(frozen=True, kw_only=True, slots=True)
class ReceivePacket(_Frame):
    """0x90 Receive Packet: RF data from ``src64``/``src16``; ``options`` bit 0 acknowledged,
    bit 1 broadcast."""

    API_ID: ClassVar[int] = 0x90
    src64: int
    src16: int = UNKNOWN16
    options: int = 0
    payload: bytes = b""


@dataclass(frozen=True, kw_only=True, slots=True)
class Tx16Request(_Frame):
    """0x01 TX Request with a 16-bit destination (legacy 802.15.4, XBee Series 1).

    ``options`` bit 0 disables the MAC ACK, bit 2 sends with the broadcast PAN id; a nonzero
    ``frame_id`` makes the module answer with a 0x89 ``Tx16Status``."""

    API_ID: ClassVar[int] = 0x01
    frame_id: int = 0
    dest16: int
    options: int = 0
    payload: bytes = b""


@dataclass(frozen=True, kw_only=True, slots=True)
class Rx16Packet(_Frame):
    """0x81 RX Packet with a 16-bit source (legacy 802.15.4).

    ``rssi`` is the raw byte: received power in -dBm (0x28 = -40 dBm). ``options`` bit 1 address
    broadcast, bit 2 PAN broadcast."""

    API_ID: ClassVar[int] = 0x81
    src16: int
    rssi: int = 0
    options: int = 0
    payload: bytes = b""

    @property
    def rssi_dbm(self) -> int:
        """Received power in dBm (negative)."""
        return -self.rssi


@dataclass(frozen=True, kw_only=True, slots=True)
class Rx64Packet(_Frame):
    """0x80 RX Packet with a 64-bit source (legacy 802.15.4): what a module sends instead of
    0x81 when the sender uses 64-bit addressing (its MY = 0xFFFE).

    Wire: API id 0x80, ``src64`` (8 bytes, big-endian), ``rssi``, ``options``, RF data.
    ``rssi`` is the raw byte: received power in -dBm (0x28 = -40 dBm). ``options`` bit 1
    address broadcast, bit 2 PAN broadcast."""

    API_ID: ClassVar[int] = 0x80
    src64: int
    rssi: int = 0
    options: int = 0
    payload: bytes = b""

    @property
    def rssi_dbm(self) -> int:
        """Received power in dBm (negative)."""
        return -self.rssi


@dataclass(frozen=True, kw_only=True, slots=True)
class Tx16Status(_Frame):
    """0x89 TX Status (legacy 802.15.4), the answer to a 0x01 with ``frame_id`` != 0.

    ``status`` 0 success, 1 no ACK received, 2 CCA failure, 3 purged."""

    API_ID: ClassVar[int] = 0x89
    frame_id: int
    status: int = 0


@dataclass(frozen=True, kw_only=True, slots=True)
class ModemStatus(_Frame):
    """0x8A Modem Status, sent unprompted by the module (0 hardware reset, 1 watchdog reset,
    2 associated, 3 disassociated, 6 coordinator started)."""

    API_ID: ClassVar[int] = 0x8A
    status: int


Frame = (
    TransmitRequest
    | TransmitStatus
    | ReceivePacket
    | Tx16Request
    | Rx16Packet
    | Rx64Packet
    | Tx16Status
    | ModemStatus
)


@dataclass(frozen=True, kw_only=True, slots=True)
class FrameLayout:
    """One API frame type: the fixed header after the API id, then (maybe) the payload.

    ``header_struct`` is the ``struct`` format of the header fields in wire order (big-endian)."""

    api_id: int
    cls: type
    header_fields: tuple[str, ...]
    header_struct: str
    has_payload: bool
    doc: str

    @property
    def header_bits(self) -> tuple[int, ...]:
        sizes = {"B": 8, "H": 16, "Q": 64}
        return tuple(sizes[c] for c in self.header_struct.lstrip(">"))

    @property
    def header_size(self) -> int:
        """Bytes of fixed header after the API id."""
        return struct.calcsize(self.header_struct)


def _layout(cls: type, header: tuple[tuple[str, str], ...], has_payload: bool) -> FrameLayout:
    return FrameLayout(
        api_id=cls.API_ID,
        cls=cls,
        header_fields=tuple(name for name, _ in header),
        header_struct=">" + "".join(fmt for _, fmt in header),
        has_payload=has_payload,
        doc=(cls.__doc__ or "").split("\n")[0],
    )


FRAME_TYPES: dict[int, FrameLayout] = {
    layout.api_id: layout
    for layout in (
        _layout(
            TransmitRequest,
            (
                ("frame_id", "B"),
                ("dest64", "Q"),
                ("dest16", "H"),
                ("broadcast_radius", "B"),
                ("options", "B"),
            ),
            True,
        ),
        _layout(
            TransmitStatus,
            (
                ("frame_id", "B"),
                ("dest16", "H"),
                ("retry_count", "B"),
                ("delivery_status", "B"),
                ("discovery_status", "B"),
            ),
            False,
        ),
        _layout(ReceivePacket, (("src64", "Q"), ("src16", "H"), ("options", "B")), True),
        _layout(Tx16Request, (("frame_id", "B"), ("dest16", "H"), ("options", "B")), True),
        _layout(Rx16Packet, (("src16", "H"), ("rssi", "B"), ("options", "B")), True),
        _layout(Rx64Packet, (("src64", "Q"), ("rssi", "B"), ("options", "B")), True),
        _layout(Tx16Status, (("frame_id", "B"), ("status", "B")), False),
        _layout(ModemStatus, (("status", "B"),), False),
    )
}
"""API id -> layout, the protocol table every encode and decode goes through."""

MAX_HEADER = max(1 + layout.header_size for layout in FRAME_TYPES.values())
"""Largest frame data before the payload (API id + header): 14 bytes, the 0x10 frame."""


def checksum(frame_data: bytes) -> int:
    """XBee checksum of the (unescaped) frame data: 0xFF minus the low byte of its sum."""
    return 0xFF - (sum(frame_data) & 0xFF)


def escape(data: bytes) -> bytes:
    """API mode 2 escaping of ``data`` (everything after the start delimiter)."""
    if not any(b in ESCAPED_BYTES for b in data):
        return bytes(data)
    out = bytearray()
    for b in data:
        if b in ESCAPED_BYTES:
            out.append(ESCAPE)
            out.append(b ^ ESCAPE_XOR)
        else:
            out.append(b)
    return bytes(out)


def unescape(data: bytes) -> bytes:
    """Undo API mode 2 escaping. Raises ``FrameError`` on a raw 0x7E or a trailing 0x7D.

    Lenient like Digi's own decoder: 0x7D followed by any byte other than 0x7E gives that byte
    XOR 0x20, even if the sender escaped a byte that needs no escaping."""
    if ESCAPE not in data:
        if START in data:
            raise FrameError(
                f"unescaped 0x7E at offset {data.index(START)} inside an escaped frame"
            )
        return bytes(data)
    out = bytearray()
    it = iter(enumerate(data))
    for i, b in it:
        if b == START:
            raise FrameError(f"unescaped 0x7E at offset {i} inside an escaped frame")
        if b == ESCAPE:
            nxt = next(it, None)
            if nxt is None:
                raise FrameError("frame ends in an escape byte 0x7D")
            if nxt[1] == START:
                raise FrameError(f"escape byte 0x7D followed by 0x7E at offset {nxt[0]}")
            out.append(nxt[1] ^ ESCAPE_XOR)
        else:
            out.append(b)
    return bytes(out)


def encode_frame_data(frame: Frame) -> bytes:
    """The frame data (API id, header, payload) of ``frame``, unescaped, without the envelope."""
    layout = FRAME_TYPES[type(frame).API_ID]
    header = struct.pack(
        layout.header_struct, *(getattr(frame, name) for name in layout.header_fields)
    )
    payload = frame.payload if layout.has_payload else b""  # type: ignore[union-attr]
    return bytes((layout.api_id,)) + header + payload


def encode_frame(
    frame: Frame, *, escaped: bool, max_payload: int | None = DEFAULT_MAX_PAYLOAD
) -> bytes:
    """The bytes to write to the serial port for ``frame``.

    ``escaped``: True for API mode 2 (AP=2), False for API mode 1 (AP=1). ``max_payload``: the
    radio's payload limit in bytes (None: only the 16-bit length field limits it); a longer
    payload raises ``FrameError``."""
    layout = FRAME_TYPES.get(getattr(type(frame), "API_ID", -1))
    if layout is None or not isinstance(frame, layout.cls):
        raise FrameError(f"not an XBee frame type: {type(frame).__name__}")
    payload = getattr(frame, "payload", b"")
    if max_payload is not None and len(payload) > max_payload:
        raise FrameError(
            f"{type(frame).__name__} payload is {len(payload)} bytes, over the {max_payload}-byte"
            " limit of the radio"
        )
    data = encode_frame_data(frame)
    if len(data) > _MAX_FRAME_DATA:
        raise FrameError(f"frame data is {len(data)} bytes, over the 65535 a length field holds")
    body = struct.pack(">H", len(data)) + data + bytes((checksum(data),))
    return bytes((START,)) + (escape(body) if escaped else body)


def decode_frame_data(data: bytes, *, max_payload: int | None = None) -> Frame:
    """Parse unescaped, checksum-verified frame data (API id first) into a frame dataclass."""
    if not data:
        raise FrameError("empty frame data (no API id)")
    api_id = data[0]
    layout = FRAME_TYPES.get(api_id)
    if layout is None:
        raise FrameError(f"unknown API frame type 0x{api_id:02X}")
    need = 1 + layout.header_size
    name = layout.cls.__name__
    if len(data) < need:
        raise FrameError(
            f"0x{api_id:02X} {name} frame data is {len(data)} bytes, shorter than its"
            f" {need}-byte header"
        )
    if not layout.has_payload and len(data) != need:
        raise FrameError(
            f"0x{api_id:02X} {name} frame data is {len(data)} bytes, expected exactly {need}"
        )
    values = struct.unpack_from(layout.header_struct, data, 1)
    kwargs: dict[str, object] = dict(zip(layout.header_fields, values, strict=True))
    if layout.has_payload:
        payload = bytes(data[need:])
        if max_payload is not None and len(payload) > max_payload:
            raise FrameError(
                f"0x{api_id:02X} {name} payload is {len(payload)} bytes, over the"
                f" {max_payload}-byte limit"
            )
        kwargs["payload"] = payload
    try:
        return layout.cls(**kwargs)
    except ValueError as exc:  # cannot happen for unpacked fields; keep the contract anyway
        raise FrameError(str(exc)) from exc


def decode_frame(raw: bytes, *, escaped: bool, max_payload: int | None = None) -> Frame:
    """Decode exactly one complete frame (start delimiter to checksum, nothing after).

    ``escaped``: True for API mode 2. ``max_payload``: reject longer payloads (None: any).
    Raises ``FrameError`` (and nothing else) with the reason: bad delimiter, bad or mismatched
    length, bad checksum, unknown API id, frame too short for its type, bad escaping."""
    if not isinstance(raw, bytes | bytearray | memoryview):
        raise FrameError(f"expected bytes, got {type(raw).__name__}")
    raw = bytes(raw)
    if not raw:
        raise FrameError("empty input")
    if raw[0] != START:
        raise FrameError(f"bad start delimiter 0x{raw[0]:02X} (expected 0x7E)")
    body = unescape(raw[1:]) if escaped else raw[1:]
    if len(body) < 3:
        raise FrameError(f"frame too short: {len(body)} bytes after the delimiter, need >= 4")
    length = (body[0] << 8) | body[1]
    if length == 0:
        raise FrameError("length field is 0 (a frame needs at least its API id)")
    if len(body) - 3 != length:
        raise FrameError(
            f"length field says {length} bytes of frame data, the frame holds {len(body) - 3}"
        )
    data = body[2:-1]
    expected = checksum(data)
    if body[-1] != expected:
        raise FrameError(f"bad checksum 0x{body[-1]:02X} (expected 0x{expected:02X})")
    return decode_frame_data(data, max_payload=max_payload)


def frame_fields(frame: Frame) -> dict[str, object]:
    """The frame's fields as a dict (for logs and tests), plus ``api_id``."""
    out: dict[str, object] = {"api_id": frame.API_ID}
    out.update({f.name: getattr(frame, f.name) for f in fields(frame)})
    return out


class XBeeStreamDecoder:
    """Incremental decoder for the bytes read from an XBee serial port.

    ``feed(data)`` returns the frames completed by ``data`` (possibly none) and keeps any
    partial frame for the next call; split points do not matter. It never raises. What it drops
    is counted in public ints:

    - ``frames``: frames returned;
    - ``checksum_errors``: complete frames whose checksum failed (bit errors);
    - ``truncated``: frames cut short by the start of the next frame (mode 2: a raw 0x7E inside
      a frame; mode 1: a bad checksum where a valid frame starts inside the bad one's span);
    - ``garbage_bytes``: bytes outside any frame (before a 0x7E, after a frame, or a 0x7E whose
      length field is 0 or longer than ``max_payload`` allows);
    - ``invalid``: frames of a known type with a good checksum that do not decode (too short
      for their type, payload over ``max_payload``); ``last_error`` says why;
    - ``ignored``: well-formed frames (good checksum) of a type not in ``FRAME_TYPES``, by API
      id (e.g. ``{0x88: 3, 0x83: 1}``: AT Command Responses, I/O samples); not errors, but
      nothing of theirs is returned.

    ``max_payload`` bounds the length field (``max_payload + MAX_HEADER``), so a corrupted
    length cannot make the decoder wait for up to 64 KiB. Mode 1 note: a 0x7E inside a frame is
    data, so after a checksum failure the decoder looks for a valid frame starting inside the
    failed one; a corrupted length field can make it wait for up to ``max_length + 4`` more
    bytes before it decides (no frame is lost, one is late). Call ``flush()`` when the line has
    gone idle to settle a pending partial frame at once.
    """

    def __init__(self, escaped: bool, max_payload: int = DEFAULT_MAX_PAYLOAD) -> None:
        if max_payload < 0:
            raise ValueError(f"max_payload must be >= 0, got {max_payload}")
        self.escaped = bool(escaped)
        self.max_payload = int(max_payload)
        self.max_length = min(self.max_payload + MAX_HEADER, _MAX_FRAME_DATA)
        self.frames = 0
        self.checksum_errors = 0
        self.garbage_bytes = 0
        self.truncated = 0
        self.invalid = 0
        self.ignored: collections.Counter[int] = collections.Counter()
        self.last_error = ""
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held for a frame not yet complete."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Frame]:
        """Consume ``data``; return the frames it completed, in order."""
        if not isinstance(data, bytes | bytearray | memoryview):
            return []
        self._buf += data
        out: list[Frame] = []
        try:
            if self.escaped:
                self._run_escaped(out)
            else:
                self._run_plain(out)
        except Exception as exc:  # pragma: no cover - a bug guard: never crash the link
            self.last_error = f"decoder bug: {exc!r}"
            self.garbage_bytes += len(self._buf)
            self._buf.clear()
        return out

    def flush(self) -> list[Frame]:
        """Declare that no more bytes follow what was fed (call it after the line has been idle
        for a while, e.g. 50 ms): a pending partial frame counts as truncated and any complete
        frame behind it (mode 1) is decoded. Returns those frames."""
        out: list[Frame] = []
        try:
            while self._buf:
                nxt = self._buf.find(START, 1)
                self.truncated += 1
                self.last_error = "truncated frame (flushed)"
                if nxt < 0:
                    self._buf.clear()
                    break
                del self._buf[:nxt]
                if self.escaped:
                    self._run_escaped(out)
                else:
                    self._run_plain(out)
        except Exception as exc:  # pragma: no cover - a bug guard: never crash the link
            self.last_error = f"decoder bug: {exc!r}"
            self._buf.clear()
        return out

    # -- shared ------------------------------------------------------------------------------

    def _skip_to_start(self, pos: int) -> int:
        """Index of the next 0x7E at or after ``pos`` (garbage before it counted), or -1."""
        buf = self._buf
        nxt = buf.find(START, pos)
        if nxt < 0:
            self.garbage_bytes += len(buf) - pos
            return -1
        self.garbage_bytes += nxt - pos
        return nxt

    def _emit(self, data: bytes, out: list[Frame]) -> None:
        if data[0] not in FRAME_TYPES:  # a frame of a type we do not decode: count its type
            self.ignored[data[0]] += 1
            return
        try:
            frame = decode_frame_data(data, max_payload=self.max_payload)
        except FrameError as exc:
            self.invalid += 1
            self.last_error = str(exc)
            return
        self.frames += 1
        out.append(frame)

    # -- API mode 1 --------------------------------------------------------------------------

    def _try_plain(self, s: int) -> tuple[str, int]:
        """Examine a frame candidate at ``s``: ('wait'|'bad_length'|'checksum'|'ok', end)."""
        buf = self._buf
        if len(buf) - s < 3:
            return "wait", 0
        length = (buf[s + 1] << 8) | buf[s + 2]
        if length == 0 or length > self.max_length:
            return "bad_length", 0
        end = s + 4 + length
        if len(buf) < end:
            return "wait", 0
        if (sum(buf[s + 3 : end - 1]) + buf[end - 1]) & 0xFF != 0xFF:
            return "checksum", end
        return "ok", end

    def _run_plain(self, out: list[Frame]) -> None:
        buf = self._buf
        pos = 0
        while True:
            s = self._skip_to_start(pos)
            if s < 0:
                pos = len(buf)
                break
            status, end = self._try_plain(s)
            if status == "wait":
                pos = s
                break
            if status == "bad_length":
                self.garbage_bytes += 1
                pos = s + 1
                continue
            if status == "ok":
                self._emit(bytes(buf[s + 3 : end - 1]), out)
                pos = end
                continue
            # Bad checksum: a truncated frame if a valid one starts inside its span.
            verdict = "checksum"
            c = buf.find(START, s + 1, end)
            while c >= 0:
                sub, _ = self._try_plain(c)
                if sub == "ok":
                    verdict = "truncated"
                    break
                if sub == "wait":
                    verdict = "wait"
                    break
                c = buf.find(START, c + 1, end)
            if verdict == "wait":
                pos = s
                break
            if verdict == "truncated":
                self.truncated += 1
                self.last_error = "truncated frame"
                pos = c
            else:
                self.checksum_errors += 1
                self.last_error = "bad checksum"
                pos = end
        del buf[:pos]

    # -- API mode 2 --------------------------------------------------------------------------

    def _run_escaped(self, out: list[Frame]) -> None:
        buf = self._buf
        pos = 0
        while True:
            s = self._skip_to_start(pos)
            if s < 0:
                pos = len(buf)
                break
            # Unescape after s until the frame is complete, a 0x7E cuts it, or data runs out.
            body = bytearray()
            need = 3  # length (2) + checksum (1) until the length is known
            i = s + 1
            n = len(buf)
            result = "wait"
            while i < n:
                b = buf[i]
                if b == START:
                    result = "cut"
                    break
                if b == ESCAPE:
                    if i + 1 >= n:
                        break  # wait for the escaped byte
                    b2 = buf[i + 1]
                    if b2 == START:
                        i += 1
                        result = "cut"
                        break
                    body.append(b2 ^ ESCAPE_XOR)
                    i += 2
                else:
                    body.append(b)
                    i += 1
                if len(body) == 2:
                    length = (body[0] << 8) | body[1]
                    if length == 0 or length > self.max_length:
                        result = "bad_length"
                        break
                    need = length + 3
                if len(body) == need:
                    result = "done"
                    break
            if result == "wait":
                pos = s
                break
            if result == "bad_length":
                self.garbage_bytes += 1
                pos = s + 1
                continue
            if result == "cut":
                self.truncated += 1
                self.last_error = "truncated frame"
                pos = i
                continue
            if checksum(body[2:-1]) != body[-1]:
                self.checksum_errors += 1
                self.last_error = "bad checksum"
            else:
                self._emit(bytes(body[2:-1]), out)
            pos = i
        del buf[:pos]
