"""Who commands the robot and what: the pilot's gamepad, keyboard or on-screen controls.

Every browser streams input frames (``_bridge``); only the pilot's (``_lease``: the browser
holding the robot's pilot lease) become velocity commands, carrying its lease token.
Sources, first that is active wins: gamepad with the deadman held, a held W/S key, the
on-screen Drive switch. Commands go out at once when they change (the latency the operator
feels) and at ``RESEND_HZ`` while unchanged (the robot holds a command 0.3 s); when the active
source goes away (deadman released, pad lost, tab hidden, key up, Drive off, lease handed to
another browser here, browser gone or silent for ``STALE_S``) one zero command goes out at
once, instead of leaving the robot on the old command until its own timeout (when the lease
goes to a client elsewhere, the robot itself ends the old pilot's command).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from groundstation._estop import EstopSender
from groundstation._gamepad import (
    DriveCommand,
    InputError,
    Limits,
    PadInterpreter,
    PadSettings,
    parse_frame,
)
from groundstation._lease import LeaseView
from groundstation._link import RobotLink
from robot_link import ModeCommand, ModeRequest, VelocityCommand

RESEND_HZ = 20.0
"""Unchanged commands per second: well inside the robot's 0.3 s hold timeout."""
STALE_S = 0.25
"""A browser whose last input frame is older than this no longer commands, s (gamepad.js
sends at 60 Hz while a pad is connected; a throttled or frozen tab stops)."""
CHANGE_EPS = 1e-3
"""Command changes below this (m/s, rad/s) wait for the periodic resend."""


@dataclass
class ClientInput:
    """One browser's input state, as the station last saw it."""

    pad: PadInterpreter = field(default_factory=PadInterpreter)
    frame_arrival: float = 0.0
    """time.monotonic() of the last input frame."""
    frame_command: DriveCommand | None = None
    """What the last frame asked for (None: nothing)."""
    armed: bool = True
    """False after this browser became the pilot until its input has been idle once (deadman
    and drive keys released): a pad held while taking control does not drive off at once."""
    onscreen: bool = False
    """The on-screen Drive switch is on."""
    onscreen_vx: float = 0.0
    """On-screen vx slider, m/s."""
    vz_nominal: float = 3.0
    """Takeoff vz slider: the hop height when no trigger is pressed, m/s."""
    plots_visible: bool = True
    """The page shows its plots (gamepad.js reports it in every frame)."""
    frames: int = 0
    bad_frames: int = 0
    last_error: str | None = None


class Driver:
    """Turns the pilot's input into velocity commands on ``link``; thread-safe."""

    def __init__(
        self,
        link: RobotLink,
        lease: LeaseView,
        *,
        send_mode: Callable[[int, ModeRequest], ModeCommand | None] | None = None,
        on_action: Callable[[int, str], None] | None = None,
    ) -> None:
        self.link = link
        self.lease = lease
        self._send_mode = send_mode or (lambda _cid, request: link.send_mode(request))
        self._on_action = on_action
        self.estop = EstopSender(lambda cid: self._send_mode(cid, ModeRequest.ESTOP))
        """The pressed E-stop, re-sent until the robot says it is latched."""
        self._lock = threading.RLock()
        self._clients: dict[int, ClientInput] = {}
        self._active: DriveCommand | None = None
        self._last_sent: DriveCommand | None = None
        self._last_send_time = 0.0
        self.commands_sent = 0
        self.last_command: VelocityCommand | None = None
        self.trace: Callable[[dict], None] | None = None
        """If set, called on every pilot frame with its hop timestamps (``hopper bench``)."""
        lease.on_change(self._lease_changed)

    # -- per-client state -----------------------------------------------------------------

    def client(self, client_id: int) -> ClientInput:
        with self._lock:
            return self._clients.setdefault(client_id, ClientInput())

    def forget(self, client_id: int) -> None:
        """A browser went away: it stops commanding (zero at once if it was)."""
        with self._lock:
            self._clients.pop(client_id, None)
            if self.lease.is_pilot(client_id):
                self._apply(None)

    def limits(self) -> Limits:
        return Limits.from_info(self.link.info)

    def set_settings(self, client_id: int, settings: PadSettings) -> None:
        with self._lock:
            self.client(client_id).pad.settings = settings

    def set_onscreen(self, client_id: int, on: bool, vx: float, vz_nominal: float) -> None:
        """The on-screen Drive switch and sliders of one browser changed."""
        with self._lock:
            c = self.client(client_id)
            c.onscreen, c.onscreen_vx, c.vz_nominal = on, vx, vz_nominal
            if self.lease.is_pilot(client_id):
                self._apply(self._command_of(c, time.monotonic()))

    # -- input ----------------------------------------------------------------------------

    def on_frame(self, client_id: int, raw: object) -> None:
        """One input frame (JSON) from a browser; raises InputError for a bad one (counted)."""
        now = time.monotonic()
        recv = time.time()
        with self._lock:
            c = self.client(client_id)
            try:
                frame = parse_frame(raw)
            except InputError as exc:
                c.bad_frames += 1
                c.last_error = str(exc)
                # A pad that reports garbage stops commanding now, not after STALE_S.
                c.frame_command = None
                if self.lease.is_pilot(client_id):
                    self._apply(self._command_of(c, now))
                raise
            c.frames += 1
            c.frame_arrival = now
            c.plots_visible = frame.plots and frame.visible
            c.frame_command, actions = c.pad.feed(frame, self.limits(), c.vz_nominal)
            if c.frame_command is None:
                c.armed = True
            elif not c.armed:
                c.frame_command = None
            pilot = self.lease.is_pilot(client_id)
            if pilot:
                sent = self.commands_sent
                self._apply(self._command_of(c, now))
                if self.trace is not None and frame.pad_ts is not None:
                    cmd = self.last_command if self.commands_sent != sent else None
                    self.trace(
                        {
                            "pad_ts": frame.pad_ts,
                            "recv": recv,
                            "seq": cmd.seq if cmd else None,
                            "t_sent": cmd.t_sent if cmd else None,
                        }
                    )
        for action in actions:
            # E-stop from anyone watching (one action, docs/architecture.md "Safety rules");
            # the rest pilot only.
            if action == "estop" or pilot:
                self.action(client_id, action)

    def action(self, client_id: int, action: str) -> None:
        """estop, clear_estop or hop (in place, without deadman) from a browser."""
        if action == "estop":
            with self._lock:
                # Driving resumes only by a new decision: Drive off, and a deadman held
                # through the E-stop must be released and pressed again.
                for c in self._clients.values():
                    c.onscreen = False
                    c.armed = c.frame_command is None
                    c.frame_command = None
                self._apply(None)
            if not self.link.read_only:  # a replay: nothing to stop, nothing would confirm
                self.estop.press(client_id)
        elif action == "clear_estop" and self.lease.is_pilot(client_id):
            self._send_mode(client_id, ModeRequest.CLEAR_ESTOP)
        elif action == "hop" and self.lease.is_pilot(client_id):
            self._send_mode(client_id, ModeRequest.HOP)
            with self._lock:
                c = self.client(client_id)
                self._send(DriveCommand(0.0, 0.0, c.vz_nominal, 0.0, "keyboard"))
        if self._on_action is not None:
            self._on_action(client_id, action)

    def _command_of(self, c: ClientInput, now: float) -> DriveCommand | None:
        if c.frame_command is not None and now - c.frame_arrival <= STALE_S:
            return c.frame_command
        if c.onscreen:
            lim = self.limits()
            vz = min(lim.vz_max, max(lim.vz_min, c.vz_nominal))
            return DriveCommand(c.onscreen_vx, 0.0, vz, 0.0, "screen")
        return None

    # -- output ---------------------------------------------------------------------------

    def tick(self) -> None:
        """Called by the station loop at >= RESEND_HZ: staleness, periodic resend, and the
        E-stop re-sent until the robot says it is latched."""
        link = self.link
        self.estop.tick(
            link.state,
            link.last_ack,
            telemetry=link.telemetry,
            state_arrival=link.state_arrival,
        )
        now = time.monotonic()
        with self._lock:
            pilot = self.lease.holder
            c = self._clients.get(pilot) if pilot is not None else None
            self._apply(self._command_of(c, now) if c is not None else None)

    @property
    def active(self) -> DriveCommand | None:
        """The command being held now (None: the robot hops in place on its own)."""
        return self._active

    def _lease_changed(self, old: int | None, new: int | None) -> None:
        # The new pilot starts from nothing held: whatever the old one was doing stops, and
        # its own pad or keys count only after they have been released once.
        with self._lock:
            if old is not None and old in self._clients:
                self._clients[old].onscreen = False
            if new is not None:
                c = self.client(new)
                c.armed = c.frame_command is None
                c.frame_command = None
                self._apply(None)  # a zero, with the new pilot's token
            else:
                # No browser here holds the lease: a command would be dropped (and counted) by
                # the robot, which ended the old pilot's command itself when the lease moved.
                self._active = None

    def _apply(self, cmd: DriveCommand | None) -> None:
        now = time.monotonic()
        if cmd is None:
            if self._active is not None:
                prev = self._active
                self._active = None
                self._send(DriveCommand(0.0, 0.0, prev.vz, 0.0, prev.source))
            return
        self._active = cmd
        last = self._last_sent
        changed = last is None or any(
            abs(a - b) > CHANGE_EPS
            for a, b in (
                (cmd.vx, last.vx),
                (cmd.vy, last.vy),
                (cmd.vz, last.vz),
                (cmd.yaw_rate, last.yaw_rate),
            )
        )
        if changed or now - self._last_send_time >= 1.0 / RESEND_HZ:
            self._send(cmd)

    def _send(self, cmd: DriveCommand) -> None:
        self.last_command = self.link.send_velocity(
            cmd.vx,
            cmd.vz,
            vy=cmd.vy,
            yaw_rate=cmd.yaw_rate,
            **self.lease.credentials(self.lease.holder),
        )
        self._last_sent = cmd
        self._last_send_time = time.monotonic()
        self.commands_sent += 1
