"""``hopper bench safety``: how long an E-stop takes, press to the robot side's Ack that it
latched, on each path, against the same run's idle loopback figure (docs/safety.md).

Each figure is ``N`` E-stops from a client session: put one on ``cmd/estop`` (again every
0.2 s until acknowledged, as the station does), wait for the robot side's Ack of one of them
(it is published once the E-stop latched: the press-to-latched time plus the Ack's way back),
then clear it with the pilot's signed clear and wait for that Ack.
Paths: loopback (``hopper sim``), through ``hopper router`` over TLS with ``hopper secure
init``'s files (the watcher's E-stop key), over the radio at 57600 baud (``hopper emulate``
on a pty + ``hopper xbee``: the Ack waits for the robot's MODE_ACK) with 0, 5 and 20 % of
frames lost, and loopback under a flood of lease requests from another process
(``python -m benches.safety flood``).
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import zenoh

from robot_link import (
    Ack,
    Answered,
    DecodeError,
    LeaseAction,
    LeaseRequest,
    ModeCommand,
    ModeRequest,
    RobotState,
    Topics,
    decode,
    encode,
    open_session,
    operator_side_config,
)
from robot_link.lease_link import LeaseClient
from robot_link.zenoh_link import MODE_QOS, zenoh_config

__all__ = ["bench_safety"]

PRESSES = 60
"""E-stops per path (each followed by a clear)."""
RESEND_S = 0.2
"""An E-stop not yet acknowledged goes out again this often, as the station re-sends it."""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _hopper(*args: str, stdout=subprocess.PIPE) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hopper", *args],
        stdout=stdout,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def _stop(*procs: subprocess.Popen | None) -> None:
    for p in procs:
        if p is None or p.poll() is not None:
            continue
        p.terminate()
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _presses(session: zenoh.Session, presses: int) -> list[float]:
    """Press-to-Ack times of ``presses`` E-stops, ms (each cleared by the pilot after)."""
    t = Topics("salto")
    acks: list[tuple[float, Ack]] = []
    epoch = {"n": 0}

    def on_ack(sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            acks.append((time.monotonic(), decode(sample.payload.to_bytes(), Ack)))

    def on_state(sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            epoch["n"] = decode(sample.payload.to_bytes(), RobotState).estop_epoch

    subs = [
        session.declare_subscriber(t.ack, on_ack),
        session.declare_subscriber(t.state, on_state),
    ]
    stop = session.declare_publisher(t.cmd_estop, **MODE_QOS)
    mode = session.declare_publisher(t.cmd_mode, **MODE_QOS)
    lease = LeaseClient(session, "salto", name="hopper bench safety")
    out: list[float] = []
    try:
        if lease.acquire(timeout=10) is None:
            raise RuntimeError("no lease from the robot side")
        deadline = time.monotonic() + 10
        while not (stop.matching_status.matching and mode.matching_status.matching):
            if time.monotonic() > deadline:
                raise RuntimeError("the robot side never subscribed")
            time.sleep(0.01)
        sender = f"bench {lease.client_id}"

        def answered(seq: int, timeout: float = 5.0) -> Ack | None:
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                for _, ack in list(acks):
                    mine = ack.answers is Answered.MODE and ack.client == sender
                    if mine and ack.command_seq == seq:
                        return ack
                time.sleep(0.0005)
            return None

        seq = 0
        for _ in range(presses):
            acks.clear()
            t0 = time.monotonic()
            sent: set[int] = set()
            latched_at = None
            # as the station does (groundstation/_estop.py): again every RESEND_S until the
            # robot side acknowledges one of them, for up to 5 s
            while latched_at is None and time.monotonic() - t0 < 5.0:
                seq += 1
                sent.add(seq)
                cmd = ModeCommand(
                    seq=seq, t_sent=time.time(), mode=ModeRequest.ESTOP, sender=sender
                )
                stop.put(encode(cmd))
                resend = time.monotonic() + RESEND_S
                while latched_at is None and time.monotonic() < resend:
                    latched_at = next(
                        (at for at, a in list(acks)
                         if a.command_seq in sent and a.accepted and a.client == sender),
                        None,
                    )  # fmt: skip
                    time.sleep(0.0005)
            if latched_at is None:
                continue  # counted as missing: len(out) < presses
            out.append((latched_at - t0) * 1e3)
            time.sleep(0.05)  # a RobotState with the new epoch
            seq += 1
            clear = ModeCommand(seq=seq, t_sent=time.time(), mode=ModeRequest.CLEAR_ESTOP,
                                sender=sender, estop_epoch=epoch["n"])  # fmt: skip
            mode.put(encode(lease.sign(clear)))
            answered(seq)
            time.sleep(0.05)
    finally:
        lease.close()
        for s in subs:
            s.undeclare()
    return out


def _wait_alive(session: zenoh.Session, timeout: float = 20.0) -> None:
    got: list[int] = []
    sub = session.declare_subscriber(Topics("salto").state, lambda _: got.append(1))
    deadline = time.monotonic() + timeout
    while len(got) < 20:
        if time.monotonic() > deadline:
            raise RuntimeError("no RobotState from the robot side")
        time.sleep(0.02)
    sub.undeclare()


def _stats(prefix: str, ms: list[float], presses: int) -> dict[str, float]:
    if not ms:
        return {f"{prefix}_missing": float(presses)}
    q = statistics.quantiles(ms, n=100, method="inclusive") if len(ms) > 1 else ms * 99
    return {
        f"{prefix}_p50_ms": statistics.median(ms),
        f"{prefix}_p99_ms": q[98],
        f"{prefix}_missing": float(presses - len(ms)),
    }


@contextlib.contextmanager
def _loopback_sim() -> Iterator[str]:
    ep = f"tcp/127.0.0.1:{_port()}"
    sim = _hopper("sim", "--listen", ep)
    try:
        if not sim.stdout.readline().startswith("Simulator:"):
            raise RuntimeError("hopper sim did not start")
        yield ep
    finally:
        _stop(sim)


def _loopback(presses: int) -> list[float]:
    with _loopback_sim() as ep, open_session(operator_side_config(connect=ep)) as s:
        _wait_alive(s)
        return _presses(s, presses)


def _flooded(presses: int) -> tuple[list[float], float]:
    with _loopback_sim() as ep, open_session(operator_side_config(connect=ep)) as s:
        _wait_alive(s)
        flood = subprocess.Popen(
            [sys.executable, "-m", "benches.safety", "flood", "--connect", ep, "--seconds", "60"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        try:
            flood.stdout.readline()  # FLOODING
            time.sleep(0.5)
            out = _presses(s, presses)
        finally:
            flood.terminate()
            sent = flood.communicate(timeout=10)[0]
        words = sent.split()
        rate = int(words[1]) / float(words[5]) if sent.startswith("sent") else 0.0
        return out, rate


def _tls(presses: int) -> list[float]:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "secure"
        port = _port()
        init = subprocess.run(
            [sys.executable, "-m", "hopper", "secure", "init", str(d), "--port", str(port)],
            capture_output=True,
            text=True,
        )
        if init.returncode != 0:
            raise RuntimeError(init.stderr)
        router = _hopper("router", "--zenoh-config", str(d / "router.json5"))
        sim = None
        try:
            router.stdout.readline()
            sim = _hopper("sim", "--zenoh-config", str(d / "robot.json5"))
            sim.stdout.readline()
            with open_session(operator_side_config(config_file=str(d / "pilot.json5"))) as s:
                _wait_alive(s)
                return _presses(s, presses)
        finally:
            _stop(sim, router)


def _radio(presses: int, loss: float) -> list[float]:
    ep = f"tcp/127.0.0.1:{_port()}"
    emu = _hopper("emulate", "--pty", "--loss", str(loss), "--listen", f"tcp/127.0.0.1:{_port()}")
    xb = None
    try:
        dev = emu.stdout.readline().split()[1]
        xb = _hopper("xbee", "--serial", dev, "--listen", ep, stdout=subprocess.DEVNULL)
        with open_session(operator_side_config(connect=ep)) as s:
            _wait_alive(s, timeout=30)
            return _presses(s, presses)
    finally:
        _stop(xb, emu)


def bench_safety(presses: int = PRESSES) -> dict[str, float]:
    """The figures, each path beside the same run's idle loopback figure."""
    out: dict[str, float] = {}
    idle = _loopback(presses)
    out |= _stats("estop_loopback_idle", idle, presses)
    flooded, rate = _flooded(presses)
    out |= _stats("estop_loopback_lease_flood", flooded, presses)
    out["lease_flood_requests_per_s"] = rate
    if idle and flooded:
        out["lease_flood_p99_over_idle_p99"] = (
            out["estop_loopback_lease_flood_p99_ms"] / out["estop_loopback_idle_p99_ms"]
        )
    out |= _stats("estop_router_tls", _tls(presses), presses)
    for loss in (0.0, 0.05, 0.2):
        out |= _stats(f"estop_radio_57600_loss_{round(loss * 100)}pct", _radio(presses, loss),
                      presses)  # fmt: skip
    return out


def _flood(connect: str, seconds: float) -> None:
    """Lease requests as fast as one Python process sends them (nobody waits for replies)."""
    key = Topics("salto").cmd_lease
    with open_session(zenoh_config(connect=[connect])) as session:
        print("FLOODING", flush=True)
        start = time.monotonic()
        end = start + seconds
        n = 0
        try:
            while time.monotonic() < end:
                req = LeaseRequest(
                    seq=n, t_sent=time.time(), action=LeaseAction.ACQUIRE, client=f"flood {n}"
                )
                session.get(key, payload=encode(req), timeout=0.05)
                n += 1
        finally:
            print(f"sent {n} lease requests in {time.monotonic() - start:.2f} s", flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m benches.safety")
    parser.add_argument("what", choices=["flood"])
    parser.add_argument("--connect", required=True)
    parser.add_argument("--seconds", type=float, default=60.0)
    a = parser.parse_args()
    import signal

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    _flood(a.connect, a.seconds)
