"""Radio payload tables: byte-exact round trips, clear errors, the line budget, the generated
protocol document, and the salto1p profile from the adapter's side of a real pty."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
import tty
from pathlib import Path

import pytest
import zenoh

from robot_link.radio._link import Framing, Pacer
from robot_link.radio._payloads import (
    RADIO_MESSAGES,
    RADIO_VERSION,
    SETPOINTS,
    TELEMETRY,
    RadioError,
    decode_radio,
    encode_radio,
    protocol_markdown,
)
from tests.helpers import free_port


def _example(msg) -> dict:
    return {f.name: (3 if f.scale == 1 else 0.25) for f in msg.fields}


def test_every_payload_round_trips_and_fits_the_line():
    for msg in RADIO_MESSAGES.values():
        raw = encode_radio(msg, _example(msg))
        assert raw[:2] == bytes([RADIO_VERSION, msg.type_id]) and len(raw) == msg.size
        back, fields = decode_radio(raw)
        assert back is msg
        for f in msg.fields:
            assert fields[f.name] == pytest.approx(_example(msg)[f.name], abs=f.scale)
    # 125 Hz telemetry in legacy 0x81 frames fits 57600 baud (5760 bytes/s) with room
    framed = len(
        Framing("1", "module", legacy=True).wrap(encode_radio(TELEMETRY, _example(TELEMETRY)))
    )
    assert framed == TELEMETRY.size + 9 <= 50
    assert 125 * framed < 0.9 * 57600 / 10


def test_fixed_point_bytes_are_as_declared():
    sp = {
        "seq": 258,
        "mode": 2,
        "td_pitch": -0.1,
        "push": 20.0,
        "correction": 0.001,
        "correction_seq": 7,
    }
    raw = encode_radio(SETPOINTS, sp)
    # seq 258 = 02 01; mode 2; td_pitch -1000 (1e-4 rad) = 18 fc; push 2000 (1e-2 rad) = d0 07;
    # correction 100 (1e-5 rad) = 64 00; correction_seq 7
    assert raw == bytes([2, 0x10, 0x02, 0x01, 2, 0x18, 0xFC, 0xD0, 0x07, 0x64, 0x00, 7])


def test_bad_values_raise_naming_the_field():
    sp = {
        "seq": 1,
        "mode": 2,
        "td_pitch": 0.0,
        "push": 20.0,
        "correction": 0.0,
        "correction_seq": 0,
    }
    with pytest.raises(RadioError, match="setpoints.td_pitch: must be a finite"):
        encode_radio(SETPOINTS, sp | {"td_pitch": math.nan})
    with pytest.raises(RadioError, match=r"setpoints.push: 400.0 rad is outside"):
        encode_radio(SETPOINTS, sp | {"push": 400.0})
    with pytest.raises(RadioError, match="missing"):
        encode_radio(SETPOINTS, {k: v for k, v in sp.items() if k != "mode"})
    with pytest.raises(RadioError, match="unknown field"):
        encode_radio(SETPOINTS, sp | {"yaw": 1.0})
    # telemetry saturates instead (a robot 40 m away still reports, at the edge)
    tel = _example(TELEMETRY) | {"x": 40.0}
    assert decode_radio(encode_radio(TELEMETRY, tel, saturate=True))[1]["x"] == pytest.approx(
        32.767
    )
    for bad, why in [
        (b"", "too short"),
        (b"\x01\x01", "version"),  # radio version 1: before MODE_ACK said the seq applied
        (b"\x02\x77", "unknown"),
        (b"\x02\x10\x00", "expected"),
    ]:
        with pytest.raises(RadioError, match=why):
            decode_radio(bad)


def test_protocol_document_is_current():
    doc = Path(__file__).resolve().parent.parent / "docs" / "protocol.md"
    assert doc.read_text() == protocol_markdown() + "\n", (
        "docs/protocol.md is stale: run python -m robot_link.radio.protocol_doc"
    )


def test_pacer_holds_the_line_rate():
    pacer = Pacer(57600)
    sent, t = 0, 0.0
    while t < 2.0:
        if pacer.allow(40, t):
            sent += 40
        t += 0.001
    assert sent / 2.0 == pytest.approx(5760, rel=0.05)


def _query_info(session, timeout: float = 5.0) -> dict:
    from robot_link import Topics

    deadline = time.monotonic() + timeout
    while True:
        for reply in session.get(Topics("salto").info, timeout=1.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
        assert time.monotonic() < deadline, "no answer on info"
        time.sleep(0.1)


@pytest.fixture
def salto1p_adapter():
    """``hopper xbee --protocol salto1p`` on a raw pty (the lab firmware's side is this test's
    end of it, non-blocking) and its Zenoh endpoint; stopped however the test ends."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    adapter = subprocess.Popen(
        [sys.executable, "-m", "hopper", "xbee", "--serial", os.ttyname(slave)]
        + ["--protocol", "salto1p", "--api-mode", "1", "--dest", "0x0042", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield master, endpoint
    finally:
        adapter.terminate()
        adapter.wait(timeout=5)
        os.close(master)
        os.close(slave)


def test_salto1p_profile_sends_velocity_at_50_hz_and_stop_three_times(salto1p_adapter):
    from robot_link import (
        ModeCommand,
        ModeRequest,
        Topics,
        encode,
        open_session,
        operator_side_config,
    )
    from robot_link.lease_link import LeaseClient
    from robot_link.radio._salto1p import decode_salto1p_payload

    master, endpoint = salto1p_adapter
    framing = Framing("1", "module", legacy=True)
    got: list[str] = []
    with open_session(operator_side_config(connect=endpoint)) as s:
        info = _query_info(s)  # the adapter is up
        time.sleep(0.3)
        while True:  # drain what queued up before we listened
            try:
                framing.unwrap(os.read(master, 4096))
            except BlockingIOError:
                break
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                time.sleep(0.005)
                continue
            got += [decode_salto1p_payload(p)[0] for p, _ in framing.unwrap(data)]
        rate = got.count("velocity") / (time.monotonic() - t0)
        assert info["telemetry"] is False and "no telemetry" in info["notes"]
        # and the station says so in its HUD
        from groundstation._hud import link_lines
        from groundstation._link import RobotLink

        station_link = RobotLink(s, "salto")
        assert station_link.fetch_info() is not None
        hud = " ".join(link_lines(station_link.status(), None, None))
        assert "Telemetry: **none**" in hud
        station_link.close()
        pub = s.declare_publisher(Topics("salto").cmd_mode)
        time.sleep(0.3)
        lease = LeaseClient(s, "salto", name="test")  # stand needs the pilot lease
        assert lease.acquire() is not None and lease.held
        pub.put(
            encode(
                lease.sign(
                    ModeCommand(
                        seq=1, t_sent=time.time(), mode=ModeRequest.STAND, **lease.credentials()
                    )
                )
            )
        )
        deadline = time.monotonic() + 3
        stops = 0
        while time.monotonic() < deadline and stops < 3:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                time.sleep(0.005)
                continue
            stops += sum(decode_salto1p_payload(p)[0] == "stop" for p, _ in framing.unwrap(data))
        assert stops == 3
    # 50 Hz paced: not the 10 Hz of a stalled loop nor an unpaced flood (wide: a loaded
    # 2-core machine starves the adapter for tens of ms at a time)
    assert 30 <= rate <= 55, f"velocity commands at {rate:.1f} Hz"


def test_salto1p_estop_is_resent_and_no_velocity_goes_out(salto1p_adapter):
    """Invariant 7: that firmware cannot confirm a stop, so while latched no 0xA6 velocity
    goes out and the 0xA0 stop is re-sent at 5 Hz until the pilot clears; the Ack and the
    station's HUD say it cannot be confirmed, never LATCHED."""
    from groundstation._hud import link_lines
    from groundstation._link import RobotLink
    from robot_link import (
        Ack,
        ModeCommand,
        ModeRequest,
        Topics,
        decode,
        encode,
        open_session,
        operator_side_config,
    )
    from robot_link.lease_link import LeaseClient
    from robot_link.radio._salto1p import decode_salto1p_payload

    master, endpoint = salto1p_adapter
    framing = Framing("1", "module", legacy=True)

    def read_for(seconds: float) -> list[tuple[float, str]]:
        got, t0 = [], time.monotonic()
        while time.monotonic() - t0 < seconds:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                time.sleep(0.005)
                continue
            now = time.monotonic()
            got += [(now, decode_salto1p_payload(p)[0]) for p, _ in framing.unwrap(data)]
        return got

    t = Topics("salto")
    with open_session(operator_side_config(connect=endpoint)) as s:
        info = _query_info(s)
        assert info["estop_confirmed"] is False
        acks = s.declare_subscriber(t.ack, zenoh.handlers.FifoChannel(64))
        stop = s.declare_publisher(t.cmd_estop)
        time.sleep(0.3)
        assert any(kind == "velocity" for _, kind in read_for(0.5))  # driving before
        stop.put(encode(ModeCommand(seq=1, t_sent=time.time(), mode=ModeRequest.ESTOP)))
        ack = decode(acks.recv().payload.to_bytes(), Ack)
        assert ack.accepted and "cannot confirm" in ack.reason
        after = read_for(2.0)
        kinds = [k for _, k in after]
        first = kinds.index("stop")  # what was on the line before it was sent earlier
        assert "velocity" not in kinds[first:], kinds[:20]
        stops = [at for at, k in after if k == "stop"]
        # three at once, then 5 Hz: about 10 more in 2 s (the line is paced)
        assert 8 <= len(stops) <= 16, len(stops)
        station = RobotLink(s, "salto")
        assert station.fetch_info() is not None
        hud = " ".join(link_lines(station.status(), None, None, estop_unconfirmed=True))
        assert "cannot confirm" in hud and "LATCHED" not in hud
        station.close()
        # the pilot clears: velocity again, no more stops
        lease = LeaseClient(s, "salto", name="test")
        assert lease.acquire() is not None
        mode = s.declare_publisher(t.cmd_mode)
        time.sleep(0.2)
        clear = ModeCommand(seq=2, t_sent=time.time(), mode=ModeRequest.CLEAR_ESTOP)
        mode.put(encode(lease.sign(dataclasses.replace(clear, estop_epoch=1))))
        read_for(0.3)
        later = [k for _, k in read_for(1.0)]
        assert "stop" not in later and "velocity" in later
        lease.close()
