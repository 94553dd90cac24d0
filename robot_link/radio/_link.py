"""Framing of radio payloads on a serial line, for both ends, and line pacing. No I/O here:
bytes in, payloads out (and back), so the adapter, the emulator and tests share it.

* API mode 1 / 2: the ground talks to its XBee in API frames: it sends Transmit Requests
  (0x10, or the legacy 802.15.4 0x01 with a 16-bit address) and receives Receive Packets
  (0x90, or 0x81 with the RSSI) and Transmit Status (0x8B). The emulator plays the ground's
  XBee module, the air and the robot at once, so it speaks the module's side of the same frames.
* transparent: radios configured as a serial cable; payloads travel in COBS packets with a
  CRC-16, the same way in both directions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ._cobs import CobsStreamDecoder, encode_packet
from ._xbee_api import (
    ReceivePacket,
    Rx16Packet,
    TransmitRequest,
    TransmitStatus,
    Tx16Request,
    Tx16Status,
    XBeeStreamDecoder,
    encode_frame,
)

__all__ = ["API_MODES", "Framing", "LinkCounters", "Pacer"]

API_MODES = ("1", "2", "transparent")
"""--api-mode values: XBee API mode 1, escaped API mode 2, transparent (COBS)."""


@dataclass
class LinkCounters:
    """What one end of the line has seen (cumulative)."""

    frames_in: int = 0
    bytes_in: int = 0
    frames_out: int = 0
    bytes_out: int = 0
    checksum_errors: int = 0
    garbage_bytes: int = 0
    dropped_out: int = 0
    """Payloads not sent because the paced line was full."""
    rssi_dbm: float | None = None
    """Signal strength of the last 0x81 frame, dBm (negative)."""
    tx_failures: int = 0
    """Transmit Status frames reporting a failed delivery."""
    extra: dict = field(default_factory=dict)


class Framing:
    """Wraps payloads for one end of the line and unwraps what arrives.

    ``side``: "ground" (the adapter's side of its XBee) or "module" (the emulated XBee
    module: what the ground's radio would say). ``legacy``: 802.15.4 0x01/0x81 frames with
    16-bit addresses (9 bytes of overhead, what the lab's Series 1 radios used) instead of
    0x10/0x90 (18 and 16 bytes).
    """

    def __init__(
        self, api_mode: str, side: str, *, dest16: int = 0xFFFE, legacy: bool = False
    ) -> None:
        if api_mode not in API_MODES:
            raise ValueError(f"api mode must be one of {API_MODES}, got {api_mode!r}")
        if side not in ("ground", "module"):
            raise ValueError(f"side must be 'ground' or 'module', got {side!r}")
        self.api_mode = api_mode
        self.side = side
        self.dest16 = dest16
        self.legacy = legacy
        self.counters = LinkCounters()
        self._frame_id = 0
        self.transparent = api_mode == "transparent"
        if self.transparent:
            self._cobs = CobsStreamDecoder()
        else:
            self._xbee = XBeeStreamDecoder(escaped=api_mode == "2")

    def wrap(self, payload: bytes, *, rssi_dbm: float = -40.0, want_status: bool = False) -> bytes:
        """The bytes that carry ``payload`` from this end. Ground side: frame id 0 (the
        module then sends no Transmit Status, which would cost downlink bytes) unless
        ``want_status``."""
        if self.transparent:
            out = encode_packet(payload)
        elif self.side == "ground":
            fid = 0
            if want_status:
                self._frame_id = self._frame_id % 255 + 1
                fid = self._frame_id
            if self.legacy:
                frame = Tx16Request(frame_id=fid, dest16=self.dest16, options=0, payload=payload)
            else:
                frame = TransmitRequest(
                    frame_id=fid,
                    dest64=0xFFFF,
                    dest16=self.dest16,
                    broadcast_radius=0,
                    options=0,
                    payload=payload,
                )
            out = encode_frame(frame, escaped=self.api_mode == "2")
        else:
            if self.legacy:
                frame = Rx16Packet(
                    src16=self.dest16,
                    rssi=int(min(max(-rssi_dbm, 0), 255)),
                    options=0,
                    payload=payload,
                )
            else:
                frame = ReceivePacket(
                    src64=0x0013A20000000001, src16=self.dest16, options=0x01, payload=payload
                )
            out = encode_frame(frame, escaped=self.api_mode == "2")
        self.counters.frames_out += 1
        self.counters.bytes_out += len(out)
        return out

    def transmit_status(self, frame_id: int, delivered: bool) -> bytes:
        """(module side) the status the module reports for a request with a frame id: 0x89
        for a legacy 0x01, 0x8B for a 0x10."""
        if self.legacy:
            frame = Tx16Status(frame_id=frame_id, status=0 if delivered else 1)
        else:
            frame = TransmitStatus(
                frame_id=frame_id,
                dest16=self.dest16,
                retry_count=0,
                delivery_status=0x00 if delivered else 0x21,
                discovery_status=0,
            )
        return encode_frame(frame, escaped=self.api_mode == "2")

    def unwrap(self, data: bytes) -> list[tuple[bytes, int | None]]:
        """Payloads carried by ``data`` (any chunking), each with the 0x10 frame id to
        acknowledge (module side, else None). Never raises; bad bytes are counted."""
        c = self.counters
        c.bytes_in += len(data)
        out: list[tuple[bytes, int | None]] = []
        if self.transparent:
            for p in self._cobs.feed(data):
                out.append((p, None))
            c.checksum_errors = self._cobs.crc_errors + self._cobs.framing_errors
        else:
            for frame in self._xbee.feed(data):
                if isinstance(frame, TransmitStatus | Tx16Status):
                    failed = getattr(frame, "delivery_status", getattr(frame, "status", 0))
                    c.tx_failures += int(failed != 0)
                    continue
                if isinstance(frame, Rx16Packet):
                    c.rssi_dbm = -float(frame.rssi)
                ack = None
                if isinstance(frame, TransmitRequest | Tx16Request) and frame.frame_id:
                    ack = frame.frame_id
                payload = getattr(frame, "payload", None)
                if payload is not None:
                    out.append((bytes(payload), ack))
            c.checksum_errors = self._xbee.checksum_errors
            c.garbage_bytes = self._xbee.garbage_bytes
        c.frames_in += len(out)
        return out


class Pacer:
    """A serial line's byte budget: ``bytes_per_s = baud / 10`` (8N1: 10 bits per byte). A
    pty has no baud rate, so the emulator paces what it writes to keep link budgets real."""

    def __init__(self, baud: int, burst_s: float = 0.02) -> None:
        self.bytes_per_s = baud / 10.0
        self.burst = self.bytes_per_s * burst_s
        self._tokens = self.burst
        self._t = None

    def allow(self, n: int, now: float) -> bool:
        """True (and spend the budget) if ``n`` bytes may be written at time ``now`` (s)."""
        if self._t is not None:
            self._tokens = min(self.burst, self._tokens + (now - self._t) * self.bytes_per_s)
        self._t = now
        if n <= self._tokens or self._tokens >= self.burst:
            self._tokens -= n
            return True
        return False

    def wait_time(self, n: int) -> float:
        """Seconds until ``n`` bytes fit the budget."""
        return max(0.0, (n - self._tokens) / self.bytes_per_s)
