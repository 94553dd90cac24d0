"""``hopper bench link``: the radio link's telemetry rate and wire use against the line's
limit (bytes/s = baud / 10), at 57600 and 115200 baud, over real ptys with ``hopper emulate``
and ``hopper xbee``; payload efficiency; the acknowledged mode command's round trip; and, as the
saturation check, the share of the line used when more telemetry is asked than it can carry."""

from __future__ import annotations

import os
import socket
import statistics
import subprocess
import sys
import time

from robot_link import (
    Ack,
    Answered,
    DecodeError,
    LinkStats,
    ModeCommand,
    ModeRequest,
    Topics,
    decode,
    encode,
    open_session,
    operator_side_config,
)
from robot_link.lease_link import LeaseClient

__all__ = ["bench_link"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one(baud: int, seconds: float, telemetry_hz: float) -> dict[str, float]:
    endpoint = f"tcp/127.0.0.1:{_port()}"
    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper",
            "emulate",
            "--pty",
            "--baud",
            str(baud),
            "--telemetry-hz",
            str(telemetry_hz),
            "--listen",
            f"tcp/127.0.0.1:{_port()}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    dev = emu.stdout.readline().split()[1]
    xb = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper",
            "xbee",
            "--serial",
            dev,
            "--baud",
            str(baud),
            "--listen",
            endpoint,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    topics = Topics("salto")
    states: list[float] = []
    links: list[LinkStats] = []
    acks: list[float] = []
    try:
        with open_session(operator_side_config(connect=endpoint)) as s:
            s.declare_subscriber(topics.state, lambda _: states.append(time.monotonic()))
            s.declare_subscriber(
                topics.link, lambda x: links.append(decode(x.payload.to_bytes(), LinkStats))
            )
            s.declare_subscriber(topics.ack, lambda x: _mode_ack(x, acks))
            deadline = time.monotonic() + 15
            while len(states) < 50 and time.monotonic() < deadline:
                time.sleep(0.05)
            n0, t0 = len(states), time.monotonic()
            time.sleep(seconds)
            rate = (len(states) - n0) / (time.monotonic() - t0)
            pub = s.declare_publisher(topics.cmd_mode)
            lease = LeaseClient(s, topics.robot, name="hopper bench link")  # modes need it
            lease.acquire()
            rtts = []
            for i in range(10):
                k = len(acks)
                sent = time.monotonic()
                cmd = lease.sign(
                    ModeCommand(
                        seq=i + 1, t_sent=time.time(), mode=ModeRequest.HOP, **lease.credentials()
                    )
                )
                pub.put(encode(cmd))
                while len(acks) == k and time.monotonic() - sent < 1.0:
                    time.sleep(0.001)
                if len(acks) > k:
                    rtts.append((acks[-1] - sent) * 1e3)
                time.sleep(0.05)
            lease.close()
    finally:
        for p in (xb, emu):
            p.terminate()
            p.wait(timeout=5)
    last = links[-1] if links else LinkStats()
    limit = baud / 10.0
    tel_payload = 31  # TELEMETRY bytes; + 9 bytes of a legacy 0x81 frame
    return {
        "state_hz": rate,
        "wire_bytes_per_s": last.bytes_per_s,
        "line_limit_bytes_per_s": limit,
        "line_use": last.bytes_per_s / limit,
        "payload_efficiency": tel_payload / (tel_payload + 9),
        "mode_ack_rtt_ms_p50": statistics.median(rtts) if rtts else float("nan"),
        "setpoint_rtt_ms": last.rtt_ms,
    }


def bench_link(seconds: float = 4.0) -> dict[str, float]:
    out: dict[str, float] = {}
    for baud in (57600, 115200):
        for k, v in _one(baud, seconds, 125.0).items():
            out[f"link_{baud}_{k}"] = v
    sat = _one(57600, seconds, 400.0)
    out["link_57600_saturated_line_use"] = sat["line_use"]
    out["link_57600_saturated_state_hz"] = sat["state_hz"]
    return out


if __name__ == "__main__":  # pragma: no cover
    print(bench_link(), file=sys.stderr)
    os._exit(0)


def _mode_ack(sample, acks: list[float]) -> None:
    """Arrival time of an Ack of a mode command (lease requests are answered on the key too)."""
    try:
        ack = decode(sample.payload.to_bytes(), Ack)
    except DecodeError:
        return
    if ack.answers is Answered.MODE:
        acks.append(time.monotonic())
