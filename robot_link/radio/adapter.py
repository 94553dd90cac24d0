"""``hopper xbee``: the real robot's Zenoh face, over a serial XBee radio.

It exposes exactly the simulator's Zenoh API (state, hop, ack, lease, info, alive;
cmd/velocity, cmd/mode, cmd/footholds, cmd/lease: the pilot lease is kept here, in its
supervisor) plus ``link`` statistics, and runs the brain (per-hop planning, DFPHC,
SHOVE, footholds) on this side of the radio: TELEMETRY and STANCE_EVENTs come in, SETPOINTS go
out at 50 Hz, MODE commands are acknowledged and retried. The serial port disappearing (USB
unplugged) is survived: link lost is reported, the port is reopened, nothing restarts.

``--protocol salto1p`` speaks the original lab firmware instead: velocity mode as 0xA6 at
50 Hz, start 0x9A, stop 0xA0 sent three times, legacy 0x01 frames to ``--dest``; that firmware
streams no telemetry, and ``info`` says so.
"""

from __future__ import annotations

import collections
import contextlib
import secrets
import sys
import threading
import time
from dataclasses import dataclass

import serial

from onboard import Brain, BrainParams, Target
from onboard.remote import GroundPlanner
from robot_link import (
    FootholdPlan,
    HopEvent,
    LinkStats,
    Mode,
    ModeCommand,
    ModeRequest,
    Phase,
    RobotState,
    Topics,
)
from robot_link.messages import IGNORED_TYPES_SHOWN, FrameTypeCount
from robot_link.radio import _salto1p
from robot_link.radio._link import Framing
from robot_link.radio._payloads import (
    MODE,
    MODE_ACK,
    SETPOINTS,
    STANCE_EVENT,
    TELEMETRY,
    RadioError,
    decode_radio,
    encode_radio,
)
from robot_link.radio._serial import serial_error_reason, serial_open_problem
from robot_link.robot_side.core import CommandHandlers, RobotSide
from robot_link.robot_side.info import LeaseTiming, RobotInfo, limits_of
from robot_link.robot_side.lease import PilotLease
from robot_link.robot_side.supervisor import SafetyParams, Supervisor

__all__ = ["XBeeOptions", "SALTO1P_STOP_PERIOD_S", "SerialLink", "XBeeAdapter", "run_xbee"]

SALTO1P_STOP_PERIOD_S = 0.2
"""While latched, the salto1p stop (0xA0) goes out again this often, s (5 Hz)."""


class SerialLink:
    """A serial port that may be missing at the start and may disappear later (USB unplugged):
    a reader thread opens it, and retries every ``retry_s`` while it cannot; payloads go to a
    queue; writes fail softly and only bytes really written count as sent.

    What happens to the port is said on stderr, one line per change, never once per retry::

        hopper xbee: serial port /dev/ttyUSB0 not found; retrying every 0.5 s
        hopper xbee: serial port /dev/ttyUSB0 open
        hopper xbee: serial port /dev/ttyUSB0 lost (device disconnected?)
        hopper xbee: serial port /dev/ttyUSB0 reopened

    ``problem`` is why the port is not open right now ('' while it is), for the link stats."""

    def __init__(
        self,
        port: str,
        baud: int,
        framing: Framing,
        *,
        retry_s: float = 0.5,
        name: str = "hopper xbee",
    ):
        self.port, self.baud, self.framing, self.retry_s = port, baud, framing, retry_s
        self.name = name
        self.inbox: collections.deque[bytes] = collections.deque(maxlen=512)
        self.connected = False
        self.reopens = 0
        self.problem = f"serial port {port} not opened yet"
        self.last_error = ""
        self.unsent = 0
        """Payloads not written because the port was not open."""
        self._said = ""
        self._ser: serial.Serial | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="serial", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _say(self, text: str) -> None:
        print(f"{self.name}: {text}", file=sys.stderr, flush=True)

    def _open(self) -> None:
        # a write that cannot drain within 50 ms is dropped (counted), never a hang
        ser = serial.Serial(self.port, self.baud, timeout=0.02, write_timeout=0.05)
        with self._lock:
            self._ser = ser
        self.connected = True
        self.problem = ""

    def _close(self, why: str, *, quiet: bool = False) -> None:
        with self._lock:
            if self._ser is not None:
                with contextlib.suppress(OSError, serial.SerialException):
                    self._ser.close()
            self._ser = None
            was_connected, self.connected = self.connected, False
        self.last_error = why
        if was_connected:
            self.problem = f"serial port {self.port} lost ({why})"
            if not quiet:
                self._say(self.problem)
                self._said = ""  # the next problem opening it is news again

    def _try_open(self, opened_before: bool) -> bool:
        try:
            self._open()
        except (OSError, serial.SerialException, ValueError) as exc:
            problem = serial_open_problem(self.port, exc)
            self.problem = self.last_error = problem
            if problem != self._said:
                self._say(f"{problem}; retrying every {self.retry_s:g} s")
                self._said = problem
            return False
        if opened_before:
            self.reopens += 1
        self._say(f"serial port {self.port} {'reopened' if opened_before else 'open'}")
        self._said = ""
        return True

    def _run(self) -> None:
        opened_before = False
        while not self._stop.is_set():
            ser = self._ser
            if ser is None:
                if not self._try_open(opened_before):
                    self._stop.wait(self.retry_s)
                    continue
                opened_before = True
                continue
            try:
                data = ser.read(4096)
            except (OSError, serial.SerialException, TypeError, AttributeError) as exc:
                if not self._stop.is_set():
                    self._close(_read_error_text(exc))
                continue
            except Exception as exc:  # a bug guard: the link thread must not die silently
                self._say(f"serial reader failed: {exc!r}; reopening the port")
                self._close(repr(exc), quiet=True)
                self._stop.wait(self.retry_s)
                continue
            if data:
                for payload, _ in self.framing.unwrap(data):
                    self.inbox.append(payload)

    def write(self, payload: bytes) -> bool:
        """Write one payload; False (and nothing counted as sent) if it was not written."""
        wire = self.framing.wrap(payload)
        with self._lock:
            ser = self._ser
            if ser is None:
                self.unsent += 1
                return False
            try:
                n = ser.write(wire)
            except serial.SerialTimeoutException:
                self.framing.counters.dropped_out += 1
                return False
            except (OSError, serial.SerialException) as exc:
                err = _read_error_text(exc)
            else:
                self.framing.sent(len(wire) if n is None else n)
                return True
        self._close(err)
        return False

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._close("closed", quiet=True)


def _read_error_text(exc: BaseException) -> str:
    """pyserial's words for a port gone away, shortened."""
    text = str(exc)
    if "returned no data" in text:
        return "device disconnected?"
    return serial_error_reason(exc) if getattr(exc, "errno", None) else text


class XBeeAdapter:
    """The bridge: Zenoh on one side, the serial link on the other, the brain between."""

    def __init__(
        self,
        session,
        link: SerialLink,
        *,
        robot: str = "salto",
        protocol: str = "hopper",
        controller: str = "dfphc",
    ) -> None:
        self.topics = Topics(robot)
        self.link = link
        self.protocol = protocol
        self.robot = robot
        self.supervisor = Supervisor(
            SafetyParams(), lease=PilotLease(first_token=secrets.randbits(32))
        )
        self.planner = GroundPlanner(Brain(BrainParams(controller=controller)))
        self._session = session
        # The adapter's clock for Ack.t and LeaseState.t is its Unix time.
        self.side = RobotSide(
            session,
            robot,
            info=self.describe,
            publishes=("state", "hop", "link"),
            clock=time.time,
            name="xbee",
            supervisor=self.supervisor,
            commands=CommandHandlers(
                on_mode=self._on_mode,
                on_footholds=self._on_footholds,
                on_holder_change=self._drop_plan,
            ),
        )
        self.lease = self.side.lease
        self._stop = threading.Event()
        self._footholds: list[Target] = []
        self._holding: Target | None = None
        """The spot held while no velocity command comes (station-keeping), or None."""
        self._x_est: float | None = None
        """The robot's own estimate of its x from the last TELEMETRY, m."""
        self._pending_modes: dict[int, tuple[ModeCommand, float, int]] = {}
        """MODE commands awaiting the robot's MODE_ACK: seq -> (command, sent, tries)."""
        self._pending_req: dict[int, ModeRequest] = {}
        self._mode_seq = secrets.randbelow(65536)
        self._robot_applied: int | None = None
        """The newest MODE seq the robot says it applied (its MODE_ACKs)."""
        self._next_salto1p_stop = 0.0
        self._sent_at: dict[int, float] = {}
        self._echo_of: dict[int, int] = {}
        """Setpoints seq -> seq of the velocity command in force when they were sent."""
        self._cmd_seq = 0
        self.last_telemetry = -1e9
        self.last_tel_seq: int | None = None
        self.lost_frames = 0
        self.rtt_ms = 0.0
        self.bad_messages = 0
        self._last_td_t: float | None = None
        self._last_stance = (0.0, 0.0, 0.0, 0.0, 0.0)
        """The last liftoff's (vx_lo, vz_lo, vx_cmd, vz_cmd, stance time), for the next
        HopEvent: the radio's STANCE_EVENTs say these at liftoff, the HopEvent at touchdown."""
        self._rate = {"t": time.monotonic(), "frames": 0, "bytes_in": 0, "bytes_out": 0}
        self._rates = (0.0, 0.0, 0.0)
        self.robot_estop = False
        self.robot_mode = Mode.HOP

    # --- Zenoh ---------------------------------------------------------------------------------

    def describe(self) -> RobotInfo:
        """The robot description served on ``hopper/{robot}/info``."""
        p = self.supervisor.params
        hopper = self.protocol == "hopper"
        return RobotInfo(
            robot=self.robot,
            kind="xbee",
            protocol=self.protocol,
            planar=True,
            terrain=({"kind": "ground", "z": 0.0},),
            limits=limits_of(p),
            vz_nominal=p.vz_nominal,
            has_truth=False,
            lease=LeaseTiming.of(self.supervisor.lease.params),
            telemetry=hopper,
            footholds=hopper,
            estop_confirmed=hopper,
            notes="" if hopper else "salto1p firmware streams no telemetry: only commands go out",
        )

    def _next(self, name: str) -> int:
        return self.side.next_seq(name)

    def _on_footholds(self, plan: FootholdPlan) -> None:
        if not self.supervisor.authorize(plan):  # the lease holder's plans only
            return
        self._footholds = [Target(f.x, f.z, f.vz) for f in plan.footholds]
        if self.supervisor.mode is Mode.FOOTHOLDS:
            self.planner.brain.set_footholds(self._footholds)

    def _drop_plan(self) -> None:
        """A new pilot (or none): the old one's footholds are not followed."""
        self._footholds = []
        self._holding = None
        self.planner.brain.set_footholds([])

    def _ack(self, cmd: ModeCommand, accepted: bool, mode: Mode, reason: str) -> None:
        self._ack_fields(
            command_seq=cmd.seq, accepted=accepted, mode=mode, reason=reason, client=cmd.sender
        )

    def _ack_fields(self, **fields) -> None:
        self.side.ack(**fields)

    def _on_mode(self, cmd: ModeCommand, arrived: float) -> None:
        n = len(self._footholds) if self.protocol == "hopper" else 0
        previous = self.supervisor.mode
        decision = self.supervisor.on_mode(cmd, footholds=n)
        if not decision.accepted:
            self._ack(cmd, False, decision.mode, decision.reason)
            return
        if cmd.mode is ModeRequest.LEAP:
            # The radio has no leap message (a leap's plan runs on the robot, chapter 4):
            # refused here, before the ground planner stops hopping for a leap never sent.
            self.supervisor.mode = previous
            why = "leap refused: leaps need the robot-side planner, not in the radio protocol"
            self._ack(cmd, False, previous, why)
            return
        following = self.supervisor.mode is Mode.FOOTHOLDS
        self.planner.brain.set_footholds(self._footholds if following else [])
        self._holding = None
        self.planner.hopping = self.supervisor.mode in (Mode.HOP, Mode.FOOTHOLDS)
        if self.protocol == "salto1p":
            sent = self._salto1p_mode(cmd.mode)
            if cmd.mode is ModeRequest.ESTOP:
                self._next_salto1p_stop = time.monotonic() + SALTO1P_STOP_PERIOD_S
                note = " (E-stop sent; salto1p firmware cannot confirm; re-sent at 5 Hz)"
            else:
                note = " (salto1p: not acknowledged)"
            if not sent:
                note = f" (not sent: {self.link.problem})"
            self._ack(cmd, sent, decision.mode, decision.reason + note)
            return
        if cmd.mode is ModeRequest.ESTOP:
            self._cancel_pending("cancelled: a later e-stop was sent")
        # the robot's firmware holds the e-stop and the mode: ask it, acknowledge its answer
        radio_req = {ModeRequest.FOOTHOLDS: ModeRequest.HOP}.get(cmd.mode, cmd.mode)
        seq = self._new_mode_seq()
        self._pending_modes[seq] = (cmd, 0.0, 0)
        self._pending_req[seq] = radio_req
        self._radio_mode(seq, radio_req)

    def _new_mode_seq(self) -> int:
        """The next MODE seq: after this adapter's last and after the newest the robot says it
        applied (a restarted adapter must not send seqs the robot takes for old ones)."""
        base = self._mode_seq
        if self._robot_applied is not None and 0 < (self._robot_applied - base) % 65536 < 32768:
            base = self._robot_applied
        self._mode_seq = (base + 1) % 65536
        return self._mode_seq

    def _cancel_pending(self, why: str) -> None:
        """An E-stop goes out: no earlier request is retried after it (a clear's retry would
        otherwise reach the robot after the E-stop and unlatch it)."""
        for seq, (cmd, _, _) in list(self._pending_modes.items()):
            del self._pending_modes[seq]
            self._pending_req.pop(seq, None)
            self._ack(cmd, False, self.supervisor.mode, why)

    def _radio_mode(self, seq: int, req: ModeRequest) -> None:
        cmd, _, tries = self._pending_modes[seq]
        self._pending_modes[seq] = (cmd, time.monotonic(), tries + 1)
        self.link.write(encode_radio(MODE, {"seq": seq, "request": int(req)}))

    def _retry_modes(self) -> None:
        now = time.monotonic()
        for seq, (cmd, sent, tries) in list(self._pending_modes.items()):
            if now - sent < 0.1:
                continue
            if tries >= 5:
                del self._pending_modes[seq]
                self._pending_req.pop(seq, None)
                why = "the robot did not acknowledge (radio link down?)"
                if not self.link.connected:
                    why = f"not sent: {self.link.problem}"
                self._ack(cmd, False, self.supervisor.mode, why)
                continue
            self._radio_mode(seq, self._pending_req[seq])

    # --- radio -----------------------------------------------------------------------------
    def _handle_radio(self) -> None:
        while self.link.inbox:
            payload = self.link.inbox.popleft()
            try:
                msg, f = decode_radio(payload)
            except RadioError as exc:
                self._bad_radio(str(exc))
                continue
            if msg is TELEMETRY:
                self._on_telemetry(f)
            elif msg is STANCE_EVENT:
                self._on_stance_event(f)
            elif msg is MODE_ACK:
                self._on_mode_ack(f)

    def _on_mode_ack(self, f: dict) -> None:
        seq, applied = int(f["seq"]), int(f["applied_seq"])
        self._robot_applied = applied
        try:
            mode = Mode(int(f["mode"]))
        except ValueError:
            self._bad_radio(f"mode_ack: mode {int(f['mode'])} is not a robot_link.Mode")
            return
        self.robot_mode = mode
        stale = not f["accepted"] and 0 < (applied - seq) % 65536 < 32768
        if stale and seq in self._pending_modes:
            # the robot has applied newer seqs than this one (this adapter restarted): the
            # same request again under a seq after them
            cmd, _, _ = self._pending_modes.pop(seq)
            req = self._pending_req.pop(seq)
            new = self._new_mode_seq()
            self._pending_modes[new] = (cmd, 0.0, 0)
            self._pending_req[new] = req
            self._radio_mode(new, req)
            return
        pending = self._pending_modes.pop(seq, None)
        self._pending_req.pop(seq, None)
        if pending is not None:
            reason = "" if f["accepted"] else "refused by the robot"
            self._ack(pending[0], bool(f["accepted"]), mode, reason)

    def _bad_radio(self, why: str) -> None:
        """A payload that decoded but says what cannot be: counted, said, skipped."""
        self.bad_messages += 1
        print(f"hopper xbee: dropped a bad radio payload: {why}", file=sys.stderr, flush=True)

    def _on_telemetry(self, f: dict) -> None:
        try:
            phase = Phase(int(f["phase"]))
        except ValueError:
            self._bad_radio(f"telemetry: phase {int(f['phase'])} is not a robot_link.Phase")
            return
        now = time.monotonic()
        self.last_telemetry = now
        seq = int(f["seq"])
        if self.last_tel_seq is not None:
            gap = (seq - self.last_tel_seq) % 65536 - 1
            if 0 < gap < 1000:
                self.lost_frames += gap
        self.last_tel_seq = seq
        sent = self._sent_at.get(int(f["setpoint_seq"]))
        if sent is not None:
            self.rtt_ms = (now - sent) * 1e3
        self._cmd_seq = self._echo_of.get(int(f["setpoint_seq"]), self._cmd_seq)
        self.robot_estop = bool(int(f["flags"]) & 1)
        self.planner.on_telemetry(f)
        self._x_est = float(f["x"])
        brain = self.planner.brain
        sp = self.supervisor
        self.side.put(
            "state",
            RobotState(
                seq=self._next("state"),
                t=f["t"],
                mode=sp.mode if not self.robot_estop else Mode.ESTOP,
                phase=phase,
                x=f["x"],
                z=f["z"],
                pitch=f["pitch"],
                pitch_rate=f["pitch_rate"],
                vx=f["vx"],
                vz=f["vz"],
                leg_length=f["leg_length"],
                tail_angle=f["tail_angle"],
                cmd_vx=brain.vx_cmd,
                cmd_vz=brain.vz_cmd,
                clamped=self._clamped,
                estop=self.robot_estop,
                hops=int(f["hops"]),
                cmd_seq=self._cmd_seq,
                estop_epoch=sp.estop_epoch,
            ),
        )

    def _on_stance_event(self, f: dict) -> None:
        planned = self.planner.brain.planned  # what the stance ending now was asked
        self.planner.on_stance_event(f)
        if int(f["kind"]) == 2:  # liftoff: the HopEvent of the next touchdown reports it
            ts = f["t"] - self._last_td_t if self._last_td_t is not None else 0.0
            self._last_stance = (f["vx_lo"], f["vz_lo"], *planned, max(ts, 0.0))
            return
        if int(f["kind"]) != 1:
            return
        self._last_td_t = f["t"]
        vx_lo, vz_lo, vx_cmd, vz_cmd, stance_time = self._last_stance
        self._last_stance = (0.0, 0.0, 0.0, 0.0, 0.0)  # a lost liftoff event: zeros, not stale
        target = self.planner.arrived
        self.side.put(
            "hop",
            HopEvent(
                seq=self._next("hop"),
                t=f["t"],
                hop=int(f["hop"]),
                has_target=target is not None,
                target_x=target.x if target else 0.0,
                target_z=target.z if target else 0.0,
                foot_x=f["foot_x"],
                foot_z=f["foot_z"],
                error_x=f["foot_x"] - target.x if target else 0.0,
                td_angle_cmd=f["td_pitch_cmd"],
                td_angle=f["pitch_td"],
                shove_correction=self.planner.correction,
                vx_lo=vx_lo,
                vz_lo=vz_lo,
                vx_cmd=vx_cmd,
                vz_cmd=vz_cmd,
                stance_time=stance_time,
            ),
        )

    # --- salto1p ---------------------------------------------------------------------------
    def _salto1p_mode(self, req: ModeRequest) -> bool:
        """Send what the firmware knows for ``req``; False if nothing could be written."""
        if req in (ModeRequest.HOP, ModeRequest.FOOTHOLDS, ModeRequest.CLEAR_ESTOP):
            if req is ModeRequest.CLEAR_ESTOP:
                return True  # that firmware has no e-stop to clear: nothing to send
            return self.link.write(_salto1p.start_payload())
        # stop: never acknowledged by that firmware, so it is sent three times
        return sum(self.link.write(_salto1p.stop_payload()) for _ in range(3)) > 0

    # --- the loop ------------------------------------------------------------------------------
    _clamped = False

    def _send_setpoints(self) -> None:
        sp = self.side.setpoint()
        if self.supervisor.mode is not Mode.FOOTHOLDS:
            if self.protocol == "hopper" and self.supervisor.mode is Mode.HOP:
                self._keep_station(sp.fresh, sp.vz)
            _, _, clamped = self.planner.brain.set_velocity(sp.vx, sp.vz)
            self._clamped = sp.clamped or clamped
        if self.protocol == "salto1p":
            if self.supervisor.estop:
                # latched: no velocity goes out, and the stop again at 5 Hz (that firmware
                # cannot say whether it stopped) until the operator clears
                now = time.monotonic()
                if now >= self._next_salto1p_stop:
                    self.link.write(_salto1p.stop_payload())
                    self._next_salto1p_stop = now + SALTO1P_STOP_PERIOD_S
                return
            vx, vz = self.planner.brain.vx_cmd, self.planner.brain.vz_cmd
            self.link.write(_salto1p.velocity_payload(vx, 0.0, vz, 0.0))
            return
        mode = Mode.HOP if self.planner.hopping else Mode.STAND
        seq = self._next("setpoints") % 65536
        self._sent_at[seq] = time.monotonic()
        # the velocity command behind these setpoints: echoed in RobotState.cmd_seq once the
        # robot's telemetry says it applied them (the round trip includes the radio)
        self._echo_of[seq] = self.supervisor.echo_seq
        if len(self._sent_at) > 200:
            for k in sorted(self._sent_at)[:100]:
                self._sent_at.pop(k, None)
                self._echo_of.pop(k, None)
        self.link.write(
            encode_radio(SETPOINTS, self.planner.setpoints(seq, int(mode)), saturate=True)
        )

    def _keep_station(self, fresh: bool, vz: float) -> None:
        """Idle means station-keeping, as in ``hopper sim``: with no fresh velocity command the
        ground's brain aims every hop at the spot where commands stopped (the robot's own x
        estimate, the last foothold's height) instead of at vx = 0, which drifts ~1 cm/s."""
        if not fresh and self._holding is None and self._x_est is not None:
            self._holding = Target(self._x_est, self.planner.last_foot_z, vz)
            self.planner.brain.set_footholds([self._holding])
        elif fresh and self._holding is not None:
            self._holding = None
            self.planner.brain.set_footholds([])

    def _publish_link(self) -> None:
        c = self.link.framing.counters
        now = time.monotonic()
        r = self._rate
        dt = max(now - r["t"], 1e-6)
        rates = (
            (c.frames_in - r["frames"]) / dt,
            (c.bytes_in - r["bytes_in"]) / dt,
            (c.bytes_out - r["bytes_out"]) / dt,
        )
        self._rate = {
            "t": now,
            "frames": c.frames_in,
            "bytes_in": c.bytes_in,
            "bytes_out": c.bytes_out,
        }
        self._rates = rates
        ignored = sorted(c.ignored.items(), key=lambda kv: (-kv[1], kv[0]))
        self.side.put(
            "link",
            LinkStats(
                seq=self._next("link"),
                t=time.time(),
                connected=self.link.connected,
                alive=now - self.last_telemetry < 0.5,
                frames_per_s=rates[0],
                bytes_per_s=rates[1],
                tx_bytes_per_s=rates[2],
                checksum_errors=c.checksum_errors,
                lost_frames=self.lost_frames,
                rssi_dbm=c.rssi_dbm or 0.0,
                rtt_ms=self.rtt_ms,
                reopens=self.link.reopens,
                ignored_frames=min(c.ignored_total, 0xFFFFFFFF),
                ignored_types=tuple(
                    FrameTypeCount(api_id=k, count=min(n, 0xFFFFFFFF))
                    for k, n in ignored[:IGNORED_TYPES_SHOWN]
                ),
                serial_error="" if self.link.connected else self.link.problem[:255],
            ),
        )

    @property
    def alive(self) -> bool:
        return time.monotonic() - self.last_telemetry < 0.5

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration: float | None = None) -> None:
        t0 = time.monotonic()
        n = 0
        was_alive = False
        while not self._stop.is_set():
            if duration is not None and time.monotonic() - t0 >= duration:
                break
            self.side.drain()
            self.side.tick()
            self._handle_radio()
            self._retry_modes()
            if n % 2 == 0:
                self._send_setpoints()
            if n % 50 == 0:
                self._publish_link()
            alive = self.alive
            if alive != was_alive and self.protocol == "hopper":
                print(
                    f"hopper xbee: robot telemetry {'ALIVE' if alive else 'LOST'}",
                    file=sys.stderr,
                    flush=True,
                )
                was_alive = alive
            n += 1
            self._stop.wait(0.01)

    def close(self) -> None:
        self.side.close()


@dataclass(frozen=True, kw_only=True)
class XBeeOptions:
    """How ``hopper xbee`` runs (the command line builds it from its flags)."""

    serial: str
    """The XBee's serial port, e.g. /dev/ttyUSB0."""
    robot: str = "salto"
    """The robot's name, the {robot} of its keys."""
    baud: int = 57600
    """Line rate, baud."""
    api_mode: str = "2"
    """XBee API mode "1", "2" (escaped) or "transparent" (COBS packets)."""
    dest: str = "0xFFFE"
    """16-bit address of the robot's radio (legacy 0x01 frames)."""
    frames: str = "16"
    """"16": legacy 802.15.4 0x01/0x81 frames, "64": 0x10/0x90."""
    protocol: str = "hopper"
    """"hopper" (docs/protocol.md) or "salto1p" (the original lab firmware)."""
    controller: str = "dfphc"
    """The ground brain's velocity controller: "dfphc" or "raibert"."""
    listen: str | None = None
    """Zenoh listen endpoint(s), comma-separated (default tcp/127.0.0.1:7447)."""
    connect: str | None = None
    """Zenoh endpoint(s) to connect to (a router)."""
    zenoh_config: str | None = None
    """A full Zenoh JSON5 config file."""


def run_xbee(options: XBeeOptions) -> int:
    from robot_link import open_session, robot_side_config

    sys.setswitchinterval(0.0005)

    def fail(text: str) -> int:
        print(f"hopper xbee: error: {text}", file=sys.stderr, flush=True)
        return 2

    legacy = options.protocol == "salto1p" or options.frames == "16"
    if options.protocol == "salto1p" and options.api_mode == "transparent":
        return fail("--protocol salto1p needs API frames (--api-mode 1 or 2)")
    try:
        dest16 = int(options.dest, 0)
    except ValueError:
        dest16 = -1
    if not 0 <= dest16 <= 0xFFFF:
        return fail(f"--dest {options.dest!r} is not a 16-bit address (e.g. 0x0001, 0xFFFE)")
    try:
        serial.Serial().baudrate = options.baud
    except ValueError as exc:
        return fail(f"--baud {options.baud}: {exc}")
    framing = Framing(options.api_mode, "ground", dest16=dest16, legacy=legacy)
    link = SerialLink(options.serial, options.baud, framing)
    cfg = robot_side_config(
        listen=options.listen, connect=options.connect, config_file=options.zenoh_config
    )
    with open_session(cfg) as session:
        adapter = XBeeAdapter(
            session,
            link,
            robot=options.robot,
            protocol=options.protocol,
            controller=options.controller,
        )
        print(
            f"XBee adapter: robot {options.robot!r} on {options.serial} at {options.baud} baud, "
            f"api mode {options.api_mode}, protocol {options.protocol}, listening on "
            f"{options.listen or 'tcp/127.0.0.1:7447'}",
            flush=True,
        )
        link.start()
        try:
            adapter.run()
        finally:
            link.close()
            adapter.close()
    return 0
