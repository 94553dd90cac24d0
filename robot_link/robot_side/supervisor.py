"""Command handling and watchdogs of the brain (docs/architecture.md, "Safety rules").

Pure code: every time is passed in (Unix seconds for command ages, as commands carry their
sender's Unix time), nothing is read from a clock and nothing is sent. The process around it
(simulator node, XBee adapter) feeds commands in and applies what :class:`Supervisor` decides.

Rules:
* a velocity command older than ``SafetyParams.command_budget_s`` on arrival is dropped, and so
  is one sent before the newest accepted one (out of order);
* no fresh velocity command for ``SafetyParams.hold_timeout_s`` means hop in place (v = 0,
  nominal vz);
* commands outside the robot's limits are clamped and the clamp is reported;
* E-stop latches until an explicit CLEAR_ESTOP; while latched, every other mode request is
  refused (with a reason in the Ack);
* the pilot lease (:mod:`robot_link.robot_side.lease`): velocity, foothold and mode commands
  without the current lease token are dropped and counted; E-stop is accepted from anyone,
  clearing it needs the lease; when the holder changes (take, release, lapse) the command in
  force ends at once, so the no-command rules apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from robot_link.messages import (
    FootholdPlan,
    LeaseRequest,
    Mode,
    ModeCommand,
    ModeRequest,
    VelocityCommand,
)
from robot_link.robot_side.lease import LeaseDecision, PilotLease


@dataclass(frozen=True)
class SafetyParams:
    """Watchdog budgets and command limits."""

    command_budget_s: float = 0.3
    """Oldest acceptable velocity command on arrival, s (docs/architecture.md, "Safety rules")."""
    hold_timeout_s: float = 0.3
    """Without a fresh command for this long the robot hops in place, s."""
    vx_max: float = 1.5
    """Largest commanded liftoff |vx|, m/s (thesis 3.3 joystick limits are tighter at low vz)."""
    vz_min: float = 1.9
    """Smallest takeoff vertical velocity, m/s (thesis 4.3: leg push-off span 1.9-4.4 m/s)."""
    vz_max: float = 4.4
    """Largest takeoff vertical velocity, m/s."""
    vz_nominal: float = 3.0
    """Hop-in-place takeoff vertical velocity, m/s (apex ~0.46 m)."""


@dataclass(frozen=True)
class VelocitySetpoint:
    """The liftoff velocity in force after the watchdog and the clamp."""

    vx: float
    """m/s, world x."""
    vz: float
    """m/s, takeoff vertical velocity."""
    clamped: bool
    """The command in force was outside the limits (False once the watchdog takes over)."""
    fresh: bool
    """False when the watchdog replaced a missing or stale command with hop in place."""


@dataclass(frozen=True)
class ModeDecision:
    """What the supervisor did with a ModeCommand: the Ack's content."""

    accepted: bool
    mode: Mode
    reason: str
    unauthorized: bool = False
    """Refused because the command did not carry the current lease token."""


@dataclass
class Supervisor:
    """Velocity gate, E-stop latch and mode requests. State lives here; times come in."""

    params: SafetyParams = field(default_factory=SafetyParams)
    lease: PilotLease = field(default_factory=PilotLease)
    mode: Mode = Mode.HOP
    estop: bool = False
    dropped_stale: int = 0
    """Velocity commands dropped for being too old or out of order."""
    echo_seq: int = 0
    """Seq of the newest velocity command taken (RobotState.cmd_seq: the sender's round
    trip)."""
    _last_sent: float = -math.inf
    _last_arrival: float = -math.inf
    _vx: float = 0.0
    _vz: float | None = None
    _clamped: bool = False

    # -- the pilot lease ----------------------------------------------------------------------

    def on_lease(self, req: LeaseRequest, now: float, t_robot: float) -> LeaseDecision:
        """Apply a LeaseRequest that arrived at Unix time ``now`` (robot clock ``t_robot``)."""
        decision = self.lease.request(
            req.action, req.client, req.name, now_unix=now, now_robot=t_robot
        )
        if decision.changed:
            self._end_command()
        return decision

    def tick(self, now: float, t_robot: float) -> bool:
        """Let a silent holder's lease lapse; True if it lapsed now (publish the state)."""
        if self.lease.lapse(now, t_robot):
            self._end_command()
            return True
        return False

    def authorize(self, cmd: VelocityCommand | FootholdPlan | ModeCommand) -> bool:
        """Whether ``cmd`` carries the current lease token (E-stop needs none); a command that
        does not is counted in ``lease.rejected``."""
        if isinstance(cmd, ModeCommand) and cmd.mode is ModeRequest.ESTOP:
            return True
        return self.lease.authorize(cmd.lease, cmd.sender)

    def _end_command(self) -> None:
        """The holder changed: nothing the previous one sent stays in force, and the new one
        starts its own ordering (its clock may differ)."""
        self._last_arrival = -math.inf
        self._last_sent = -math.inf

    # -- commands -----------------------------------------------------------------------------

    def on_velocity(self, cmd: VelocityCommand, now: float) -> bool:
        """Take a velocity command that arrived at Unix time ``now``; False if dropped (no
        lease, stale or out of order)."""
        if not self.authorize(cmd):
            return False
        p = self.params
        age = now - cmd.t_sent
        if age > p.command_budget_s or cmd.t_sent < self._last_sent:
            self.dropped_stale += 1
            return False
        vx = min(max(cmd.vx, -p.vx_max), p.vx_max)
        vz = min(max(cmd.vz, p.vz_min), p.vz_max)
        self._clamped = vx != cmd.vx or vz != cmd.vz
        self._vx, self._vz = vx, vz
        self._last_sent = cmd.t_sent
        self._last_arrival = now
        self.echo_seq = cmd.seq
        return True

    def setpoint(self, now: float) -> VelocitySetpoint:
        """The velocity in force at Unix time ``now`` (hop in place when commands stop)."""
        p = self.params
        if now - self._last_arrival > p.hold_timeout_s or self._vz is None:
            return VelocitySetpoint(0.0, p.vz_nominal, clamped=False, fresh=False)
        return VelocitySetpoint(self._vx, self._vz, self._clamped, fresh=True)

    def on_mode(self, cmd: ModeCommand, *, footholds: int = 0) -> ModeDecision:
        """Apply a mode request; the result is what the Ack says. ``footholds``: how many
        footholds the latest FootholdPlan holds (FOOTHOLDS mode needs at least one)."""
        req = cmd.mode
        if req is ModeRequest.ESTOP:  # from anyone, lease or not
            self.estop = True
            self.mode = Mode.ESTOP
            return ModeDecision(True, self.mode, "e-stop latched")
        if not self.authorize(cmd):
            # the Ack's reason carries no time: a Unix "now" is not passed to mode requests
            who = self.lease.holder
            why = "nobody holds the lease" if who is None else f"piloted by {who.name}"
            return ModeDecision(False, self.mode, f"not the pilot: {why}", unauthorized=True)
        if req is ModeRequest.CLEAR_ESTOP:
            if not self.estop:
                return ModeDecision(True, self.mode, "no e-stop was latched")
            self.estop = False
            self.mode = Mode.IDLE
            return ModeDecision(True, self.mode, "e-stop cleared; robot idle")
        if self.estop:
            return ModeDecision(False, self.mode, "e-stop latched: clear it first")
        if req is ModeRequest.FOOTHOLDS:
            if footholds <= 0:
                return ModeDecision(False, self.mode, "no foothold plan received")
            self.mode = Mode.FOOTHOLDS
            return ModeDecision(True, self.mode, f"following {footholds} footholds")
        if req is ModeRequest.LEAP:
            if footholds <= 0:
                return ModeDecision(False, self.mode, "no foothold plan received: leap where?")
            self.mode = Mode.LEAP
            return ModeDecision(True, self.mode, "leaps to the first foothold, lands balanced")
        reasons = {
            ModeRequest.HOP: (Mode.HOP, ""),
            ModeRequest.STAND: (Mode.STAND, "stops hopping, then balances on the leg"),
            ModeRequest.LAND: (Mode.LAND, "lands balanced at the next touchdown (eq. 4.12)"),
        }
        if req not in reasons:
            return ModeDecision(False, self.mode, f"{req.name.lower()} not available")
        self.mode, reason = reasons[req]
        return ModeDecision(True, self.mode, reason)
