"""Framing of radio payloads on a serial line, for both ends, and line pacing. No I/O here:
bytes in, payloads out (and back), so the adapter, the emulator and tests share it.

* API mode 1 / 2: the ground talks to its XBee in API frames: it sends Transmit Requests
  (0x10, or the legacy 802.15.4 0x01 with a 16-bit address) and receives Receive Packets
  (0x90, or the legacy 0x81 / 0x80 with the RSSI: 0x80 when the robot's radio uses 64-bit
  addressing) and Transmit Status (0x8B / 0x89). Any other frame the module sends (0x88 AT
  Command Response, 0x83 I/O sample, 0x8A Modem Status, ...) carries no robot data: it is
  counted in ``LinkCounters.ignored`` by type. The emulator plays the ground's XBee module,
  the air and the robot at once, so it speaks the module's side of the same frames.
* transparent: radios configured as a serial cable; payloads travel in COBS packets with a
  CRC-16, the same way in both directions.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

from ._cobs import CobsStreamDecoder, encode_packet
from ._xbee_api import (
    ReceivePacket,
    Rx16Packet,
    Rx64Packet,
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
    """Payloads received."""
    bytes_in: int = 0
    """Bytes read from the line."""
    frames_out: int = 0
    """Frames written to the line (counted by ``Framing.sent``, once the write succeeded)."""
    bytes_out: int = 0
    """Bytes written to the line (likewise: a frame that was never written is not counted)."""
    checksum_errors: int = 0
    garbage_bytes: int = 0
    dropped_out: int = 0
    """Payloads not sent because the paced line was full."""
    rssi_dbm: float | None = None
    """Signal strength of the last 0x81 / 0x80 frame, dBm (negative)."""
    tx_failures: int = 0
    """Transmit Status frames reporting a failed delivery."""
    ignored: dict[int, int] = field(default_factory=dict)
    """Well-formed API frames that carry nothing for this end, by API id (e.g. ``{0x88: 3}``:
    AT Command Responses; types the decoder does not know, and known ones this side has no
    use for)."""
    extra: dict = field(default_factory=dict)

    @property
    def ignored_total(self) -> int:
        """All ignored frames."""
        return sum(self.ignored.values())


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
            self._unused: collections.Counter[int] = collections.Counter()
            """Frames of known types that carry nothing for this side, by API id."""

    def wrap(self, payload: bytes, *, rssi_dbm: float = -40.0, want_status: bool = False) -> bytes:
        """The bytes that carry ``payload`` from this end. Ground side: frame id 0 (the
        module then sends no Transmit Status, which would cost downlink bytes) unless
        ``want_status``. Nothing is counted here: call ``sent`` once the bytes are written."""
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
        return out

    def sent(self, n_bytes: int, frames: int = 1) -> None:
        """Count ``frames`` frames of ``n_bytes`` bytes in all as written to the line."""
        self.counters.frames_out += frames
        self.counters.bytes_out += n_bytes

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
            ground = self.side == "ground"
            for frame in self._xbee.feed(data):
                if ground and isinstance(frame, Rx16Packet | Rx64Packet | ReceivePacket):
                    if not isinstance(frame, ReceivePacket):
                        c.rssi_dbm = -float(frame.rssi)
                    out.append((frame.payload, None))
                elif ground and isinstance(frame, TransmitStatus | Tx16Status):
                    failed = getattr(frame, "delivery_status", getattr(frame, "status", 0))
                    c.tx_failures += int(failed != 0)
                elif not ground and isinstance(frame, TransmitRequest | Tx16Request):
                    out.append((frame.payload, frame.frame_id or None))
                else:  # e.g. 0x8A Modem Status: nothing for this end
                    self._unused[frame.API_ID] += 1
            c.checksum_errors = self._xbee.checksum_errors
            c.garbage_bytes = self._xbee.garbage_bytes
            if self._unused or self._xbee.ignored:
                c.ignored = dict(self._xbee.ignored + self._unused)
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
