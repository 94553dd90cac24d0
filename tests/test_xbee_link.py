"""The XBee link end to end over real ptys: station (a Zenoh session) -> ``hopper xbee`` ->
serial -> ``hopper emulate`` (sim2d physics + firmware), judged on the emulator's Truth."""

from __future__ import annotations

import contextlib
import os
import select
import statistics
import struct
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import pytest

from robot_link import (
    HopEvent,
    LinkStats,
    RobotState,
    Topics,
    Truth,
    VelocityCommand,
    decode,
    encode,
    open_session,
    operator_side_config,
)
from robot_link.lease_link import LeaseClient
from tests.helpers import free_port

TOPICS = Topics("salto")


class PtyRelay:
    """A cable between the emulator's pty and a pty the adapter opens through a symlink, that
    can be unplugged (the adapter's device disappears, as a USB radio does) and plugged back."""

    def __init__(self, emulator_tty: str, link: Path) -> None:
        self.link = link
        self.emu = os.open(emulator_tty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.emu)
        self.master: int | None = None
        self._slave: int | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.plug()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def plug(self) -> None:
        m, s = os.openpty()
        tty.setraw(s)
        os.set_blocking(m, False)
        with self._lock:
            self.master, self._slave = m, s
        os.symlink(os.ttyname(s), self.link)

    def unplug(self) -> None:
        self.link.unlink()
        with self._lock:
            os.close(self.master)
            os.close(self._slave)
            self.master = self._slave = None

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                m = self.master
            fds = [self.emu] + ([m] if m is not None else [])
            ready, _, _ = select.select(fds, [], [], 0.01)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                with self._lock:
                    dst = self.master if fd == self.emu else self.emu
                    if dst is None:
                        continue  # unplugged: bytes fall on the floor
                    with contextlib.suppress(OSError):
                        os.write(dst, data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        if self.master is not None:
            self.unplug()
        os.close(self.emu)


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hopper", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


class Link:
    def __init__(self, endpoint, relay, emulator, adapter, session):
        self.endpoint, self.relay = endpoint, relay
        self.emulator, self.adapter, self.session = emulator, adapter, session
        self.states: list[tuple[float, RobotState]] = []
        self.truths: list[Truth] = []
        self.links: list[LinkStats] = []
        self.hops: list[HopEvent] = []
        self._subs = [
            session.declare_subscriber(TOPICS.hop, self._on(self.hops, HopEvent)),
            session.declare_subscriber(TOPICS.state, self._on(self.states, RobotState, True)),
            session.declare_subscriber(TOPICS.truth, self._on(self.truths, Truth)),
            session.declare_subscriber(TOPICS.link, self._on(self.links, LinkStats)),
        ]

    @staticmethod
    def _on(store, cls, stamp=False):
        def cb(sample):
            msg = decode(sample.payload.to_bytes(), cls)
            store.append((time.monotonic(), msg) if stamp else msg)

        return cb

    def wait(self, cond, timeout: float, what: str, detail=None) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f"timed out waiting for {what}" + (
                f": {detail()}" if detail else ""
            )
            time.sleep(0.05)


@pytest.fixture
def link(tmp_path, request):
    extra = getattr(request, "param", [])
    # framing options go to both ends; the air's damage only to the emulator
    framing = [
        a
        for i, a in enumerate(extra)
        if a in ("--api-mode", "--frames") or (i > 0 and extra[i - 1] in ("--api-mode", "--frames"))
    ]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    truth_endpoint = f"tcp/127.0.0.1:{free_port()}"
    emulator = _start(["emulate", "--pty", "--listen", truth_endpoint, *extra])
    line = emulator.stdout.readline()
    assert line.startswith("SERIAL "), line + emulator.stderr.read()
    relay = PtyRelay(line.split()[1], tmp_path / "ttyXBEE")
    adapter = _start(
        ["xbee", "--serial", str(tmp_path / "ttyXBEE"), "--listen", endpoint, *framing]
    )
    try:
        connect = f"{endpoint},{truth_endpoint}"
        with open_session(operator_side_config(connect=connect)) as session:
            lk = Link(endpoint, relay, emulator, adapter, session)
            lk.wait(lambda: len(lk.states) > 20, 15, "state from the robot over the radio")
            yield lk
    finally:
        for p in (adapter, emulator):
            p.terminate()
        for p in (adapter, emulator):
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
        relay.close()


def test_state_at_100_hz_and_the_robot_follows_vx(link):
    # state rate over 3 s at 57600 baud
    n0, t0 = len(link.states), time.monotonic()
    time.sleep(3.0)
    rate = (len(link.states) - n0) / (time.monotonic() - t0)
    assert rate >= 100.0, f"state at {rate:.1f} Hz"
    # it hops: flights and stances alternate in the emulator's truth
    stances = [t.in_stance for t in link.truths[-150:]]
    assert any(stances) and not all(stances)
    assert not any(t.fallen for t in link.truths)
    # drive forward through the radio: vx 0.5 m/s for 4 s
    x0 = link.truths[-1].x
    pub = link.session.declare_publisher(TOPICS.cmd_velocity)
    lease = LeaseClient(link.session, "salto", name="test station")  # the adapter keeps it
    assert lease.acquire() is not None and lease.held
    for i in range(80):
        cmd = lease.sign(
            VelocityCommand(seq=i + 1, t_sent=time.time(), vx=0.5, vz=3.0, **lease.credentials())
        )
        pub.put(encode(cmd))
        time.sleep(0.05)
    lease.close()
    assert link.truths[-1].x - x0 > 0.8
    assert link.states[-1][1].cmd_vx == pytest.approx(0.5)
    # the states echo the newest velocity command behind the setpoints the robot applied
    # (RobotState.cmd_seq, mapped back from TELEMETRY.setpoint_seq): the station's round trip
    echoes = [s.cmd_seq for _, s in link.states[-200:]]
    assert echoes == sorted(echoes) and 60 <= echoes[-1] <= 80, echoes[-20:]
    stats = link.links[-1]
    assert stats.connected and stats.alive and stats.rtt_ms < 150
    assert stats.bytes_per_s > 3000  # the downlink carries the 125 Hz telemetry
    # The HopEvents say what each stance was asked and did: the STANCE_EVENTs of its
    # touchdown and liftoff, and the ground brain's plan at that liftoff.
    driven = [h for h in link.hops[-4:] if h.stance_time > 0]
    assert driven, link.hops[-4:]
    for h in driven:
        assert 0.04 < h.stance_time < 0.1
        assert h.vz_cmd == pytest.approx(3.0, abs=0.3) and h.vz_lo == pytest.approx(3.0, abs=0.4)
        assert h.vx_cmd == pytest.approx(0.5, abs=0.3) and h.vx_lo == pytest.approx(0.5, abs=0.3)


def test_the_idle_robot_keeps_its_station_over_the_radio(link):
    """No velocity command: the ground's brain holds the spot where the robot is (as `hopper
    sim` does) instead of commanding vx = 0, which walks away: about 14 cm in 12 s on board,
    and over the radio, before the ground planner waited for the liftoff event, 150 cm.

    Over 12 s, every foothold within 8 cm of the first, and those of the last 8 s within 3 cm
    of each other: the robot settles and stays. Measured: 1.2 cm in all on an idle machine;
    with two CPU hogs beside the test (the radio loop runs in real time) 5.9 cm in the first
    three hops, then 1.8 cm. The CG swings over the foot within each hop: within 10 cm of
    where it was (3.3 cm idle, 6.9 cm under that load)."""
    time.sleep(3.0)  # the first hops after the start settle
    n0 = len(link.truths)
    x0 = link.truths[-1].x
    time.sleep(12.0)
    window = link.truths[n0:]
    assert not any(t.fallen for t in link.truths)
    footholds, planted = [], []  # (time, the foot's median x) of each stance in the window
    for t in window:
        if t.in_stance:
            planted.append(t)
        elif planted:
            footholds.append((planted[0].t, statistics.median(p.foot_x for p in planted)))
            planted = []
    assert len(footholds) >= 12, f"{len(footholds)} stances in 12 s"
    first_t, first_x = footholds[0]
    moved = [round(x - first_x, 3) for _, x in footholds]
    assert max(abs(d) for d in moved) < 0.08, f"footholds moved {moved} m"
    late = [x for t, x in footholds if t >= first_t + 4.0]
    assert max(late) - min(late) < 0.03, f"footholds still moving: {moved} m"
    swing = max(abs(t.x - x0) for t in window)
    assert swing < 0.10, f"the CG went {swing * 100:.1f} cm from where it was"


def test_a_leap_over_the_radio_is_refused_and_the_robot_hops_on(link):
    """The radio protocol carries no leap: the adapter refuses it with a reason (whoever asks)
    and its mode and the robot's hopping stay as they were."""
    from robot_link import Ack, Foothold, FootholdPlan, ModeCommand, ModeRequest

    acks: list[Ack] = []
    sub = link.session.declare_subscriber(TOPICS.ack, Link._on(acks, Ack))
    lease = LeaseClient(link.session, "salto", name="test station")
    assert lease.acquire() is not None and lease.held
    plan = link.session.declare_publisher(TOPICS.cmd_footholds)
    mode = link.session.declare_publisher(TOPICS.cmd_mode)
    time.sleep(0.5)  # the publishers matched
    footholds = (Foothold(x=link.truths[-1].x + 0.3),)
    plan.put(
        encode(
            lease.sign(
                FootholdPlan(seq=1, t_sent=time.time(), footholds=footholds, **lease.credentials())
            )
        )
    )
    time.sleep(1.0)  # the plan and the mode travel on two keys: the plan first, as a station does
    mode.put(
        encode(
            lease.sign(
                ModeCommand(seq=7, t_sent=time.time(), mode=ModeRequest.LEAP, **lease.credentials())
            )
        )
    )

    def answer():  # the leap's Ack (the lease's heartbeats are answered on the same key)
        return next((a for a in acks if a.command_seq == 7 and a.answers.name == "MODE"), None)

    link.wait(lambda: answer() is not None, 5, "the leap's Ack")
    ack = answer()
    assert not ack.accepted and "leap refused" in ack.reason and ack.mode.name == "HOP", ack
    t0 = len(link.truths)
    time.sleep(2.0)
    after = link.truths[t0:]
    assert any(t.in_stance for t in after) and not all(t.in_stance for t in after)  # hops on
    assert not any(t.fallen for t in after)
    assert link.states[-1][1].mode.name == "HOP"
    sub.undeclare()
    lease.close()


def test_unplugged_radio_is_reported_the_robot_holds_then_stops_and_replug_recovers(link):
    link.relay.unplug()
    link.wait(lambda: link.links and not link.links[-1].alive, 3, "link reported lost")
    t_unplug = time.monotonic()
    # the robot's own watchdog: hop in place for a while ...
    time.sleep(1.5)
    assert any(not t.in_stance for t in link.truths[-25:]), "should still hop (watchdog hold)"

    # ... then stop: after 3 s without setpoints it stops pushing off and, once slow enough
    # (a hop or two), stands balanced: 1.5 s standing within 10 s of the unplug
    def stopped() -> bool:
        recent = [t for t in link.truths[-75:] if t.t >= link.truths[-1].t - 1.5]
        return len(recent) > 40 and all(t.in_stance and not t.fallen for t in recent)

    link.wait(
        stopped,
        max(0.5, 10.0 - (time.monotonic() - t_unplug)),
        "the robot to stop",
        detail=lambda: [
            (round(t.t, 2), t.in_stance, t.fallen, round(t.z, 3)) for t in link.truths[-60::6]
        ],
    )
    assert link.adapter.poll() is None and link.emulator.poll() is None  # nothing restarted
    link.relay.plug()
    link.wait(lambda: link.links[-1].alive and link.links[-1].reopens >= 1, 5, "reopen")
    time.sleep(2.0)
    assert any(not t.in_stance for t in link.truths[-50:]), "hops again once setpoints return"


@pytest.mark.parametrize("link", [["--bitflip", "0.0005", "--loss", "0.02"]], indirect=True)
def test_bit_flips_and_losses_are_counted_and_survived(link):
    time.sleep(3.0)
    stats = link.links[-1]
    assert stats.checksum_errors > 0 and stats.lost_frames > 0
    assert stats.alive and link.adapter.poll() is None
    n0 = len(link.states)
    time.sleep(1.0)
    assert len(link.states) - n0 > 60  # still streaming
    assert not any(t.fallen for t in link.truths)


def test_nothing_but_the_decoders_error_escapes_on_garbage(link):
    # raw garbage and truncated frames straight into the adapter's line
    for chunk in (b"\x7e\x00\x05\x81\x00", os.urandom(300), b"\x7e\xff\xff", os.urandom(50)):
        os.write(link.relay.master, chunk)
    time.sleep(1.0)
    assert link.adapter.poll() is None
    assert link.links[-1].alive


@pytest.mark.parametrize(
    "link",
    [["--api-mode", "transparent"], ["--api-mode", "1", "--frames", "64"]],
    indirect=True,
    ids=["transparent-cobs", "api1-64bit-frames"],
)
def test_other_framings_carry_the_same_link(link):
    n0, t0 = len(link.states), time.monotonic()
    time.sleep(2.0)
    rate = (len(link.states) - n0) / (time.monotonic() - t0)
    if "--frames" in link.emulator.args:
        # 0x90 frames carry 16 bytes of overhead: 125 Hz no longer fits 57600 baud, and the
        # robot drops the oldest telemetry rather than delaying it
        assert rate >= 80.0
    else:
        assert rate >= 100.0
    stances = [t.in_stance for t in link.truths[-100:]]
    assert any(stances) and not all(stances)
    assert link.links[-1].alive and link.links[-1].checksum_errors == 0


def test_station_shows_the_radio_link(link):
    from groundstation._hud import link_lines
    from groundstation._link import RobotLink

    station_link = RobotLink(link.session, "salto")
    try:
        link.wait(lambda: station_link.status().radio is not None, 5, "link stats at the station")
        lines = link_lines(station_link.status(), None, None)
        radio = next(line for line in lines if line.startswith("Radio:"))
        assert "**UP**" in radio and "frames/s" in radio
        assert any(line.startswith("Radio errors:") for line in lines)
        link.relay.unplug()
        link.wait(lambda: not station_link.status().radio.alive, 5, "the station to see it lost")
        assert "**NO TELEMETRY**" in " ".join(link_lines(station_link.status(), None, None))
    finally:
        station_link.close()
        link.relay.plug()


# -- what a real 802.15.4 XBee sends besides 0x81 -----------------------------------------------


def _api_frame(frame_data: bytes) -> bytes:
    """An API mode 1 frame: 0x7E, length (big-endian), frame data, 0xFF - (sum & 0xFF)."""
    return (
        bytes([0x7E, len(frame_data) >> 8, len(frame_data) & 0xFF])
        + frame_data
        + bytes([0xFF - (sum(frame_data) & 0xFF)])
    )


def _telemetry_payload(seq: int) -> bytes:
    """A TELEMETRY radio payload (docs/protocol.md) from raw fixed-point values: version 2,
    type 0x01, seq, t 12.5 s = 12500 ms, mode 2 (hop), phase 1 (flight), flags 0, x 1234 mm,
    z 456 mm, pitch 0, pitch rate 0, vx 500 mm/s, vz 0, leg 0.3 m = 30000 x 1e-5, tail 0,
    hops 7, setpoint seq 0."""
    raw = struct.pack(
        "<BBHIBBBhhhhhhHhHH", 2, 0x01, seq, 12500, 2, 1, 0, 1234, 456, 0, 0, 500, 0, 30000, 0, 7, 0
    )
    assert len(raw) == 31
    return raw


def test_rx64_frames_deliver_telemetry_and_other_frames_are_counted_by_type():
    """0x80 (a sender with MY = 0xFFFE) carries the robot's telemetry like 0x81; 0x88 AT
    responses and 0x83 I/O samples are counted by type and shown in the station's HUD."""
    from groundstation._hud import link_lines
    from groundstation._link import RobotLink

    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    adapter = _start(
        ["xbee", "--serial", os.ttyname(slave), "--api-mode", "1", "--listen", endpoint]
    )

    def drain() -> None:  # the adapter's setpoints: keep its line from filling up
        with contextlib.suppress(BlockingIOError):
            while os.read(master, 4096):
                pass

    try:
        with open_session(operator_side_config(connect=endpoint)) as session:
            states: list[RobotState] = []
            links: list[LinkStats] = []
            session.declare_subscriber(
                TOPICS.state, lambda s: states.append(decode(s.payload.to_bytes(), RobotState))
            )
            session.declare_subscriber(
                TOPICS.link, lambda s: links.append(decode(s.payload.to_bytes(), LinkStats))
            )
            station_link = RobotLink(session, "salto")
            deadline = time.monotonic() + 15
            while not links:  # the adapter is up and we hear it
                assert time.monotonic() < deadline and adapter.poll() is None, "no link stats"
                drain()
                time.sleep(0.05)
            at_response = _api_frame(bytes([0x88, 0x01, 0x4D, 0x59, 0x00, 0xFF, 0xFE]))  # MY?
            io_sample = _api_frame(bytes([0x83, 0x56, 0x78, 0x24, 0x00, 0x01, 0x00, 0x01, 0, 1]))
            os.write(master, at_response * 3 + io_sample)
            for seq in range(1, 6):
                # 0x80: API id, 64-bit source 0013A200 40A1B2C3, RSSI 0x2D (-45 dBm), options 0
                src64 = bytes([0x00, 0x13, 0xA2, 0x00, 0x40, 0xA1, 0xB2, 0xC3])
                rx64 = _api_frame(
                    bytes([0x80]) + src64 + bytes([0x2D, 0x00]) + _telemetry_payload(seq)
                )
                os.write(master, rx64)
                time.sleep(0.02)

            def counted() -> bool:
                return bool(links) and links[-1].ignored_frames == 4 and len(states) == 5

            while not counted():
                assert time.monotonic() < deadline, (len(states), links[-1:])
                drain()
                time.sleep(0.05)
            # the robot's telemetry arrived as state, field for field
            st = states[-1]
            assert (st.x, st.z, st.vx, st.hops) == pytest.approx((1.234, 0.456, 0.5, 7))
            assert st.t == pytest.approx(12.5) and st.leg_length == pytest.approx(0.3)
            stats = links[-1]
            assert [(t.api_id, t.count) for t in stats.ignored_types] == [(0x88, 3), (0x83, 1)]
            assert stats.rssi_dbm == -45.0 and stats.checksum_errors == 0
            # and the station shows them
            while (
                station_link.status().radio is None
                or not station_link.status().radio.ignored_frames
            ):
                assert time.monotonic() < deadline, "link stats at the station"
                time.sleep(0.05)
            lines = link_lines(station_link.status(), None, None)
            assert "Ignored frames: 0x88 x3, 0x83 x1" in lines
            radio = next(line for line in lines if line.startswith("Radio:"))
            assert "RSSI -45 dBm" in radio
            station_link.close()
        assert adapter.poll() is None
    finally:
        adapter.terminate()
        _, err = adapter.communicate(timeout=10)
        os.close(master)
        os.close(slave)
    assert "Traceback" not in err, err


def test_hud_lists_the_most_frequent_ignored_types_and_sums_the_rest():
    from groundstation._hud import link_lines
    from groundstation._link import LinkStatus
    from robot_link.messages import FrameTypeCount

    stats = LinkStats(
        connected=True,
        alive=True,
        ignored_frames=12,
        ignored_types=(
            FrameTypeCount(api_id=0x88, count=5),
            FrameTypeCount(api_id=0x8A, count=3),
            FrameTypeCount(api_id=0x83, count=2),
            FrameTypeCount(api_id=0x82, count=1),
        ),
    )
    status = LinkStatus(True, 0.01, 100.0, 0, 0, stats)
    lines = link_lines(status, None, None)
    assert "Ignored frames: 0x88 x5, 0x8A x3, 0x83 x2, 0x82 x1, other types x1" in lines
    quiet = LinkStatus(True, 0.01, 100.0, 0, 0, LinkStats(connected=True, alive=True))
    assert not any(line.startswith("Ignored") for line in link_lines(quiet, None, None))
