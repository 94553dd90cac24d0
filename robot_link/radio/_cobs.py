"""Transparent-mode framing (radios configured as a serial cable): COBS + CRC-16, pure code.

A packet on the wire is ``cobs_encode(payload + crc16_ccitt(payload).to_bytes(2, "little"))``
followed by one 0x00 delimiter. COBS (Consistent Overhead Byte Stuffing, Cheshire and Baker
1999) removes every 0x00 from the stuffed bytes at a cost of one byte per started 254 bytes,
so a receiver resynchronises at the next 0x00 whatever it missed. The CRC is CRC-16/CCITT-FALSE
(polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR; ``crc16_ccitt(b"123456789")
== 0x29B1``), appended little-endian before stuffing.

Sizes are bytes. ``decode_packet`` raises only ``FramingError`` (``CrcError`` for a CRC
mismatch); ``CobsStreamDecoder.feed`` never raises and counts what it drops.
"""

from __future__ import annotations

DELIMITER = 0x00
CRC_SIZE = 2
DEFAULT_MAX_PAYLOAD = 256
"""Largest payload (bytes, before CRC and stuffing) encode_packet and the stream accept."""


class FramingError(ValueError):
    """Bytes that are not a valid COBS packet (bad stuffing, too short, or CRC mismatch)."""


class CrcError(FramingError):
    """The packet unstuffed cleanly but its CRC-16 does not match."""


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (poly 0x1021, init 0xFFFF, MSB first, no final XOR).

    Pass the previous result as ``crc`` to continue over several chunks."""
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def cobs_max_encoded_size(n: int) -> int:
    """Largest COBS encoding of ``n`` bytes (without the delimiter): n + max(1, ceil(n/254))."""
    return n + max(1, -(-n // 254))


def cobs_encode(data: bytes) -> bytes:
    """COBS-stuff ``data``: the result holds no 0x00 (the delimiter is not appended)."""
    data = bytes(data)
    out = bytearray()
    n = len(data)
    idx = 0
    while True:
        end = data.find(0, idx, idx + 254)
        if end < 0:
            block = data[idx : idx + 254]
            if len(block) == 254:
                out.append(0xFF)
                out += block
                idx += 254
                if idx == n:
                    break
                continue
            out.append(len(block) + 1)
            out += block
            break
        out.append(end - idx + 1)
        out += data[idx:end]
        idx = end + 1
    return bytes(out)


def cobs_decode(encoded: bytes) -> bytes:
    """Undo ``cobs_encode``. Raises ``FramingError`` on empty input, a 0x00 inside, or a code
    byte pointing past the end."""
    encoded = bytes(encoded)
    n = len(encoded)
    if n == 0:
        raise FramingError("empty COBS frame")
    if 0 in encoded:
        raise FramingError(f"0x00 at offset {encoded.index(0)} inside a COBS frame")
    out = bytearray()
    i = 0
    while i < n:
        code = encoded[i]
        j = i + code
        if j > n:
            raise FramingError(
                f"COBS code 0x{code:02X} at offset {i} needs {code - 1} bytes, {n - i - 1} left"
            )
        out += encoded[i + 1 : j]
        i = j
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


def encode_packet(payload: bytes, *, max_payload: int | None = DEFAULT_MAX_PAYLOAD) -> bytes:
    """The bytes to write for ``payload``: stuffed payload + CRC-16 (LE), then one 0x00.

    Raises ``ValueError`` when ``payload`` is not bytes or is longer than ``max_payload``."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ValueError(f"payload must be bytes, got {type(payload).__name__}")
    payload = bytes(payload)
    if max_payload is not None and len(payload) > max_payload:
        raise ValueError(f"payload is {len(payload)} bytes, over the {max_payload}-byte limit")
    crc = crc16_ccitt(payload).to_bytes(CRC_SIZE, "little")
    return cobs_encode(payload + crc) + bytes((DELIMITER,))


def decode_packet(frame: bytes) -> bytes:
    """The payload of one received frame given without its 0x00 delimiter.

    Raises ``FramingError`` (bad stuffing, shorter than the CRC) or its subclass ``CrcError``."""
    if not isinstance(frame, bytes | bytearray | memoryview):
        raise FramingError(f"expected bytes, got {type(frame).__name__}")
    data = cobs_decode(frame)
    if len(data) < CRC_SIZE:
        raise FramingError(f"frame holds {len(data)} bytes, fewer than the 2-byte CRC")
    payload, trailer = data[:-CRC_SIZE], data[-CRC_SIZE:]
    got = int.from_bytes(trailer, "little")
    want = crc16_ccitt(payload)
    if got != want:
        raise CrcError(f"CRC-16 mismatch: frame says 0x{got:04X}, payload gives 0x{want:04X}")
    return payload


class CobsStreamDecoder:
    """Incremental decoder for a transparent-mode byte stream.

    ``feed(data)`` returns the payloads completed by ``data`` (a packet ends at its 0x00) and
    keeps a partial packet for the next call. It never raises. Counters (public ints):

    - ``packets``: payloads returned;
    - ``crc_errors``: frames that unstuffed but failed the CRC (bit errors, or a packet whose
      middle was lost);
    - ``framing_errors``: frames with bad stuffing or shorter than the CRC (also the partial
      first frame when joining a stream mid-packet);
    - ``oversize``: frames longer than ``max_frame`` stuffed bytes, dropped unbuffered up to
      the next 0x00.

    Empty frames (0x00 0x00) are idle fill and are ignored without counting; a sender may
    start each packet with a 0x00 to flush a receiver's partial garbage.
    """

    def __init__(self, max_payload: int = DEFAULT_MAX_PAYLOAD) -> None:
        if max_payload < 0:
            raise ValueError(f"max_payload must be >= 0, got {max_payload}")
        self.max_payload = int(max_payload)
        self.max_frame = cobs_max_encoded_size(self.max_payload + CRC_SIZE)
        self.packets = 0
        self.crc_errors = 0
        self.framing_errors = 0
        self.oversize = 0
        self.last_error = ""
        self._buf = bytearray()
        self._discarding = False

    @property
    def pending(self) -> int:
        """Bytes held for a frame not yet ended by 0x00."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[bytes]:
        """Consume ``data``; return the payloads it completed, in order."""
        if not isinstance(data, bytes | bytearray | memoryview):
            return []
        data = bytes(data)
        out: list[bytes] = []
        start = 0
        n = len(data)
        while start < n:
            end = data.find(DELIMITER, start)
            chunk_end = n if end < 0 else end
            if not self._discarding:
                self._buf += data[start:chunk_end]
                if len(self._buf) > self.max_frame:
                    self.oversize += 1
                    self.last_error = f"frame over {self.max_frame} bytes"
                    self._buf.clear()
                    self._discarding = True
            if end < 0:
                break
            if self._discarding:
                self._discarding = False
            elif self._buf:
                frame = bytes(self._buf)
                self._buf.clear()
                try:
                    out.append(decode_packet(frame))
                    self.packets += 1
                except CrcError as exc:
                    self.crc_errors += 1
                    self.last_error = str(exc)
                except FramingError as exc:
                    self.framing_errors += 1
                    self.last_error = str(exc)
            start = end + 1
        return out
