"""Raibert-style hopping controller (first version), pure code.

Firmware-like inner loop (1 kHz) plus a per-hop Raibert decision, in the spirit of the
baseline controller of the thesis (``reference/salto1p_thesis.txt``):

* section 2.3 ("Foot Placement Accuracy"): the "optimal Raibert" baseline: touchdown leg angle
  from the horizontal velocity, foot offset ``x_f = v Ts/2 + K (v - v_des)`` (Raibert 1984,
  ref. [58]), with ``Ts`` the stance duration (0.06-0.07 s on Salto-1P, section 1.4: stance
  lasts about 70 ms).
* section 2.2 ("Physical experiments"): 1 kHz PD attitude loops drive the touchdown angles in
  flight; the leg is retracted to the touchdown length by a PD on the leg motor; touchdown is
  detected from the series-elastic spring deflection, takeoff when the deflection returns to
  zero or the leg reaches full extension.
* section 2.2 ("Simulation Model"): the tail (reaction wheel) is braked during stance so its
  angular momentum stays small.
* Thrust control: at touchdown the leg motor is sent to a push-off angle (Salto-1P's
  "leg retract/push-off" setpoints, docs/robot.md). The push-off angle
  above the touchdown angle is linear in the commanded takeoff ``v_tz`` (in the spirit of the
  launch relation eq. 4.19, ``q3c = 17 r_c + 18.5``) plus a per-hop integral on the measured
  liftoff vertical velocity error, so ``v_oz`` converges in a few hops. The leg itself is
  modelled in :mod:`onboard.leg_model`.

Sign conventions (shared with ``sim2d``): world x forward, z up, y left. ``pitch`` (theta) is
the rotation of the body about world +y (ZXY Euler pitch, thesis section 1.4). Positive pitch
tilts the body z axis (foot-to-head) toward +x, so the foot, which lies on the body -z axis
through the CG, moves BEHIND the CG: foot_x = x - l sin(pitch). Positive velocity therefore
needs a NEGATIVE touchdown pitch to place the foot ahead of the CG (compare eq. 2.1:
``f_theta ~ -0.2071 v_ix + 0.078 v_tx``). Torques are about +y as well (a positive tail torque
accelerates the chassis toward positive pitch).

No I/O, no numpy, no pymunk: the per-tick path uses ``math`` only. The controller consumes a
plain :class:`ControllerInput` (what the firmware would know) so that a real estimator (SHOVE,
chapter 3) can feed it later; in the first simulator version the velocity fields are the
simulator's true CG velocity (labelled as such by the caller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .leg_model import LegParams, motor_angle_at_rest
from .limits import COMMAND_LIMITS
from .phase import Phase


@dataclass(frozen=True)
class RaibertParams:
    """Controller parameters, SI units.

    Raibert foot placement (thesis section 2.3, ref. [58]) and firmware loop settings
    (section 2.2, "Physical experiments"). The model fields (``mass``, ``leg``) are the controller's
    belief about the robot, used by the thrust feedforward.
    """

    # --- Raibert foot placement: x_f = v Ts/2 + K (v - v_des) -------------------------------
    k_foot: float = 0.018
    """K, Raibert velocity feedback gain, s (m of foot offset per m/s of velocity error).
    0.018 matches the linear terms of eq. 2.1 (0.078 rad per m/s of v_tx at l = 0.2275 m) and
    is close to deadbeat in sim2d."""
    stance_time: float = 0.061
    """Ts, stance duration used for the neutral point, s. Used as an effective value: sim2d's
    contact lasts ~72 ms but 0.061 s makes the steady vx match the command (thesis baseline:
    Ts 0.06-0.07 s, looked up rather than measured, section 2.3)."""
    stance_time_blend: float = 0.0
    """Weight of each newly measured stance duration in the Ts estimate, 0..1 (0 = fixed Ts;
    canonical Raibert uses the last stance duration)."""
    td_angle_max: float = 0.35
    """Limit on the commanded touchdown pitch, rad."""

    # --- flight attitude PD on the tail (1 kHz) -----------------------------------------------
    kp_pitch: float = 0.25
    """Pitch PD proportional gain, N m / rad."""
    kd_pitch: float = 0.016
    """Pitch PD derivative gain, N m s / rad."""
    tail_torque_max: float = 0.045
    """Tail motor torque command limit, N m (Table 4.1 stall torque)."""
    kd_tail_brake: float = 1.5e-3
    """Stance tail brake on the relative wheel speed, N m s / rad (section 2.2)."""
    kp_stand: float = 0.6
    """Pitch PD gain used to try to balance when standing (hopping off), N m / rad."""
    kd_stand: float = 0.06
    """Pitch PD derivative gain when standing, N m s / rad."""

    # --- leg ------------------------------------------------------------------------------------
    leg: LegParams = field(default_factory=LegParams)
    """The controller's model of the leg transmission and spring."""
    td_leg_length: float = 0.2275
    """Leg length held in flight (touchdown length), m (operating length 0.2275)."""
    stand_leg_length: float = 0.170
    """Rest leg length when hopping stops (absorbs the bounce, then stands), m."""
    stand_max_speed: float = 0.1
    """Stopping: the robot keeps hopping toward vx = 0 until |vx| at touchdown is below this,
    m/s."""
    stand_damping: float = 0.03
    """Rest-length change per leg rate when standing, s (virtual leg damping)."""
    motor_angle_max: float = 84.0
    """Largest leg motor angle command, rad (motor side; the spring's safe twist)."""
    push_gain: float = 22.0
    """Push-off motor angle above the touchdown angle per m/s of commanded takeoff vz,
    rad/(m/s)."""
    push_loss_ratio: float = 0.68
    """Takeoff speed over touchdown speed with no push-off (the leg's losses), 1."""
    thrust_gain: float = 8.0
    """Per-hop integral gain on the liftoff vz error, rad of motor angle per m/s."""
    thrust_int_max: float = 30.0
    """Clamp of the thrust integral, rad (motor side)."""
    td_twist: float = 0.05
    """Spring twist that signals touchdown, rad (firmware: deflection above a threshold)."""
    lo_twist: float = 0.01
    """Spring twist below which the leg is unloaded (liftoff), rad."""
    lo_extension_margin: float = 0.002
    """Leg within this of ``leg_max`` counts as fully extended (liftoff), m."""
    min_flight_time: float = 0.20
    """Touchdown is ignored for this long after liftoff, s (firmware used 0.3 s)."""
    min_stance_time: float = 0.005
    """Liftoff is not accepted before this time into stance, s."""
    lo_sample_delay: float = 0.005
    """Liftoff velocity is sampled this long after liftoff and propagated back, s."""

    # --- controller's model of the robot (thrust feedforward) ---------------------------------
    mass: float = 0.111
    """Total robot mass m, kg (Table 4.1)."""
    gravity: float = 9.81
    """g, m/s^2."""

    # --- command limits and safety ---------------------------------------------------------
    vx_max: float = COMMAND_LIMITS.vx_max
    """Largest |commanded liftoff vx|, m/s."""
    vz_min: float = COMMAND_LIMITS.vz_min
    """Smallest commanded liftoff vz, m/s."""
    vz_max: float = COMMAND_LIMITS.vz_max
    """Largest commanded liftoff vz, m/s (thesis DFPHC grid: touchdown vz to -4.4 m/s)."""
    estop_pitch: float = math.radians(60.0)
    """|pitch| above which the firmware declares a fall and cuts the actuators, rad."""


def clamp_command(params: RaibertParams, vx: float, vz: float) -> tuple[float, float, bool]:
    """Clamp a commanded liftoff velocity to the robot's limits.

    Returns ``(vx, vz, clamped)``. Raises ``ValueError`` for NaN or infinite values.
    """
    vx = float(vx)
    vz = float(vz)
    if not (math.isfinite(vx) and math.isfinite(vz)):
        raise ValueError(f"velocity command must be finite numbers, got vx={vx!r}, vz={vz!r}")
    cvx = min(max(vx, -params.vx_max), params.vx_max)
    cvz = min(max(vz, params.vz_min), params.vz_max)
    return cvx, cvz, (cvx != vx or cvz != vz)


@dataclass(slots=True)
class ControllerInput:
    """What the firmware knows at one tick (mutable: the caller may reuse one instance).

    Attributes (SI units, sign conventions in the module docstring):
        t: time, s.
        pitch: estimated pitch theta, rad.
        pitch_rate: gyro pitch rate, rad/s.
        leg_length: CG-to-foot distance from the leg encoder, m.
        leg_rate: leg extension rate, m/s (positive extending).
        spring_twist: motor angle / G minus crank angle, rad (positive = loaded).
        motor_angle: leg motor encoder, motor side, rad.
        tail_rate: wheel speed relative to the chassis about +y, rad/s.
        vx: horizontal CG velocity estimate, m/s.
        vz: vertical CG velocity estimate, m/s.
    """

    t: float = 0.0
    pitch: float = 0.0
    pitch_rate: float = 0.0
    leg_length: float = 0.2275
    leg_rate: float = 0.0
    spring_twist: float = 0.0
    motor_angle: float = 0.0
    tail_rate: float = 0.0
    vx: float = 0.0
    vz: float = 0.0


@dataclass(slots=True)
class ControllerOutput:
    """Actuator commands for one tick (the controller reuses one instance: copy to keep).

    Attributes:
        tail_torque: tail motor torque on the chassis about +y, N m (the wheel gets the
            opposite torque).
        leg_motor_cmd: leg motor angle command, motor side, rad (the motor's PD follows it).
        leg_limp: True = leg motor unpowered (back-drivable).
        touchdown: True on the tick a touchdown was detected.
        liftoff: True on the tick a liftoff was detected.
    """

    tail_torque: float = 0.0
    leg_motor_cmd: float = 0.0
    leg_limp: bool = False
    touchdown: bool = False
    liftoff: bool = False


class RaibertController:
    """Phase machine flight -> stance -> flight with Raibert touchdown angles.

    Call :meth:`step` at the firmware rate (1 kHz). Public read-only state: ``phase``,
    ``hops`` (touchdowns counted while hopping), ``td_angle_cmd`` (current commanded touchdown
    pitch, rad), ``td_angle`` (pitch measured at the last touchdown, rad), ``last_vx_lo`` /
    ``last_vz_lo`` (liftoff velocity estimate of the last hop, m/s), ``stance_time_est`` (s),
    ``thrust_int`` (m).
    """

    def __init__(self, params: RaibertParams | None = None) -> None:
        self.params = params if params is not None else RaibertParams()
        self._q_td = motor_angle_at_rest(self.params.leg, self.params.td_leg_length)
        self.out = ControllerOutput(leg_motor_cmd=self._q_td)
        self.vx_cmd = 0.0
        self.vz_cmd = 3.0
        self.estop = False
        self.hopping = True
        self.thrust_int = 0.0
        self.reset()

    # --- commands ---------------------------------------------------------------------------
    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]:
        """Set the desired liftoff velocity (m/s); returns the clamped ``(vx, vz, clamped)``.

        A NaN/infinite value raises ``ValueError`` and leaves the previous command in force.
        """
        cvx, cvz, clamped = clamp_command(self.params, vx, vz)
        self.vx_cmd = cvx
        self.vz_cmd = cvz
        return cvx, cvz, clamped

    def set_estop(self, on: bool) -> None:
        """E-stop: tail torque zero and leg motor limp while set (latched by the caller)."""
        self.estop = bool(on)

    def set_hopping(self, on: bool) -> None:
        """False: no more push-off (the robot bounces down and tries to stand)."""
        self.hopping = bool(on)

    def reset(self) -> None:
        """Forget the phase state (after the robot was put back upright). Keeps commands."""
        p = self.params
        self.phase = Phase.FLIGHT
        self.hops = 0
        self.t_td = -math.inf
        self.t_lo = -math.inf
        self.td_angle_cmd = 0.0
        self.td_angle = math.nan
        self.last_vx_lo = math.nan
        self.last_vz_lo = math.nan
        self.last_stance_time = math.nan
        self.stance_time_est = p.stance_time
        self._standing = False
        self._lo_pending = False
        self._motor_cmd = self._q_td

    def _push(self, vz_td: float) -> None:
        p = self.params
        self._standing = False
        q = self.push_motor_angle(vz_td, self.vz_cmd) + self.thrust_int
        self._motor_cmd = min(max(q, 0.0), p.motor_angle_max)

    # --- thrust -------------------------------------------------------------------------------
    def push_motor_angle(self, vz_td: float, vz_des: float) -> float:
        """Feedforward push-off motor angle, rad (motor side).

        ``q = q_td + push_gain (vz_des - push_loss_ratio |vz_td|)``: the touchdown angle plus
        a term linear in the speed the push must add (cf. eq. 4.19's linear ``q3c(r_c)``).
        """
        p = self.params
        return self._q_td + p.push_gain * (vz_des - p.push_loss_ratio * abs(vz_td))

    def touchdown_angle(self, vx: float, vx_des: float) -> float:
        """Raibert touchdown pitch for horizontal velocity ``vx`` (m/s), rad.

        Foot offset ahead of the CG ``x_f = v Ts/2 + K (v - v_des)`` (section 2.3, [58]);
        pitch = -asin(x_f / l_td) (foot ahead <=> negative pitch), clamped to +-td_angle_max.
        """
        p = self.params
        xf = vx * 0.5 * self.stance_time_est + p.k_foot * (vx - vx_des)
        s = xf / p.td_leg_length
        s = min(max(s, -1.0), 1.0)
        ang = -math.asin(s)
        return min(max(ang, -p.td_angle_max), p.td_angle_max)

    # --- the 1 kHz tick ---------------------------------------------------------------------
    def step(self, inp: ControllerInput) -> ControllerOutput:
        """One firmware tick. Returns the (reused) output object."""
        p = self.params
        out = self.out
        out.touchdown = False
        out.liftoff = False
        t = inp.t
        pitch = inp.pitch

        if self.phase == Phase.FALLEN or abs(pitch) > p.estop_pitch:
            self.phase = Phase.FALLEN
            out.tail_torque = 0.0
            out.leg_limp = True
            out.leg_motor_cmd = inp.motor_angle
            return out
        if self.estop:
            self.phase = Phase.IDLE
            self._lo_pending = False
            out.tail_torque = 0.0
            out.leg_limp = True
            out.leg_motor_cmd = inp.motor_angle
            self._motor_cmd = self._q_td
            return out
        out.leg_limp = False
        if self.phase == Phase.IDLE:
            # leaving e-stop: wait in "flight" until the spring shows a load
            self.phase = Phase.FLIGHT
            self.t_lo = t - p.min_flight_time

        if self.phase == Phase.FLIGHT:
            if self._lo_pending and t - self.t_lo >= p.lo_sample_delay:
                self._lo_pending = False
                dt = t - self.t_lo
                self.last_vx_lo = inp.vx
                self.last_vz_lo = inp.vz + p.gravity * dt
                if self.hopping and self.hops >= 2:
                    # (not after the first stance: it started from a drop, not a hop)
                    ti = self.thrust_int + p.thrust_gain * (self.vz_cmd - self.last_vz_lo)
                    self.thrust_int = min(max(ti, -p.thrust_int_max), p.thrust_int_max)
            if t - self.t_lo >= p.min_flight_time and inp.spring_twist > p.td_twist:
                self.phase = Phase.STANCE
                self.t_td = t
                self.hops += 1
                self.td_angle = pitch
                self._standing = False
                self._lo_pending = False
                out.touchdown = True
                if self.hopping or abs(inp.vx) > p.stand_max_speed:
                    # (stopping: keep hopping toward vx = 0 until slow enough to stand)
                    self._push(inp.vz)
                else:
                    self._standing = True
            else:
                ang = self.touchdown_angle(inp.vx, self.vx_cmd if self.hopping else 0.0)
                self.td_angle_cmd = ang
                tau = p.kp_pitch * (ang - pitch) - p.kd_pitch * inp.pitch_rate
                out.tail_torque = min(max(tau, -p.tail_torque_max), p.tail_torque_max)
                out.leg_motor_cmd = self._q_td
                return out

        # stance
        ts = t - self.t_td
        if self._standing and self.hopping:
            # standing and asked to hop again: push off from here
            self._push(0.0)
        elif (
            not self._standing
            and ts >= p.min_stance_time
            and (
                inp.leg_length >= p.leg.leg_max - p.lo_extension_margin
                or (inp.spring_twist < p.lo_twist and inp.leg_rate > 0.0)
            )
        ):
            self.phase = Phase.FLIGHT
            self.t_lo = t
            self._lo_pending = True
            self.last_stance_time = ts
            b = p.stance_time_blend
            self.stance_time_est = (1.0 - b) * self.stance_time_est + b * ts
            out.liftoff = True
            out.leg_motor_cmd = self._q_td
            out.tail_torque = 0.0
            return out

        if not self._standing:
            tau = p.kd_tail_brake * inp.tail_rate
        else:
            tau = p.kp_stand * (0.0 - pitch) - p.kd_stand * inp.pitch_rate
        out.tail_torque = min(max(tau, -p.tail_torque_max), p.tail_torque_max)
        if self._standing:
            # impedance: lower the rest length while extending, raise it while compressing
            rest = p.stand_leg_length - p.stand_damping * inp.leg_rate
            out.leg_motor_cmd = motor_angle_at_rest(p.leg, rest)
        else:
            out.leg_motor_cmd = self._motor_cmd
        return out
