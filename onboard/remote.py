"""The brain across a radio: the firmware on the robot, the per-hop brain on the ground
(docs/architecture.md, "Two layers"; the lab ran its DFPHC offboard, thesis section 2.2). Pure code.

* :class:`SetpointBrain` sits in the robot's firmware where the brain would be and serves the
  latest SETPOINTS from the radio: touchdown pitch, push-off, SHOVE corrections (applied once
  each). Its watchdog: with no setpoints for ``hold_after_s`` the robot hops in place on its
  own (a local brain, velocity 0), and after ``stop_after_s`` it stops hopping and stands.
* :class:`GroundPlanner` runs the :class:`~onboard.brain.Brain` on the ground from
  the robot's TELEMETRY and STANCE_EVENTs and produces the SETPOINTS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .brain import Brain, BrainParams, Target

__all__ = ["GroundPlanner", "SetpointBrain", "WatchdogParams"]


@dataclass(frozen=True)
class WatchdogParams:
    """The robot's own radio watchdog (issue: no setpoints for 1 s -> hop in place, then stop)."""

    hold_after_s: float = 1.0
    """Without setpoints for this long the robot hops in place on its own, s."""
    stop_after_s: float = 3.0
    """Without setpoints for this long it stops hopping and lands balanced, s: in the flight
    under way if it is before its apex (or from the stance under way), else in the next
    (``OnboardController.set_landing`` latches it until the liftoff)."""
    hold_vz: float = 3.0
    """Takeoff vz of the watchdog's hop in place, m/s."""


class SetpointBrain:
    """The brain interface of :class:`~onboard.firmware.OnboardController`, served
    from radio setpoints, with a local hop-in-place brain as the watchdog's fallback."""

    def __init__(self, params: BrainParams | None = None, watchdog: WatchdogParams | None = None):
        self.local = Brain(params)
        self.params = self.local.params
        self.watchdog = watchdog if watchdog is not None else WatchdogParams()
        self.t_last = -math.inf
        """Robot time of the last setpoints, s."""
        self.seq = 0
        """seq of the last setpoints applied."""
        self.mode_hop = True
        self._td_pitch = 0.0
        self._push = 0.0
        self._corr_seq: int | None = None
        self.pending_correction = 0.0
        """A correction that arrived and is to be added to the estimate, rad."""
        self.last_correction = 0.0
        self.launched_toward: Target | None = None
        self.predicted_vi = (0.0, -3.0)
        self.now = 0.0

    # --- radio side ------------------------------------------------------------------------
    def on_setpoints(self, sp: dict, now: float) -> None:
        """Fresh SETPOINTS (decoded radio fields) at robot time ``now`` (s)."""
        self.t_last = now
        self.seq = int(sp["seq"])
        self.mode_hop = int(sp["mode"]) == 2  # robot_link.Mode.HOP
        self._td_pitch = float(sp["td_pitch"])
        self._push = float(sp["push"])
        cs = int(sp["correction_seq"])
        if self._corr_seq is not None and cs != self._corr_seq:
            self.pending_correction += float(sp["correction"])
            self.last_correction = float(sp["correction"])
        self._corr_seq = cs

    def state(self, now: float) -> str:
        """ "fresh", "hold" (hopping in place on its own) or "stop"."""
        self.now = now
        age = now - self.t_last
        if age <= self.watchdog.hold_after_s:
            return "fresh"
        return "hold" if age <= self.watchdog.stop_after_s else "stop"

    @property
    def fresh(self) -> bool:
        return self.now - self.t_last <= self.watchdog.hold_after_s

    # --- the brain interface the firmware calls ------------------------------------------------
    @property
    def vx_cmd(self) -> float:
        return 0.0

    @property
    def vz_cmd(self) -> float:
        return self.local.vz_cmd

    @property
    def td_pitch_cmd(self) -> float:
        return self._td_pitch if self.fresh else self.local.td_pitch_cmd

    def set_velocity(self, vx: float, vz: float) -> tuple[float, float, bool]:
        return self.local.set_velocity(vx, vz)

    def set_footholds(self, targets: list[Target]) -> None:
        """Footholds live in the ground's brain; the robot only follows setpoints."""

    @property
    def following_footholds(self) -> bool:
        return False

    def plan_flight(self, x, z, vx, vz, last_foot_z, hopping) -> float:
        if self.fresh:
            return self._td_pitch
        self.local.set_velocity(0.0, self.watchdog.hold_vz)  # hop in place on its own
        return self.local.plan_flight(x, z, vx, vz, last_foot_z, hopping)

    def predicted_touchdown(self, x, z, vx, vz, last_foot_z):
        return self.local.predicted_touchdown(x, z, vx, vz, last_foot_z)

    def touchdown_push(self) -> float:
        return self._push if self.fresh else self.local.touchdown_push()

    def on_touchdown(self) -> Target | None:
        return None

    def on_liftoff(self, v_lo, theta_td, *, first=False) -> float:
        return 0.0  # corrections come from the ground (pending_correction)


class GroundPlanner:
    """The brain on the ground: telemetry and stance events in, setpoints out."""

    LIFTOFF_WAIT_FRAMES = 5
    """Flight TELEMETRY frames to wait for a liftoff event before planning without it (40 ms
    at 125 Hz, a tenth of a flight)."""

    def __init__(self, brain: Brain | None = None) -> None:
        self.brain = brain if brain is not None else Brain()
        self.correction = 0.0
        self.correction_seq = 0
        self.last_foot_z = 0.0
        self.hopping = True
        self.first_liftoff = True
        self.arrived: Target | None = None
        """The target of the last touchdown's flight (for HopEvent)."""
        self.pitch_td_cmd = 0.0
        self._stance_open = False
        """A touchdown event came and its liftoff event not yet."""
        self._frames_waited = 0

    def on_telemetry(self, tel: dict) -> None:
        """Re-plan from a TELEMETRY frame (decoded fields) while the robot is in flight.

        Not before the liftoff's STANCE_EVENT: SHOVE (at the liftoff) compares the liftoff
        velocity with the takeoff velocity planned for the stance that just ended, and a plan
        for the next flight made from a first flight frame that overtook the event replaced
        it (the robot then drifted ~25 cm/s at vx = 0). A liftoff event lost on the air
        stops waiting after ``LIFTOFF_WAIT_FRAMES`` flight frames."""
        if int(tel["phase"]) == 1:  # robot_link.Phase.FLIGHT
            if self._stance_open:
                self._frames_waited += 1
                if self._frames_waited < self.LIFTOFF_WAIT_FRAMES:
                    return
                self._stance_open = False
            self.brain.plan_flight(
                tel["x"], tel["z"], tel["vx"], tel["vz"], self.last_foot_z, self.hopping
            )

    def on_stance_event(self, ev: dict) -> None:
        """Touchdown: sequence the footholds. Liftoff: SHOVE's correction (sent next)."""
        if int(ev["kind"]) == 1:
            self._stance_open, self._frames_waited = True, 0
            self.last_foot_z = ev["foot_z"]
            self.pitch_td_cmd = ev["td_pitch_cmd"]
            self.arrived = self.brain.on_touchdown()
            if self.hopping:
                # As the firmware does with a brain on board: the touchdown's push also
                # records the stance's impact for the wheel-speed model of the next flight.
                self.brain.touchdown_push()
        elif int(ev["kind"]) == 2:
            self._stance_open = False
            corr = self.brain.on_liftoff(
                (ev["vx_lo"], ev["vz_lo"]), ev["pitch_td"], first=self.first_liftoff
            )
            self.first_liftoff = False
            if corr != 0.0:
                self.correction = corr
                self.correction_seq = (self.correction_seq + 1) % 256

    def setpoints(self, seq: int, mode: int) -> dict:
        """SETPOINTS fields to send now (mode: robot_link.Mode value)."""
        return {
            "seq": seq % 65536,
            "mode": mode,
            "td_pitch": self.brain.td_pitch_cmd,
            # the push the robot will use at its coming touchdown; not touchdown_push(),
            # whose side effect (the stance record of the wheel-speed model) belongs to the
            # touchdown itself: called at every setpoint it fed the model its own output,
            # and a robot over the radio drifted ~25 cm/s at vx = 0 (1 cm/s on board)
            "push": self.brain.push_angle(*self.brain.predicted_vi),
            "correction": self.correction,
            "correction_seq": self.correction_seq,
        }
