"""Fuzz every radio decoder with >= 100,000 inputs each: only the decoder's own error escapes.

Each hypothesis example draws a few structured templates (valid frames of every type, valid
COBS packets) and a seeded ``random.Random``; from those the example builds a batch of inputs:
pure noise, noise behind a 0x7E and a plausible length, and templates mutated (bit flips,
truncation, insertion/deletion, special bytes, forged length and checksum so the parser gets
past the checksum into the field decoding). Batches keep the example count, and so the time,
small: the whole file runs in well under 30 s on 2 cores. Derandomized: the same inputs every
run.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_link.radio._cobs import (
    CobsStreamDecoder,
    FramingError,
    decode_packet,
    encode_packet,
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
    escape,
    unescape,
)

TARGET = 100_000
BATCH = 800  # inputs per example: 150 examples x 800 = 120,000 per decoder
SPECIAL = (0x7E, 0x7D, 0x11, 0x13, 0x00, 0xFF)

FUZZ = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u64 = st.integers(0, (1 << 64) - 1)
payloads = st.binary(max_size=100)
frames = st.one_of(
    st.builds(
        TransmitRequest,
        frame_id=u8,
        dest64=u64,
        dest16=u16,
        broadcast_radius=u8,
        options=u8,
        payload=payloads,
    ),
    st.builds(
        TransmitStatus,
        frame_id=u8,
        dest16=u16,
        retry_count=u8,
        delivery_status=u8,
        discovery_status=u8,
    ),
    st.builds(ReceivePacket, src64=u64, src16=u16, options=u8, payload=payloads),
    st.builds(Tx16Request, frame_id=u8, dest16=u16, options=u8, payload=payloads),
    st.builds(Rx16Packet, src16=u16, rssi=u8, options=u8, payload=payloads),
    st.builds(Rx64Packet, src64=u64, rssi=u8, options=u8, payload=payloads),
    st.builds(Tx16Status, frame_id=u8, status=u8),
    st.builds(ModemStatus, status=u8),
)
seeds = st.integers(0, 2**64 - 1)


def _mutate(rng: random.Random, raw: bytes) -> bytes:
    """One to three random edits of ``raw``."""
    b = bytearray(raw)
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(7)
        if op == 0 and b:  # flip a bit
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1 and b:  # truncate
            del b[rng.randrange(len(b)) :]
        elif op == 2:  # insert noise
            i = rng.randrange(len(b) + 1)
            b[i:i] = rng.randbytes(rng.randint(1, 4))
        elif op == 3 and b:  # delete a byte
            del b[rng.randrange(len(b))]
        elif op == 4:  # insert a special byte
            b.insert(rng.randrange(len(b) + 1), rng.choice(SPECIAL))
        elif op == 5 and b:  # overwrite with a special byte
            b[rng.randrange(len(b))] = rng.choice(SPECIAL)
        else:  # append noise
            b += rng.randbytes(rng.randint(0, 8))
    return bytes(b)


def _envelope(data: bytes, escaped: bool) -> bytes:
    """A frame around arbitrary frame data with the right length and checksum."""
    body = len(data).to_bytes(2, "big") + data + bytes([0xFF - (sum(data) & 0xFF)])
    return b"\x7e" + (escape(body) if escaped else body)


def _xbee_input(rng: random.Random, wires: list[bytes], escaped: bool) -> bytes:
    kind = rng.randrange(6)
    if kind == 0:  # noise
        return rng.randbytes(rng.randint(0, 40))
    if kind == 1:  # a delimiter, a plausible length, noise
        n = rng.randint(0, 30)
        return b"\x7e" + n.to_bytes(2, "big") + rng.randbytes(rng.randint(0, n + 3))
    if kind == 2:  # a valid frame, mutated on the wire
        return _mutate(rng, rng.choice(wires))
    if kind == 3:  # frame data mutated, then a correct length and checksum around it
        wire = rng.choice(wires)
        data = (unescape(wire[1:]) if escaped else wire[1:])[2:-1]
        return _envelope(_mutate(rng, data), escaped)
    if kind == 4:  # random API id and fields with a correct envelope
        return _envelope(rng.randbytes(rng.randint(0, 20)), escaped)
    return rng.choice(wires)  # valid


def _fuzz_decode_frame(escaped: bool) -> int:
    count = 0

    @FUZZ
    @given(st.lists(frames, min_size=1, max_size=4), seeds)
    def run(templates, seed) -> None:
        nonlocal count
        rng = random.Random(seed)
        wires = [encode_frame(f, escaped=escaped) for f in templates]
        for _ in range(BATCH):
            raw = _xbee_input(rng, wires, escaped)
            count += 1
            try:
                frame = decode_frame(raw, escaped=escaped)
            except FrameError:
                continue
            again = encode_frame(frame, escaped=escaped, max_payload=None)
            assert decode_frame(again, escaped=escaped) == frame
            if not escaped:
                assert again == raw  # mode 1 has exactly one encoding per frame

    run()
    return count


def test_fuzz_decode_frame_api1() -> None:
    count = _fuzz_decode_frame(escaped=False)
    print("inputs", count)
    assert count >= TARGET


def test_fuzz_decode_frame_api2() -> None:
    count = _fuzz_decode_frame(escaped=True)
    print("inputs", count)
    assert count >= TARGET


@pytest.mark.parametrize("escaped", [False, True], ids=["api1", "api2"])
def test_fuzz_xbee_stream(escaped: bool) -> None:
    count = 0

    @FUZZ
    @given(st.lists(frames, min_size=1, max_size=4), seeds)
    def run(templates, seed) -> None:
        nonlocal count
        rng = random.Random(seed)
        wires = [encode_frame(f, escaped=escaped) for f in templates]
        dec = XBeeStreamDecoder(escaped=escaped)
        for _ in range(BATCH):
            chunk = _xbee_input(rng, wires, escaped)
            count += 1
            for frame in dec.feed(chunk):
                assert decode_frame(encode_frame(frame, escaped=escaped), escaped=escaped) == frame
        dec.flush()
        assert dec.pending == 0
        # frames of types we do not decode are counted by type, never as a known type
        assert not set(dec.ignored) & set(FRAME_TYPES)
        # Valid frames between 0x7E-free noise, split anywhere: every frame comes back.
        clean = XBeeStreamDecoder(escaped=escaped)
        stream = b"".join(rng.randbytes(rng.randint(0, 5)).replace(b"\x7e", b"") + w for w in wires)
        got = []
        i = 0
        while i < len(stream):
            j = i + rng.randint(1, 40)
            got += clean.feed(stream[i:j])
            count += 1
            i = j
        assert got == templates

    run()
    print("inputs", count)
    assert count >= TARGET


cobs_payloads = st.lists(st.binary(max_size=80), min_size=1, max_size=4)


def _cobs_input(rng: random.Random, packets: list[bytes]) -> bytes:
    kind = rng.randrange(4)
    if kind == 0:  # noise, zeros and all
        return rng.randbytes(rng.randint(0, 40))
    if kind == 1:  # noise without zeros (a plausible stuffed frame)
        return rng.randbytes(rng.randint(1, 40)).replace(b"\x00", b"\x01")
    if kind == 2:
        return _mutate(rng, rng.choice(packets)[:-1])
    return rng.choice(packets)[:-1]  # valid


def test_fuzz_decode_packet() -> None:
    count = 0

    @FUZZ
    @given(cobs_payloads, seeds)
    def run(payloads, seed) -> None:
        nonlocal count
        rng = random.Random(seed)
        packets = [encode_packet(p) for p in payloads]
        for _ in range(BATCH):
            raw = _cobs_input(rng, packets)
            count += 1
            try:
                payload = decode_packet(raw)
            except FramingError:
                continue
            # Non-canonical stuffing may decode too; the canonical form must give the same.
            assert decode_packet(encode_packet(payload, max_payload=None)[:-1]) == payload

    run()
    print("inputs", count)
    assert count >= TARGET


def test_fuzz_cobs_stream() -> None:
    count = 0

    @FUZZ
    @given(cobs_payloads, seeds)
    def run(payloads, seed) -> None:
        nonlocal count
        rng = random.Random(seed)
        packets = [encode_packet(p) for p in payloads]
        dec = CobsStreamDecoder(max_payload=64)
        for _ in range(BATCH):
            chunk = _cobs_input(rng, packets) + (b"\x00" if rng.random() < 0.5 else b"")
            count += 1
            for p in dec.feed(chunk):
                assert isinstance(p, bytes) and len(p) <= 64
        # Valid packets after a delimiter, split anywhere: every one comes back.
        clean = CobsStreamDecoder()
        stream = b"\x00" + b"".join(packets)
        got = []
        i = 0
        while i < len(stream):
            j = i + rng.randint(1, 40)
            got += clean.feed(stream[i:j])
            count += 1
            i = j
        assert got == payloads

    run()
    print("inputs", count)
    assert count >= TARGET
