"""Radio framing vs real bytes: the published XBee vector, digi-xbee's packet classes, COBS/CRC
vectors and hand-worked salto1p payloads."""

from __future__ import annotations

import math

import pytest
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.status import DiscoveryStatus
from digi.xbee.models.status import ModemStatus as DigiModemStatus
from digi.xbee.models.status import TransmitStatus as DigiTxStatus
from digi.xbee.packets.base import XBeeAPIPacket
from digi.xbee.packets.common import (
    ModemStatusPacket,
    TransmitPacket,
    TransmitStatusPacket,
)
from digi.xbee.packets.common import ReceivePacket as DigiReceivePacket
from digi.xbee.packets.raw import RX16Packet, RX64Packet, TX16Packet, TXStatusPacket

from robot_link.radio._cobs import (
    CobsStreamDecoder,
    CrcError,
    FramingError,
    cobs_decode,
    cobs_encode,
    crc16_ccitt,
    decode_packet,
    encode_packet,
)
from robot_link.radio._link import Framing
from robot_link.radio._salto1p import (
    SALTO1P_COMMANDS,
    decode_salto1p_payload,
    start_payload,
    stop_payload,
    velocity_payload,
)
from robot_link.radio._xbee_api import (
    FRAME_TYPES,
    FrameError,
    ModemStatus,
    ReceivePacket,
    Rx16Packet,
    Rx64Packet,
    TransmitRequest,
    TransmitStatus,
    Tx16Request,
    Tx16Status,
    XBeeStreamDecoder,
    decode_frame,
    encode_frame,
    frame_fields,
)

# docs/robot.md, "Radio": the published 0x10 vector.
GOLDEN = (
    bytes.fromhex("7E 00 19 10 01 00 00 00 00 00 00 FF FF FF FE 00 00")
    + b"Hello XBee!"
    + bytes.fromhex("5A")
)
GOLDEN_FRAME = TransmitRequest(
    frame_id=1, dest64=0xFFFF, dest16=0xFFFE, broadcast_radius=0, options=0, payload=b"Hello XBee!"
)

SPECIAL = (0x7E, 0x7D, 0x11, 0x13)
# Addresses and payloads full of bytes that mode 2 must escape.
A64 = bytes.fromhex("0013A2007E7D1113")
A16 = bytes.fromhex("7D11")
PAYLOAD = bytes([0x7E, 0x00, 0x7D, 0x11, 0x13, 0xFF, 0x20, 0x5E]) + b"hopper"


def u(b: bytes) -> int:
    return int.from_bytes(b, "big")


# -- XBee API: golden vector --------------------------------------------------------------------


def test_golden_vector_encodes_byte_for_byte() -> None:
    assert len(GOLDEN) == 29 and GOLDEN[-1] == 0x5A
    assert encode_frame(GOLDEN_FRAME, escaped=False) == GOLDEN
    # No byte of it needs escaping, so mode 2 gives the same bytes.
    assert encode_frame(GOLDEN_FRAME, escaped=True) == GOLDEN


@pytest.mark.parametrize("escaped", [False, True])
def test_golden_vector_decodes(escaped: bool) -> None:
    frame = decode_frame(GOLDEN, escaped=escaped)
    assert frame == GOLDEN_FRAME
    assert frame_fields(frame) == {
        "api_id": 0x10,
        "frame_id": 1,
        "dest64": 0x000000000000FFFF,
        "dest16": 0xFFFE,
        "broadcast_radius": 0,
        "options": 0,
        "payload": b"Hello XBee!",
    }


def test_golden_vector_is_what_digi_xbee_builds() -> None:
    pkt = TransmitPacket(
        1,
        XBee64BitAddress(bytearray.fromhex("000000000000FFFF")),
        XBee16BitAddress(bytearray.fromhex("FFFE")),
        0,
        0,
        rf_data=bytearray(b"Hello XBee!"),
    )
    assert bytes(pkt.output(escaped=False)) == GOLDEN


# -- XBee API: against digi-xbee's packet classes ---------------------------------------------

# (digi packet, our frame with the same fields) for every frame type in the table.
CASES = [
    (
        TransmitPacket(
            0x7E,
            XBee64BitAddress(bytearray(A64)),
            XBee16BitAddress(bytearray(A16)),
            0x13,
            0x11,
            rf_data=bytearray(PAYLOAD),
        ),
        TransmitRequest(
            frame_id=0x7E,
            dest64=u(A64),
            dest16=u(A16),
            broadcast_radius=0x13,
            options=0x11,
            payload=PAYLOAD,
        ),
    ),
    (
        TransmitStatusPacket(
            0x7D,
            XBee16BitAddress(bytearray(A16)),
            0x13,
            transmit_status=DigiTxStatus.NETWORK_ACK_FAILURE,
            discovery_status=DiscoveryStatus.ROUTE_DISCOVERY,
        ),
        TransmitStatus(
            frame_id=0x7D,
            dest16=u(A16),
            retry_count=0x13,
            delivery_status=0x21,
            discovery_status=0x02,
        ),
    ),
    (
        DigiReceivePacket(
            XBee64BitAddress(bytearray(A64)),
            XBee16BitAddress(bytearray(A16)),
            0x02,
            rf_data=bytearray(PAYLOAD),
        ),
        ReceivePacket(src64=u(A64), src16=u(A16), options=0x02, payload=PAYLOAD),
    ),
    (
        TX16Packet(0x11, XBee16BitAddress(bytearray(A16)), 0x01, rf_data=bytearray(PAYLOAD)),
        Tx16Request(frame_id=0x11, dest16=u(A16), options=0x01, payload=PAYLOAD),
    ),
    (
        RX16Packet(XBee16BitAddress(bytearray(A16)), 0x28, 0x02, rf_data=bytearray(PAYLOAD)),
        Rx16Packet(src16=u(A16), rssi=0x28, options=0x02, payload=PAYLOAD),
    ),
    (
        RX64Packet(XBee64BitAddress(bytearray(A64)), 0x28, 0x02, rf_data=bytearray(PAYLOAD)),
        Rx64Packet(src64=u(A64), rssi=0x28, options=0x02, payload=PAYLOAD),
    ),
    (
        TXStatusPacket(0x13, DigiTxStatus.NO_ACK),
        Tx16Status(frame_id=0x13, status=0x01),
    ),
    (
        ModemStatusPacket(DigiModemStatus.JOINED_NETWORK),
        ModemStatus(status=0x02),
    ),
]
IDS = [type(ours).__name__ for _, ours in CASES]


def test_cases_cover_the_frame_table() -> None:
    assert sorted(type(ours).API_ID for _, ours in CASES) == sorted(FRAME_TYPES)
    assert {0x10, 0x8B, 0x90, 0x01, 0x81, 0x80} <= set(FRAME_TYPES)


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
@pytest.mark.parametrize(("digi", "ours"), CASES, ids=IDS)
def test_digi_frames_decode_to_the_same_fields(digi, ours, escaped: bool) -> None:
    wire = bytes(digi.output(escaped=escaped))
    assert decode_frame(wire, escaped=escaped) == ours
    stream = XBeeStreamDecoder(escaped=escaped)
    assert stream.feed(wire) == [ours]


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
@pytest.mark.parametrize(("digi", "ours"), CASES, ids=IDS)
def test_our_frames_encode_to_digis_bytes(digi, ours, escaped: bool) -> None:
    wire = encode_frame(ours, escaped=escaped)
    assert wire == bytes(digi.output(escaped=escaped))
    # And digi-xbee's parser accepts ours (it takes unescaped bytes).
    plain = wire if not escaped else bytes([0x7E]) + bytes(XBeeAPIPacket.unescape_data(wire[1:]))
    mode = OperatingMode.ESCAPED_API_MODE if escaped else OperatingMode.API_MODE
    parsed = type(digi).create_packet(bytearray(plain), mode)
    assert bytes(parsed.output(escaped=escaped)) == wire


def test_escaped_cases_really_escape() -> None:
    for _, ours in CASES[:5]:
        plain = encode_frame(ours, escaped=False)
        esc = encode_frame(ours, escaped=True)
        assert len(esc) > len(plain)
        assert 0x7E not in esc[1:]


def test_rssi_is_minus_dbm() -> None:
    assert Rx16Packet(src16=1, rssi=0x28).rssi_dbm == -40
    assert Rx64Packet(src64=1, rssi=0x28).rssi_dbm == -40


# -- XBee API: 0x80, what an 802.15.4 module sends for a sender with MY = 0xFFFE ---------------

# 0x80 RX Packet 64-bit Address, by hand: from 0013A200 40A1B2C3, RSSI 0x28 (-40 dBm), options
# 0, RF data "hi". Frame data 80 | 00 13 A2 00 40 A1 B2 C3 | 28 | 00 | 68 69 is 13 bytes
# (length 00 0D); its sum is 0x484, so the checksum is 0xFF - 0x84 = 0x7B.
RX64_WIRE = bytes(
    [0x7E, 0x00, 0x0D, 0x80, 0x00, 0x13, 0xA2, 0x00, 0x40, 0xA1, 0xB2, 0xC3, 0x28, 0x00]
    + [0x68, 0x69, 0x7B]
)
RX64_FRAME = Rx64Packet(src64=0x0013A20040A1B2C3, rssi=0x28, options=0x00, payload=b"hi")
# In API mode 2 the address byte 0x13 (XOFF) is escaped: 7D 33.
RX64_WIRE_ESCAPED = RX64_WIRE[:4] + bytes([0x00, 0x7D, 0x33]) + RX64_WIRE[6:]
# 0x88 AT Command Response, frame id 1, command "MY", status 0 (OK), value FF FE: data sum
# 0x32C, checksum 0xFF - 0x2C = 0xD3.
AT_RESPONSE_WIRE = bytes([0x7E, 0x00, 0x07, 0x88, 0x01, 0x4D, 0x59, 0x00, 0xFF, 0xFE, 0xD3])
# 0x83 I/O sample from 16-bit 0x5678, RSSI 0x24, options 0, 1 sample, channels 00 01 (DIO0),
# DIO0 high (00 01): data sum 0x178, checksum 0xFF - 0x78 = 0x87.
IO_SAMPLE_WIRE = bytes([0x7E, 0x00, 0x0A, 0x83, 0x56, 0x78, 0x24, 0x00, 0x01, 0x00, 0x01, 0x00])
IO_SAMPLE_WIRE += bytes([0x01, 0x87])
# 0x8A Modem Status 0 (hardware reset): checksum 0xFF - 0x8A = 0x75.
MODEM_RESET_WIRE = bytes([0x7E, 0x00, 0x02, 0x8A, 0x00, 0x75])


def test_rx64_frame_built_byte_by_byte_decodes() -> None:
    frame = decode_frame(RX64_WIRE, escaped=False)
    assert frame == RX64_FRAME
    assert frame.src64 == 0x0013A20040A1B2C3 and frame.rssi_dbm == -40 and frame.payload == b"hi"
    assert decode_frame(RX64_WIRE_ESCAPED, escaped=True) == RX64_FRAME
    assert encode_frame(RX64_FRAME, escaped=False) == RX64_WIRE
    assert encode_frame(RX64_FRAME, escaped=True) == RX64_WIRE_ESCAPED
    for escaped, wire in ((False, RX64_WIRE), (True, RX64_WIRE_ESCAPED)):
        dec = XBeeStreamDecoder(escaped=escaped)
        assert [f for i in range(len(wire)) for f in dec.feed(wire[i : i + 1])] == [RX64_FRAME]
        assert (dec.invalid, dict(dec.ignored)) == (0, {})
    # A 0x80 too short for its 10-byte header is an invalid frame, said so.
    with pytest.raises(FrameError, match=r"0x80 Rx64Packet frame data is 5 bytes"):
        decode_frame(bytes([0x7E, 0x00, 0x05, 0x80, 0, 0, 0, 0, 0x7F]), escaped=False)


def test_ground_framing_delivers_rx64_payloads_with_their_rssi() -> None:
    for mode, wire in (("1", RX64_WIRE), ("2", RX64_WIRE_ESCAPED)):
        for cut in range(len(wire) + 1):
            framing = Framing(mode, "ground", legacy=True)
            got = framing.unwrap(wire[:cut]) + framing.unwrap(wire[cut:])
            assert got == [(b"hi", None)], (mode, cut)
            assert framing.counters.rssi_dbm == -40.0
            assert framing.counters.ignored == {} and framing.counters.frames_in == 1


def test_frames_without_robot_data_are_counted_by_type() -> None:
    framing = Framing("1", "ground", legacy=True)
    line = AT_RESPONSE_WIRE * 3 + IO_SAMPLE_WIRE + MODEM_RESET_WIRE + RX64_WIRE
    assert framing.unwrap(line) == [(b"hi", None)]
    c = framing.counters
    assert c.ignored == {0x88: 3, 0x83: 1, 0x8A: 1}
    assert c.ignored_total == 5
    assert (c.frames_in, c.checksum_errors, c.garbage_bytes) == (1, 0, 0)
    # The decoder alone: unknown types are ignored (by type), not invalid; known types that
    # do not fit their layout are invalid.
    dec = XBeeStreamDecoder(escaped=False)
    assert dec.feed(AT_RESPONSE_WIRE + IO_SAMPLE_WIRE + GOLDEN) == [GOLDEN_FRAME]
    assert dict(dec.ignored) == {0x88: 1, 0x83: 1} and dec.invalid == 0
    # The module side (the emulator) has no use for what a module itself sends.
    module = Framing("1", "module", legacy=True)
    assert module.unwrap(RX64_WIRE + encode_frame(CASES[3][1], escaped=False)) == [(PAYLOAD, 0x11)]
    assert module.counters.ignored == {0x80: 1}


def test_bytes_count_as_sent_only_once_written() -> None:
    framing = Framing("2", "ground", legacy=True)
    wire = framing.wrap(b"payload")
    assert (framing.counters.frames_out, framing.counters.bytes_out) == (0, 0)
    framing.sent(len(wire))
    assert (framing.counters.frames_out, framing.counters.bytes_out) == (1, len(wire))


# -- XBee API: escaping, hand-worked --------------------------------------------------------


@pytest.mark.parametrize("b", SPECIAL, ids=[f"0x{b:02X}" for b in SPECIAL])
def test_each_special_byte_is_escaped(b: int) -> None:
    frame = Tx16Request(frame_id=0, dest16=0x0001, options=0, payload=bytes([b]))
    data = bytes([0x01, 0x00, 0x00, 0x01, 0x00, b])
    cs = 0xFF - (sum(data) & 0xFF)
    plain = bytes([0x7E, 0x00, 0x06]) + data + bytes([cs])
    assert encode_frame(frame, escaped=False) == plain
    esc = encode_frame(frame, escaped=True)
    cs_wire = bytes([0x7D, cs ^ 0x20]) if cs in SPECIAL else bytes([cs])
    assert esc == bytes([0x7E, 0x00, 0x06, 0x01, 0x00, 0x00, 0x01, 0x00, 0x7D, b ^ 0x20]) + cs_wire
    assert decode_frame(esc, escaped=True) == frame
    assert decode_frame(plain, escaped=False) == frame


def test_length_and_checksum_bytes_are_escaped() -> None:
    # Tx16 frame data = 5 header bytes + payload: 12 payload bytes give length 0x0011 (XON).
    frame = Tx16Request(frame_id=0, dest16=0x0203, payload=bytes(range(0x20, 0x2C)))
    esc = encode_frame(frame, escaped=True)
    assert esc[:4] == bytes([0x7E, 0x00, 0x7D, 0x31])
    assert decode_frame(esc, escaped=True) == frame
    # Pick the last payload byte so the checksum is 0x7E: it goes out as 7D 5E.
    head = bytes([0x01, 0x00, 0x02, 0x03, 0x00])
    last = (0xFF - 0x7E - sum(head)) & 0xFF
    frame = Tx16Request(frame_id=0, dest16=0x0203, payload=bytes([last]))
    assert encode_frame(frame, escaped=False)[-1] == 0x7E
    esc = encode_frame(frame, escaped=True)
    assert esc[-2:] == b"\x7d\x5e"
    assert decode_frame(esc, escaped=True) == frame


# -- XBee API: errors --------------------------------------------------------------------------


def test_checksum_error_detected() -> None:
    bad = GOLDEN[:-1] + bytes([0x5B])
    with pytest.raises(FrameError, match=r"bad checksum 0x5B \(expected 0x5A\)"):
        decode_frame(bad, escaped=False)
    flipped = bytearray(GOLDEN)
    flipped[20] ^= 0x04
    with pytest.raises(FrameError, match="checksum"):
        decode_frame(bytes(flipped), escaped=False)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (b"", "empty"),
        (b"\x7f" + GOLDEN[1:], "start delimiter 0x7F"),
        (GOLDEN[:-3], "length field says 25"),
        (GOLDEN + b"\x00", "length field says 25"),
        (b"\x7e\x00\x00\xff", "length field is 0"),
        (b"\x7e\x00\x01\x42\xbd", "unknown API frame type 0x42"),
        (b"\x7e\x00\x02\x01\x00\xfe", "shorter than its 5-byte header"),
        (b"\x7e\x00\x03\x8a\x00\x00\x75", "is 3 bytes, expected exactly 2"),
        (b"\x7e\x00", "too short"),
    ],
)
def test_decode_errors_are_clear(raw: bytes, match: str) -> None:
    with pytest.raises(FrameError, match=match):
        decode_frame(raw, escaped=False)


def test_escaped_decode_errors() -> None:
    with pytest.raises(FrameError, match="unescaped 0x7E"):
        decode_frame(b"\x7e\x00\x7e", escaped=True)
    with pytest.raises(FrameError, match="ends in an escape"):
        decode_frame(b"\x7e\x00\x01\x8a\x7d", escaped=True)


def test_payload_limit_on_encode() -> None:
    ok = Tx16Request(dest16=1, payload=bytes(100))
    assert len(encode_frame(ok, escaped=False)) == 100 + 5 + 4
    big = Tx16Request(dest16=1, payload=bytes(101))
    with pytest.raises(FrameError, match="101 bytes, over the 100-byte limit"):
        encode_frame(big, escaped=False)
    assert len(encode_frame(big, escaped=True, max_payload=116)) == 101 + 9
    with pytest.raises(FrameError, match="over the 73-byte"):
        encode_frame(Tx16Request(dest16=1, payload=bytes(74)), escaped=False, max_payload=73)
    with pytest.raises(FrameError, match="over the 10-byte"):
        decode_frame(
            encode_frame(Tx16Request(dest16=1, payload=bytes(11)), escaped=False),
            escaped=False,
            max_payload=10,
        )


def test_bad_field_values_raise() -> None:
    with pytest.raises(ValueError, match="frame_id must be in 0..255"):
        Tx16Request(frame_id=256, dest16=1)
    with pytest.raises(ValueError, match="dest16 must be in 0..65535"):
        Tx16Request(dest16=-1)
    with pytest.raises(ValueError, match="dest64"):
        TransmitRequest(dest64=1 << 64)
    with pytest.raises(ValueError, match="payload must be bytes"):
        Tx16Request(dest16=1, payload="hello")  # type: ignore[arg-type]
    assert Tx16Request(dest16=1, payload=bytearray(b"ab")).payload == b"ab"
    with pytest.raises(FrameError, match="not an XBee frame type: str"):
        encode_frame("frame", escaped=False)  # type: ignore[arg-type]


# -- XBee API: the stream decoder -----------------------------------------------------------

STREAM_FRAMES = [ours for _, ours in CASES] + [GOLDEN_FRAME]


def wire_of(frames, escaped: bool) -> bytes:
    return b"".join(encode_frame(f, escaped=escaped) for f in frames)


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
def test_stream_split_at_every_byte_boundary(escaped: bool) -> None:
    wire = wire_of(STREAM_FRAMES, escaped)
    for cut in range(len(wire) + 1):
        dec = XBeeStreamDecoder(escaped=escaped)
        got = dec.feed(wire[:cut]) + dec.feed(wire[cut:])
        assert got == STREAM_FRAMES, cut
        assert (dec.frames, dec.checksum_errors, dec.garbage_bytes, dec.truncated) == (
            len(STREAM_FRAMES),
            0,
            0,
            0,
        )
        assert dec.pending == 0
    dec = XBeeStreamDecoder(escaped=escaped)
    got = [f for i in range(len(wire)) for f in dec.feed(wire[i : i + 1])]
    assert got == STREAM_FRAMES


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
def test_stream_recovers_after_garbage(escaped: bool) -> None:
    one = encode_frame(GOLDEN_FRAME, escaped=escaped)
    garbage = b"\x00\x01\x02 line noise \xff\xfe"
    dec = XBeeStreamDecoder(escaped=escaped)
    assert dec.feed(garbage + one + garbage + one) == [GOLDEN_FRAME, GOLDEN_FRAME]
    assert dec.garbage_bytes == 2 * len(garbage)
    assert (dec.frames, dec.checksum_errors, dec.truncated) == (2, 0, 0)
    # A 0x7E followed by an impossible length (0x7E 0xFF 0xFF) is garbage, not a 64 KiB wait.
    dec = XBeeStreamDecoder(escaped=escaped)
    assert dec.feed(b"\x7e\xff\xff" + one) == [GOLDEN_FRAME]
    assert dec.garbage_bytes == 3 and dec.pending == 0


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
def test_stream_recovers_after_truncated_frame(escaped: bool) -> None:
    one = encode_frame(GOLDEN_FRAME, escaped=escaped)
    other = encode_frame(CASES[3][1], escaped=escaped)  # Tx16Request
    for keep in range(1, len(other) - 1):
        dec = XBeeStreamDecoder(escaped=escaped)
        got = dec.feed(other[:keep] + one + other)
        assert got == [GOLDEN_FRAME, CASES[3][1]], keep
        if keep >= 3:  # the length field made it: the frame is recognised as truncated
            assert dec.truncated == 1, keep
        assert dec.checksum_errors == 0, keep
        assert dec.frames == 2


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
def test_stream_recovers_after_bit_flip(escaped: bool) -> None:
    one = encode_frame(GOLDEN_FRAME, escaped=escaped)
    dec = XBeeStreamDecoder(escaped=escaped)
    flipped = bytearray(one)
    flipped[20] ^= 0x01  # a payload byte: "X" -> "Y"
    assert dec.feed(one + bytes(flipped) + one) == [GOLDEN_FRAME, GOLDEN_FRAME]
    assert (dec.frames, dec.checksum_errors, dec.truncated, dec.garbage_bytes) == (2, 1, 0, 0)
    # Every single-bit flip anywhere in the middle frame: never a wrong frame, always recovery.
    for i in range(len(one)):
        for bit in range(8):
            bad = bytearray(one)
            bad[i] ^= 1 << bit
            dec = XBeeStreamDecoder(escaped=escaped)
            # Mode 1: a flipped length bit may make the decoder wait for up to max_length
            # (114) more bytes before it can tell; 4 frames (116 bytes) after it settle it.
            got = dec.feed(one + bytes(bad) + one * 4)
            assert got == [GOLDEN_FRAME] * 5, (i, bit)
            assert dec.checksum_errors + dec.truncated + dec.garbage_bytes + dec.invalid > 0
            assert dec.pending == 0
            # With the line quiet after the bad frame, flush() resolves it at once.
            dec = XBeeStreamDecoder(escaped=escaped)
            got = dec.feed(one + bytes(bad) + one) + dec.flush()
            assert got == [GOLDEN_FRAME] * 2, (i, bit)
            assert dec.pending == 0


def test_stream_counts_invalid_and_never_raises() -> None:
    unknown = b"\x7e\x00\x01\x42\xbd"  # good checksum, unknown API id
    short = b"\x7e\x00\x02\x81\x00\x7e"  # good checksum, a 0x81 with 1 of its 4 header bytes
    dec = XBeeStreamDecoder(escaped=False)
    assert dec.feed(unknown + short + GOLDEN) == [GOLDEN_FRAME]
    assert dec.ignored == {0x42: 1}
    assert dec.invalid == 1 and "0x81 Rx16Packet frame data is 2 bytes" in dec.last_error
    assert dec.feed("not bytes") == []  # type: ignore[arg-type]


# -- COBS + CRC ---------------------------------------------------------------------------------


def test_crc16_check_value() -> None:
    assert crc16_ccitt(b"123456789") == 0x29B1
    assert crc16_ccitt(b"") == 0xFFFF
    assert crc16_ccitt(b"6789", crc16_ccitt(b"12345")) == 0x29B1


R254 = bytes(range(1, 255))  # 01..FE, 254 nonzero bytes


@pytest.mark.parametrize(
    ("data", "encoded"),
    [
        (b"", b"\x01"),
        (b"\x00", b"\x01\x01"),
        (b"\x00\x00", b"\x01\x01\x01"),
        (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
        (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
        (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
        (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
        (R254, b"\xff" + R254),
        (b"\x00" + R254, b"\x01\xff" + R254),
        (R254 + b"\xff", b"\xff" + R254 + b"\x02\xff"),
        (R254[1:] + b"\xff\x00", b"\xff" + R254[1:] + b"\xff\x01\x01"),
        (R254[2:] + b"\xff\x00\x01", b"\xfe" + R254[2:] + b"\xff\x02\x01"),
    ],
    ids=lambda v: f"{len(v)}B",
)
def test_cobs_vectors(data: bytes, encoded: bytes) -> None:
    assert cobs_encode(data) == encoded
    assert cobs_decode(encoded) == data


@pytest.mark.parametrize("n", [0, 1, 2, 100, 253, 254, 255, 256, 507, 508, 509, 1000])
@pytest.mark.parametrize("fill", ["zeros", "ones", "mixed"])
def test_cobs_round_trips(n: int, fill: str) -> None:
    data = {
        "zeros": bytes(n),
        "ones": b"\x01" * n,
        "mixed": bytes((i * 37) % 256 for i in range(n)),
    }[fill]
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= n + max(1, -(-n // 254))
    if fill == "zeros":
        assert enc == b"\x01" * (n + 1)  # every zero costs nothing extra
    assert cobs_decode(enc) == data
    pkt = encode_packet(data, max_payload=None)
    assert pkt[-1] == 0 and 0 not in pkt[:-1]
    assert decode_packet(pkt[:-1]) == data


def test_encode_packet_bytes() -> None:
    # Empty payload: CRC 0xFFFF (LE ff ff) stuffed as 03 ff ff, then the delimiter.
    assert encode_packet(b"") == b"\x03\xff\xff\x00"
    # The check string: CRC 0x29B1 little-endian = b1 29.
    assert encode_packet(b"123456789") == b"\x0c123456789\xb1\x29\x00"
    assert (
        encode_packet(b"\x00")
        == b"\x01" + cobs_encode(crc16_ccitt(b"\x00").to_bytes(2, "little")) + b"\x00"
    )
    with pytest.raises(ValueError, match="over the 256-byte limit"):
        encode_packet(bytes(257))


def test_decode_packet_errors() -> None:
    with pytest.raises(FramingError, match="empty"):
        decode_packet(b"")
    with pytest.raises(FramingError, match="0x00 at offset 1"):
        decode_packet(b"\x03\x00\x01")
    with pytest.raises(FramingError, match="needs 4 bytes, 2 left"):
        decode_packet(b"\x05\x01\x02")
    with pytest.raises(FramingError, match="fewer than the 2-byte CRC"):
        decode_packet(b"\x02\x01")
    with pytest.raises(CrcError, match="CRC-16 mismatch"):
        decode_packet(b"\x0c123456789\xb1\x28")


def test_cobs_stream() -> None:
    payloads = [b"", b"\x00" * 5, b"hello", bytes(range(256)), b"\x00\x01\x00"]
    wire = b"".join(encode_packet(p) for p in payloads)
    for cut in range(0, len(wire) + 1, 7):
        dec = CobsStreamDecoder()
        assert dec.feed(wire[:cut]) + dec.feed(wire[cut:]) == payloads
    dec = CobsStreamDecoder()
    assert [p for i in range(len(wire)) for p in dec.feed(wire[i : i + 1])] == payloads
    assert (dec.packets, dec.crc_errors, dec.framing_errors, dec.oversize) == (5, 0, 0, 0)

    # Joining mid-packet, a bit flip, idle zeros, an oversize frame: counted, then recovered.
    good = encode_packet(b"state")
    flipped = bytearray(good)
    flipped[2] ^= 0x10
    dec = CobsStreamDecoder(max_payload=16)
    got = dec.feed(good[3:] + good + bytes(flipped) + b"\x00\x00" + b"\x55" * 40 + b"\x00" + good)
    assert got == [b"state", b"state"]
    assert dec.oversize == 1
    assert dec.crc_errors + dec.framing_errors == 2
    assert dec.feed(12345) == []  # type: ignore[arg-type]


# -- salto1p ------------------------------------------------------------------------------------


def test_salto1p_velocity_hand_worked() -> None:
    # vx 0.5 m/s -> 1000 = 0x03E8 -> e8 03; vy -0.25 -> -500 = 0xFE0C -> 0c fe;
    # vz 3.0 -> 6000 = 0x1770 -> 70 17; yaw rate 0.001 rad/s -> 2 -> 02 00.
    p = velocity_payload(0.5, -0.25, 3.0, 0.001)
    assert p == bytes.fromhex("00 A6 E8 03 0C FE 70 17 02 00")
    assert velocity_payload(0.5, 0, 0, 0, status=7)[:4] == b"\x07\xa6\xe8\x03"
    name, fields = decode_salto1p_payload(p)
    assert name == "velocity"
    assert fields == {"status": 0, "vx": 0.5, "vy": -0.25, "vz": 3.0, "yaw_rate": 0.001}
    assert SALTO1P_COMMANDS["velocity"].code == 0xA6


def test_salto1p_range_edges() -> None:
    assert velocity_payload(-16.384, 16.3835, 0, 0)[2:6] == b"\x00\x80\xff\x7f"
    assert velocity_payload(0.00024, 0.00026, 0, 0)[2:6] == b"\x00\x00\x01\x00"  # nearest count


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((math.nan, 0, 0, 0), "vx must be finite"),
        ((0, math.inf, 0, 0), "vy must be finite"),
        ((0, 0, -math.inf, 0), "vz must be finite"),
        ((0, 0, 0, math.nan), "yaw_rate must be finite"),
        ((16.384, 0, 0, 0), r"vx = 16.384 m/s is outside the int16 range"),
        ((0, 0, 0, -17.0), r"yaw_rate = -17.0 rad/s is outside"),
        (("1", 0, 0, 0), "vx must be a number"),
        ((True, 0, 0, 0), "vx must be a number"),
    ],
)
def test_salto1p_velocity_errors(args, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        velocity_payload(*args)


def test_salto1p_start_stop_and_framing() -> None:
    assert start_payload() == b"\x00\x9a"
    assert stop_payload() == b"\x00\xa0"
    assert decode_salto1p_payload(b"\x03\xa0") == ("stop", {"status": 3})
    with pytest.raises(ValueError, match="status must be an int in 0..255"):
        start_payload(status=256)
    # The full wire bytes of a legacy 0x01 start to robot 0x0001, hand-worked:
    # frame data 01 00 00 01 00 | 00 9a, sum 0x9C, checksum 0xFF - 0x9C = 0x63.
    frame = Tx16Request(frame_id=0, dest16=0x0001, options=0, payload=start_payload())
    assert encode_frame(frame, escaped=False) == bytes.fromhex("7E 00 07 01 00 00 01 00 00 9A 63")


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (b"\x00", "need >= 2"),
        (b"\x00\x55", "unknown salto1p command byte 0x55"),
        (b"\x00\xa6\x00", "velocity payload is 3 bytes, expected 10"),
        (b"\x00\x9a\x00", "start payload is 3 bytes, expected 2"),
    ],
)
def test_salto1p_decode_errors(raw: bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        decode_salto1p_payload(raw)
