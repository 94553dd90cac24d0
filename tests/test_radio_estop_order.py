"""Invariant 1 over the radio (docs/safety.md): a clear whose answer was lost, retried after a
later E-stop, never unlatches it: the adapter stops retrying it when the E-stop goes out, and
the robot's firmware (the emulator's) applies MODE requests in seq order."""

from __future__ import annotations

import itertools
import os
import time

import pytest

from robot_link import (
    LeaseAction,
    LeaseRequest,
    Mode,
    ModeCommand,
    ModeRequest,
    open_session,
    robot_side_config,
)
from robot_link.lease_auth import sign
from robot_link.radio import MODE, MODE_ACK, decode_radio, encode_radio
from robot_link.radio.adapter import XBeeAdapter
from sim2d.emulator import Emulator
from tests.helpers import RecordingLine, free_port


@pytest.fixture
def emulator():
    master, slave = os.openpty()
    emu = Emulator(master)
    sent: list[dict] = []
    emu._send = lambda payload: sent.append(decode_radio(payload)[1])  # one layer: its acks
    try:
        yield emu, sent
    finally:
        os.close(master)
        os.close(slave)


def _mode(emu: Emulator, seq: int, req: ModeRequest) -> None:
    _, fields = decode_radio(encode_radio(MODE, {"seq": seq, "request": int(req)}))
    emu._on_mode(fields)


def test_the_firmware_applies_mode_requests_in_seq_order(emulator):
    emu, acks = emulator
    _mode(emu, 9, ModeRequest.ESTOP)
    assert emu.estop
    _mode(emu, 10, ModeRequest.CLEAR_ESTOP)  # applied; say its MODE_ACK is lost on the air
    assert not emu.estop
    _mode(emu, 11, ModeRequest.ESTOP)  # the operator stops it again
    assert emu.estop
    _mode(emu, 10, ModeRequest.CLEAR_ESTOP)  # the clear's retry arrives now
    assert emu.estop and emu.mode is Mode.ESTOP, "a stale clear unlatched the E-stop"
    assert acks[-1] == {"seq": 10, "accepted": 0, "mode": int(Mode.ESTOP), "applied_seq": 11}
    assert emu.stale_modes == 1
    _mode(emu, 11, ModeRequest.ESTOP)  # a duplicate: answered again, not applied again
    assert acks[-1] == acks[-3] and acks[-1]["seq"] == 11 and acks[-1]["accepted"] == 1
    _mode(emu, 3, ModeRequest.ESTOP)  # an E-stop is applied whatever its seq
    assert emu.estop
    _mode(emu, 12, ModeRequest.CLEAR_ESTOP)  # a newer clear does clear
    assert not emu.estop and acks[-1]["applied_seq"] == 12


def test_an_estop_cancels_the_pending_clear_s_retries():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(robot_side_config(listen=endpoint)) as session:
        line = RecordingLine()
        adapter = XBeeAdapter(session, line)
        try:
            sup = adapter.supervisor
            req = LeaseRequest(t_sent=time.time(), action=LeaseAction.ACQUIRE, client="p", name="p")
            now = time.monotonic()
            grant = sup.on_lease(req, now, time.time(), 0.0)
            n = itertools.count(1)

            def signed(cmd):
                return sign(cmd, grant.key, lease=grant.token, auth_seq=next(n))

            adapter._on_mode(ModeCommand(mode=ModeRequest.ESTOP), now)
            line.inbox.clear()
            clear = ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=sup.estop_epoch)
            adapter._on_mode(signed(clear), now)
            clear_seq = line.written[-1]["seq"]
            assert line.written[-1]["request"] == ModeRequest.CLEAR_ESTOP
            adapter._on_mode(ModeCommand(mode=ModeRequest.ESTOP), now)  # its ack never came
            estop_seq = line.written[-1]["seq"]
            assert (estop_seq - clear_seq) % 65536 == 1
            for _ in range(8):  # the retry timer runs out many times over
                adapter._pending_modes = {
                    s: (c, t - 1.0, k) for s, (c, t, k) in adapter._pending_modes.items()
                }
                adapter._retry_modes()
            retried = [w for w in line.written if w.get("request") == ModeRequest.CLEAR_ESTOP]
            assert len(retried) == 1, "the clear went out again after the E-stop"
            assert all(w["seq"] == estop_seq for w in line.written[-5:])  # only the E-stop's
            # the robot answers the E-stop: nothing is pending any more
            ack = {"seq": estop_seq, "accepted": 1, "mode": int(Mode.ESTOP)}
            line.inbox.append(encode_radio(MODE_ACK, ack | {"applied_seq": estop_seq}))
            adapter._handle_radio()
            assert not adapter._pending_modes
        finally:
            adapter.close()
