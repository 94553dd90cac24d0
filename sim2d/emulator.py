"""``hopper emulate``: the simulated robot behind a serial line, as the real one would be.

sim2d physics and the onboard firmware (its brain replaced by the radio's SETPOINTS, with the
robot's own watchdog) run in real time; the serial side plays the ground's XBee module, the air
and the robot's radio: it unwraps the ground's Transmit Requests, answers Transmit Status,
and sends TELEMETRY (125 Hz), STANCE_EVENTs and MODE_ACKs in Receive Packets (or COBS packets
in transparent mode). What it writes is paced to the line rate (baud / 10 bytes/s): a pty has
no baud rate. ``--loss``, ``--bitflip`` and ``--latency`` make the air worse. It also
publishes Truth on Zenoh so tests can judge the robot.
"""

from __future__ import annotations

import collections
import math
import os
import random
import sys
import threading
import time
import tty
from dataclasses import dataclass

from onboard import FirmwareParams, OnboardController
from onboard.remote import SetpointBrain
from robot_link import Mode, ModeRequest, Topics, Truth, encode
from robot_link.radio import (
    MODE,
    MODE_ACK,
    SETPOINTS,
    STANCE_EVENT,
    TELEMETRY,
    Framing,
    Pacer,
    RadioError,
    decode_radio,
    encode_radio,
    serial_error_reason,
)

__all__ = ["EmulateOptions", "Emulator", "run_emulate"]


class _Air:
    """Loss, bit flips and latency on what crosses the air, seeded."""

    def __init__(self, loss: float, bitflip: float, latency_s: float, seed: int) -> None:
        self.loss, self.bitflip, self.latency = loss, bitflip, latency_s
        self.rng = random.Random(seed)

    def damage(self, data: bytes) -> bytes | None:
        if self.loss and self.rng.random() < self.loss:
            return None
        if self.bitflip:
            b = bytearray(data)
            for i in range(len(b)):
                if self.rng.random() < self.bitflip:
                    b[i] ^= 1 << self.rng.randrange(8)
            data = bytes(b)
        return data


class Emulator:
    """One emulated robot on a serial file descriptor (a pty master or a port)."""

    def __init__(
        self,
        fd: int,
        *,
        baud: int = 57600,
        api_mode: str = "2",
        legacy: bool = True,
        seed: int = 0,
        scenario: str = "flat",
        air: _Air | None = None,
        truth_pub=None,
        telemetry_hz: float = 125.0,
    ) -> None:
        from sim2d import Simulation

        self.fd = fd
        self.framing = Framing(api_mode, "module", legacy=legacy)
        self.pacer = Pacer(baud)
        self.air = air or _Air(0.0, 0.0, 0.0, seed)
        self.brain = SetpointBrain()
        self.ctl = OnboardController(FirmwareParams(mocap=False), self.brain)
        self.sim = Simulation(scenario=scenario, seed=seed, controller=self.ctl)
        self.truth_pub = truth_pub
        self.telemetry_hz = telemetry_hz
        # short: a full line drops the oldest telemetry instead of delaying all of it
        self._out: collections.deque[bytes] = collections.deque(maxlen=8)
        self._delayed: collections.deque[tuple[float, bytes]] = collections.deque()
        self._stop = threading.Event()
        self._seq = {"tel": 0, "ev": 0, "truth": 0}
        self.mode = Mode.HOP
        self.estop = False
        self._mode_applied: int | None = None
        """The newest MODE seq applied (MODE requests apply in seq order)."""
        self._mode_answer: dict | None = None
        """The MODE_ACK of that request, sent again for a duplicate."""
        self.stale_modes = 0
        """MODE requests refused for being older than the newest applied."""
        self.bad_payloads = 0
        self.dropped_out = 0
        self.read_error: str | None = None

    # --- serial I/O --------------------------------------------------------------------------
    def _send(self, payload: bytes) -> None:
        wire = self.framing.wrap(payload)
        if len(self._out) == self._out.maxlen:
            self.dropped_out += 1  # the paced line is full: the oldest waiting message goes
        self._out.append(wire)

    def _pump_out(self, now: float) -> None:
        while self._out and self.pacer.allow(len(self._out[0]), now):
            wire = self.air.damage(self._out.popleft())
            if wire is None:
                continue
            if self.air.latency:
                self._delayed.append((now + self.air.latency, wire))
            else:
                self._write(wire)
        while self._delayed and self._delayed[0][0] <= now:
            self._write(self._delayed.popleft()[1])

    def _write(self, data: bytes) -> None:
        try:
            n = os.write(self.fd, data)
        except BlockingIOError:  # the line's buffer is full: this frame is lost on the air
            self.dropped_out += 1
            return
        except OSError as exc:  # the other end went away: keep the robot running
            self._line_error(exc)
            return
        self.framing.sent(n)

    def _line_error(self, exc: OSError | None) -> None:
        """Say once when the serial line starts failing (or fails differently), and once when
        bytes arrive again (``exc`` None)."""
        text = None if exc is None else serial_error_reason(exc)
        if text == self.read_error:
            return
        if text is not None:
            print(f"hopper emulate: serial line error: {text}", file=sys.stderr, flush=True)
        elif self.read_error is not None:
            print("hopper emulate: serial line working again", file=sys.stderr, flush=True)
        self.read_error = text

    def _pump_in(self) -> None:
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            self._line_error(exc)
            return
        if data and self.read_error is not None:
            self._line_error(None)
        data = self.air.damage(data) if data else data
        if not data:
            return
        for payload, frame_id in self.framing.unwrap(data):
            if frame_id is not None:
                self._out.append(self.framing.transmit_status(frame_id, True))
            try:
                msg, fields = decode_radio(payload)
            except RadioError as exc:
                self.bad_payloads += 1
                print(f"emulate: dropped a bad payload: {exc}", file=sys.stderr, flush=True)
                continue
            if msg is SETPOINTS:
                self.brain.on_setpoints(fields, self.sim.t)
            elif msg is MODE:
                self._on_mode(fields)

    def _on_mode(self, fields: dict) -> None:
        """A MODE request, applied in seq order: a duplicate of the newest applied (a retry
        whose answer was lost) is answered again, not applied again; an older one is refused,
        so a retried clear arriving after a later E-stop never unlatches it. An E-stop is
        applied whatever its seq."""
        seq, req = int(fields["seq"]), int(fields["request"])
        last = self._mode_applied
        ahead = 1 if last is None else (seq - last) % 65536
        if ahead == 0 and self._mode_answer is not None:
            self._send(encode_radio(MODE_ACK, self._mode_answer))
            return
        if not 0 < ahead < 32768 and req != ModeRequest.ESTOP:
            self.stale_modes += 1
            ack = {"seq": seq, "accepted": 0, "mode": int(self.mode), "applied_seq": last}
            self._send(encode_radio(MODE_ACK, ack))
            return
        if 0 < ahead < 32768:
            self._mode_applied = seq
        accepted = True
        if req == ModeRequest.ESTOP:
            self.estop = True
            self.mode = Mode.ESTOP
        elif req == ModeRequest.CLEAR_ESTOP:
            self.estop = False
            self.mode = Mode.IDLE
        elif self.estop:
            accepted = False
        elif req == ModeRequest.STAND:
            self.mode = Mode.STAND
        elif req == ModeRequest.LAND:
            self.mode = Mode.LAND
            self.ctl.set_landing(True)
        elif req == ModeRequest.HOP:
            self.mode = Mode.HOP
            if self.sim.fallen:
                self.sim.reset(x=self.sim.truth().x)  # the handler picks it up
        else:
            accepted = False
        self.ctl.set_estop(self.estop)
        applied = self._mode_applied if self._mode_applied is not None else seq
        ack = {"seq": seq, "accepted": int(accepted), "mode": int(self.mode)}
        ack["applied_seq"] = applied
        if applied == seq:
            self._mode_answer = ack
        self._send(encode_radio(MODE_ACK, ack))

    # --- the robot ---------------------------------------------------------------------------
    def step_robot(self, period: float = 0.008) -> None:
        """The robot's part of one loop step: its watchdog, then ``period`` s of physics and
        firmware (no serial line: ``hopper experiment watchdog-landing`` drives this)."""
        self._apply_watchdog()
        self.sim.step(period)

    def _apply_watchdog(self) -> None:
        state = self.brain.state(self.sim.t)
        if state == "stop":
            # no setpoints for long: land balanced (eq. 4.12), whatever the speed, at the end
            # of this flight if the stop came before its apex or in stance, else of the next
            # (the firmware latches a landing asked in a descent until the liftoff)
            c = self.ctl
            if not (c.landing or c.landing_pending or c.standing):
                c.set_landing(True)
            return self._apply_correction()
        hopping = (self.brain.mode_hop or state == "hold") and self.mode is Mode.HOP
        if hopping != self.ctl.hopping or (hopping and self.ctl.landing):
            self.ctl.set_hopping(hopping)
        self._apply_correction()

    def _apply_correction(self) -> None:
        if self.brain.pending_correction:
            self.ctl.apply_correction(self.brain.pending_correction)
            self.brain.pending_correction = 0.0

    def _telemetry(self) -> None:
        for msg, fields in self.robot_messages():
            self._send(encode_radio(msg, fields, saturate=True))

    def robot_messages(self) -> list[tuple[object, dict]]:
        """What the robot's radio sends now, as (message, fields) before encoding: one
        TELEMETRY, then a STANCE_EVENT per touchdown or liftoff since the last call."""
        c, t = self.ctl, self.sim.t
        state = self.brain.state(t)
        flags = int(self.estop) | (int(state == "fresh") << 1) | (int(state == "hold") << 2)
        self._seq["tel"] += 1
        tail = self.sim.truth().tail_angle
        fields = {
            "seq": self._seq["tel"] % 65536,
            "t": t,
            "mode": int(self.mode),
            "phase": int(c.phase),
            "flags": flags,
            "x": c.x,
            "z": c.z,
            "pitch": c.pitch,
            "pitch_rate": c.pitch_rate,
            "vx": c.vx,
            "vz": c.vz,
            "leg_length": c.leg_length,
            "tail_angle": math.remainder(tail, 2 * math.pi),
            "hops": c.hops % 65536,
            "setpoint_seq": self.brain.seq,
        }
        out: list[tuple[object, dict]] = [(TELEMETRY, fields)]
        for kind, t_ev in c.pop_events():
            self._seq["ev"] += 1
            ev = {
                "seq": self._seq["ev"] % 65536,
                "kind": 1 if kind == "touchdown" else 2,
                "hop": c.hops % 65536,
                "t": t_ev,
                "foot_x": c.foot[0],
                "foot_z": c.foot[1],
                "vx_lo": c.v_lo[0] if kind == "liftoff" else 0.0,
                "vz_lo": c.v_lo[1] if kind == "liftoff" else 0.0,
                "pitch_td": c.pitch_td,
                "td_pitch_cmd": c.brain.td_pitch_cmd,
            }
            out.append((STANCE_EVENT, ev))
        c.pop_hop_infos()
        return out

    def _publish_truth(self) -> None:
        if self.truth_pub is None:
            return
        tr = self.sim.truth()
        self._seq["truth"] += 1
        self.truth_pub.put(
            encode(
                Truth(
                    seq=self._seq["truth"],
                    t=tr.t,
                    x=tr.x,
                    z=tr.z,
                    pitch=tr.pitch,
                    pitch_rate=tr.pitch_rate,
                    vx=tr.vx,
                    vz=tr.vz,
                    leg_length=tr.leg_length,
                    tail_angle=tr.tail_angle,
                    foot_x=tr.foot_x,
                    foot_z=tr.foot_z,
                    in_stance=tr.in_stance,
                    fallen=tr.fallen,
                )
            )
        )

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration: float | None = None) -> None:
        """Real time: 8 ms steps, telemetry every step (125 Hz), truth every other."""
        os.set_blocking(self.fd, False)
        period = 0.008
        start_wall = time.perf_counter()
        start_sim = self.sim.t
        n = 0
        while not self._stop.is_set():
            if duration is not None and self.sim.t - start_sim >= duration:
                break
            self._pump_in()
            self.step_robot(period)
            n += 1
            for _ in range(max(1, round(self.telemetry_hz * period))):
                self._telemetry()
            if n % 2 == 0:
                self._publish_truth()
            self._pump_out(time.perf_counter())
            lag = (self.sim.t - start_sim) - (time.perf_counter() - start_wall)
            if lag > 0:
                # keep writing while we wait: the paced line drains in between
                end = time.perf_counter() + lag
                while time.perf_counter() < end:
                    self._pump_out(time.perf_counter())
                    self._stop.wait(min(0.002, max(0.0, end - time.perf_counter())))
            elif lag < -0.5:
                start_wall = time.perf_counter() - (self.sim.t - start_sim)


def _fail(text: str) -> int:
    print(f"hopper emulate: error: {text}", file=sys.stderr, flush=True)
    return 2


@dataclass(frozen=True, kw_only=True)
class EmulateOptions:
    """How ``hopper emulate`` runs (the command line builds it from its flags)."""

    pty: bool = False
    """Create a pty and print its path (else ``serial``)."""
    serial: str | None = None
    """A real serial port to play the robot on."""
    robot: str = "salto"
    """The robot's name (its Truth key)."""
    baud: int = 57600
    """Paced line rate, baud."""
    api_mode: str = "2"
    """XBee API mode "1", "2" or "transparent"."""
    frames: str = "16"
    """As for ``hopper xbee``."""
    scenario: str = "flat"
    """Terrain scenario."""
    seed: int = 0
    """Random seed (same seed, same run)."""
    loss: float = 0.0
    """Probability that a frame is lost on the air."""
    bitflip: float = 0.0
    """Probability that a frame gets a flipped bit."""
    latency: float = 0.0
    """Air latency, ms."""
    telemetry_hz: float = 125.0
    """TELEMETRY rate, Hz."""
    listen: str | None = None
    """Zenoh listen endpoint(s) of the Truth publisher (default tcp/127.0.0.1:7448)."""
    connect: str | None = None
    """Zenoh endpoint(s) to connect to."""
    zenoh_config: str | None = None
    """A full Zenoh JSON5 config file."""


def run_emulate(options: EmulateOptions) -> int:
    """Run the emulated robot until Ctrl-C or SIGTERM. Bad arguments (a serial port that
    does not open, an unknown scenario, a bad baud rate) give one ``hopper emulate: error:``
    line and exit status 2 before anything starts."""
    import serial

    from robot_link import open_session, robot_side_config
    from sim2d import SCENARIOS

    sys.setswitchinterval(0.0005)
    if options.scenario not in SCENARIOS:
        known = ", ".join(sorted(SCENARIOS))
        return _fail(f"unknown scenario {options.scenario!r}; known: {known}")
    try:
        serial.Serial().baudrate = options.baud
    except ValueError as exc:
        return _fail(f"--baud {options.baud}: {exc}")
    for name in ("loss", "bitflip"):
        if not 0.0 <= getattr(options, name) <= 1.0:
            return _fail(f"--{name} {getattr(options, name)} is not a probability in 0..1")
    if not options.latency >= 0.0:
        return _fail(f"--latency {options.latency} ms must be >= 0")
    if not options.telemetry_hz > 0.0:
        return _fail(f"--telemetry-hz {options.telemetry_hz} must be > 0")
    port = None
    if options.pty:
        master, slave = os.openpty()
        tty.setraw(slave)  # no line discipline: bytes pass as they are
        print(f"SERIAL {os.ttyname(slave)}", flush=True)
        fd = master
    else:
        try:
            port = serial.Serial(options.serial, options.baud, timeout=0)
        except (OSError, serial.SerialException) as exc:
            return _fail(f"serial port {options.serial}: {serial_error_reason(exc)}")
        fd = port.fileno()
    air = _Air(options.loss, options.bitflip, options.latency / 1000.0, options.seed + 99)
    # the adapter (`hopper xbee`) is the robot's Zenoh face; the emulator only adds Truth,
    # on its own endpoint (peers do not forward for each other: connect to both)
    cfg = robot_side_config(
        listen=options.listen or "tcp/127.0.0.1:7448",
        connect=options.connect,
        config_file=options.zenoh_config,
    )
    with open_session(cfg) as session:
        truth_pub = session.declare_publisher(Topics(options.robot).truth)
        emu = Emulator(
            fd,
            baud=options.baud,
            api_mode=options.api_mode,
            legacy=options.frames == "16",
            seed=options.seed,
            scenario=options.scenario,
            air=air,
            truth_pub=truth_pub,
            telemetry_hz=options.telemetry_hz,
        )
        print(
            f"Emulated robot {options.robot!r}: {options.baud} baud, api mode {options.api_mode}, "
            f"loss {options.loss}, bit flips {options.bitflip}, latency {options.latency} ms",
            flush=True,
        )
        try:
            emu.run()
        finally:
            truth_pub.undeclare()
            if port is not None:
                port.close()
    return 0
