"""Command handling and watchdogs of the brain (docs/architecture.md, "Safety rules").

Pure code: every time is passed in, nothing is read from a clock and nothing is sent. ``now``
and ``arrived`` are the robot side's monotonic clock (every timeout is judged on it); a
command's age is its receive Unix time (``arrived_unix``, the robot side's Unix clock anchored
to its monotonic one) minus its ``t_sent`` minus the holder's clock offset, which the lease
measures from the holder's own requests. The process around it (simulator node, XBee adapter)
feeds commands in and applies what :class:`Supervisor` decides.

Rules:
* a velocity command older than ``SafetyParams.command_budget_s`` on arrival is dropped, and so
  is one sent before the newest accepted one (out of order) and one that claims to be sent
  more than ``SafetyParams.future_tolerance_s`` after it arrived (a negative age);
* no fresh velocity command for ``SafetyParams.hold_timeout_s`` means hop in place (v = 0,
  nominal vz);
* commands outside the robot's limits are clamped and the clamp is reported;
* E-stop latches until an explicit CLEAR_ESTOP; while latched, every other mode request is
  refused (with a reason in the Ack). Every E-stop request accepted, latched already or not,
  starts a new epoch (``estop_epoch``, reported in RobotState); a clear is honoured only if
  it names the current epoch, so a delayed, duplicated or retried clear never undoes a later
  E-stop;
* the pilot lease (:mod:`robot_link.robot_side.lease`): velocity, foothold and mode commands
  that are not the holder's (its token, signed with its grant's key, not replayed) are
  dropped and counted; E-stop is accepted from anyone,
  clearing it needs the lease; when the holder changes (take, release, lapse) the command in
  force ends at once (velocity, foothold plan and foothold mode), so the no-command rules
  apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from onboard.limits import COMMAND_LIMITS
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
    vx_max: float = COMMAND_LIMITS.vx_max
    """Largest commanded liftoff |vx|, m/s (thesis 3.3 joystick limits are tighter at low vz)."""
    vz_min: float = COMMAND_LIMITS.vz_min
    """Smallest takeoff vertical velocity, m/s (thesis 4.3: leg push-off span 1.9-4.4 m/s)."""
    vz_max: float = COMMAND_LIMITS.vz_max
    """Largest takeoff vertical velocity, m/s."""
    vz_nominal: float = 3.0
    """Hop-in-place takeoff vertical velocity, m/s (apex ~0.46 m)."""
    future_tolerance_s: float = 0.05
    """A command whose age (offset removed) is below minus this is dropped, s: the offset's
    jitter is the spread of one-way delays, well below it on a LAN or a radio."""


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
    dropped_future: int = 0
    """Velocity commands dropped for a negative age (sent after they arrived)."""
    estop_epoch: int = 0
    """How many E-stop requests were accepted since start: the latch a clear must name."""
    refused_clears: int = 0
    """Clears refused for naming an older epoch than the latch in force."""
    holder_changes: int = 0
    """Lease holder changes so far: the process drops the old holder's foothold plan when
    this moves."""
    echo_seq: int = 0
    """Seq of the newest velocity command taken (RobotState.cmd_seq: the sender's round
    trip)."""
    _last_sent: float = -math.inf
    _last_arrival: float = -math.inf
    _vx: float = 0.0
    _vz: float | None = None
    _clamped: bool = False

    # -- the pilot lease ----------------------------------------------------------------------

    def on_lease(
        self, req: LeaseRequest, now: float, now_unix: float, t_robot: float
    ) -> LeaseDecision:
        """Apply a LeaseRequest that arrived at monotonic ``now`` (Unix ``now_unix``, robot
        clock ``t_robot``)."""
        decision = self.lease.request(req, now=now, now_unix=now_unix, now_robot=t_robot)
        if decision.changed:
            self._end_command()
        return decision

    def tick(self, now: float, now_unix: float, t_robot: float) -> bool:
        """Let a silent holder's lease lapse; True if it lapsed now (publish the state)."""
        if self.lease.lapse(now, now_unix, t_robot):
            self._end_command()
            return True
        return False

    def authorize(self, cmd: VelocityCommand | FootholdPlan | ModeCommand) -> bool:
        """Whether ``cmd`` is the lease holder's (its token, signed with its grant's key, not
        a replay; E-stop needs none); one that is not is counted in ``lease.rejected``."""
        if isinstance(cmd, ModeCommand) and cmd.mode is ModeRequest.ESTOP:
            return True
        return self.lease.authorize(cmd)

    def _end_command(self) -> None:
        """The holder changed: nothing the previous one sent stays in force (its velocity,
        its foothold plan and foothold mode: the robot holds the spot), and the new one
        starts its own ordering (its clock may differ)."""
        self._last_arrival = -math.inf
        self._last_sent = -math.inf
        if self.mode is Mode.FOOTHOLDS:
            self.mode = Mode.HOP
        self.holder_changes += 1

    # -- commands -----------------------------------------------------------------------------

    def command_age(self, t_sent: float, arrived_unix: float) -> float:
        """A holder's command's age on arrival: receive Unix time minus ``t_sent`` minus the
        holder's clock offset (none measured yet: 0), s."""
        offset = self.lease.clock_offset
        return arrived_unix - t_sent - (offset if offset is not None else 0.0)

    def on_velocity(self, cmd: VelocityCommand, arrived: float, arrived_unix: float) -> bool:
        """Take a velocity command that arrived at monotonic ``arrived`` (Unix
        ``arrived_unix``); False if dropped (no lease, stale, from the future or out of
        order)."""
        if not self.authorize(cmd):
            return False
        p = self.params
        age = self.command_age(cmd.t_sent, arrived_unix)
        if age < -p.future_tolerance_s:
            self.dropped_future += 1
            return False
        if age > p.command_budget_s or cmd.t_sent < self._last_sent:
            self.dropped_stale += 1
            return False
        vx = min(max(cmd.vx, -p.vx_max), p.vx_max)
        vz = min(max(cmd.vz, p.vz_min), p.vz_max)
        self._clamped = vx != cmd.vx or vz != cmd.vz
        self._vx, self._vz = vx, vz
        self._last_sent = cmd.t_sent
        self._last_arrival = arrived
        self.echo_seq = cmd.seq
        return True

    def setpoint(self, now: float) -> VelocitySetpoint:
        """The velocity in force at monotonic ``now`` (hop in place when commands stop)."""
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
            self.estop_epoch = (self.estop_epoch + 1) & 0xFFFFFFFF
            return ModeDecision(True, self.mode, f"e-stop latched (epoch {self.estop_epoch})")
        if not self.authorize(cmd):
            # the Ack's reason carries no time: a Unix "now" is not passed to mode requests
            who = self.lease.holder
            why = "nobody holds the lease" if who is None else f"piloted by {who.name}"
            return ModeDecision(False, self.mode, f"not the pilot: {why}", unauthorized=True)
        if req is ModeRequest.CLEAR_ESTOP:
            if not self.estop:
                return ModeDecision(True, self.mode, "no e-stop was latched")
            if cmd.estop_epoch != self.estop_epoch:
                self.refused_clears += 1
                why = (
                    f"clear refused: it names e-stop epoch {cmd.estop_epoch}, the latch in "
                    f"force is epoch {self.estop_epoch} (a later e-stop)"
                )
                return ModeDecision(False, self.mode, why)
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
