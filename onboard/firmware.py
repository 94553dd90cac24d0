"""The onboard stack's fast layer ("firmware") with the brain inside: sensors in, actuator
commands and estimates out, one :meth:`OnboardController.step` per 1 kHz tick. Pure code.

What Salto-1P's microcontroller does (thesis sections 2.2 "Physical experiments" and 3.2;
docs/robot.md, "Onboard loop"):

* attitude: gyro integration at 500 Hz (:mod:`.attitude`), initial roll/pitch from the
  accelerometer at rest; SHOVE adds its correction right after liftoff;
* 1 kHz PD attitude control on the tail in flight toward the brain's touchdown pitch, tail
  brake in stance, the leaning controller of section 4.2 when standing, with the balance
  offset observer correcting the estimated vertical; e-stop (actuators off) beyond 60
  degrees;
* leg control: the motor holds the touchdown leg length in flight and goes to the brain's
  push-off angle at touchdown;
* touchdown when the spring twist exceeds a threshold at least ``lockout`` after liftoff;
  liftoff when the twist returns to ~0 while extending or the leg is fully extended;
* velocity: the stance observer (:mod:`.observer`) and the liftoff velocity; ballistic in flight;
  dead reckoning of the CG position (stance: from the foot position and the leg);
* ``mocap``: chapter 2's setup, where a ground station streams motion-capture position,
  velocity and attitude (:meth:`OnboardController.on_mocap`) in place of onboard estimation.

The roll and yaw channels of the 3D robot are :mod:`.firmware3d`'s, around this stack: it
feeds this firmware the ZXY Euler pitch rate (:func:`.attitude.roll_yaw_tick`), which on the
planar robot (roll = yaw = 0) is the gyro's rate about y.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from .attitude import attitude_from_accelerometer, gyro_bias_from_correction, median_departure
from .brain import Brain, BrainParams, Target
from .firmware_params import FirmwareParams
from .launch_landing import (
    LeapFlight,
    coupling_correction,
    launch_liftoff_time,
    launch_momentum_command,
    leap_flight,
    leap_plan,
    leg_angle_after_apex,
    touchdown_angle,
)
from .leaning import (
    LeaningGains,
    balance_offset_step,
    feedforward_gains,
    leaning_control,
    leaning_states,
    pole_placement_gains,
    tail_torque,
    toppling_time_constant,
    wheel_velocity_gain,
)
from .leg_model import leg_length_from_crank, motor_angle_at_rest
from .observer import StanceObserver, cg_velocity_from_leg
from .phase import Phase
from .raibert import ControllerOutput

__all__ = ["FirmwareParams", "HopInfo", "OnboardController", "landing_leg_angle", "plan_leap"]


def landing_leg_angle(fw: FirmwareParams, v_z: float) -> float:
    """Leg motor angle in a landing flight, rad: after apex eq. 4.20's where it is longer than
    the held touchdown length (the faster the fall, the longer the leg), up to full extension.
    Never shorter than the held length: pulling the leg in mid-flight (eq. 4.20 gives 25 rad at
    apex) rings the spring past the touchdown threshold."""
    q_td = motor_angle_at_rest(fw.leg, fw.td_leg_length)
    if v_z >= 0.0:
        return q_td
    q = leg_angle_after_apex(v_z, fw.land_leg_slope, fw.land_leg_offset)
    return min(max(q, q_td), motor_angle_at_rest(fw.leg, fw.leg.leg_max))


def plan_leap(
    fw: FirmwareParams,
    foot: tuple[float, float],
    target: tuple[float, float],
    v_zc: float,
    T: float = 0.07,
) -> tuple[float, float, LeapFlight]:
    """The leap this robot makes from the foot at ``foot`` to land it on ``target`` (x, z, m)
    with liftoff vz ``v_zc`` (m/s) and lean time scale ``T`` (s): eqs. 4.6-4.8 solved exactly
    (:func:`.launch_landing.leap_plan`) for its liftoff leg, its landing leg (eq. 4.20) and its
    touchdown angle (eq. 4.12). Returns (lean theta_c rad, scale a rad/s^2, the flight)."""

    def leg(v_z: float) -> float:
        return leg_length_from_crank(fw.leg, landing_leg_angle(fw, v_z) / fw.leg.gear_ratio)

    kw = dict(r_liftoff=fw.leap_liftoff_leg, r_touchdown=leg, touchdown_offset=fw.land_pitch_offset)
    v_xc, theta_c, a = leap_plan(*foot, *target, v_zc, T, fw.leaning, **kw)
    return theta_c, a, leap_flight(*foot, target[1], v_xc, v_zc, fw.leaning, **kw)


def _gains(pole: float) -> LeaningGains:
    """Leaning controller gains for a triple pole with the feedforward zeros on it."""
    return LeaningGains(
        *pole_placement_gains(pole, pole, pole), *feedforward_gains(pole, pole, pole)
    )


@dataclass(frozen=True)
class HopInfo:
    """What the onboard stack knows about one touchdown (for HopEvent).

    ``target``: the foothold the ending flight aimed at (None in velocity mode);
    ``td_pitch_cmd``, ``td_pitch_est`` (rad): commanded and estimated touchdown pitch;
    ``v_lo`` (m/s): estimated velocity at the previous liftoff; ``shove_correction`` (rad):
    the correction applied after that liftoff; ``foot_x``, ``foot_z`` (m): dead-reckoned foot;
    ``v_cmd`` (m/s): the takeoff velocity the brain planned for the previous stance;
    ``stance_time`` (s): that stance's touchdown-to-liftoff time (NaN before the first);
    ``attitude_error`` (rad): the error added to the motion-capture attitude in the flight
    that ended here (chapter 2's injected touchdown-angle noise; 0 without it).
    """

    hop: int
    target: Target | None
    td_pitch_cmd: float
    td_pitch_est: float
    v_lo: tuple[float, float]
    shove_correction: float
    foot_x: float
    foot_z: float
    v_cmd: tuple[float, float] = (math.nan, math.nan)
    stance_time: float = math.nan
    attitude_error: float = 0.0


class OnboardController:
    """Firmware + brain. ``step(reading)`` each tick with a sensor reading that has the fields
    of ``sim2d.SensorReading`` (t, gyro_y, accel_x, accel_z, crank_angle, motor_angle,
    spring_twist, tail_angle)."""

    input_kind = "sensors"
    """Tells the simulator to feed sensor readings, not true state."""

    def __init__(
        self,
        params: FirmwareParams | None = None,
        brain: Brain | BrainParams | object | None = None,
        *,
        rng: random.Random | None = None,
    ) -> None:
        self.fw = params if params is not None else FirmwareParams()
        self._rng = rng if rng is not None else random.Random(0)
        # a Brain, or anything with its interface (remote.SetpointBrain); else its params
        self.brain = brain if hasattr(brain, "plan_flight") else Brain(brain)
        self.out = ControllerOutput()
        self._q_td = motor_angle_at_rest(self.fw.leg, self.fw.td_leg_length)
        # zeros on the poles (eq. 4.5): M follows M_c exactly (pole-zero cancellation); the
        # poles switch with the leg (section 4.3: -12 crouched, -9 once extended)
        self._balance_gains = _gains(self.fw.balance_pole)
        self._balance_gains_extended = _gains(self.fw.balance_pole_extended)
        self.observer = StanceObserver(self.fw.observer)
        self.estop = False
        self.hopping = True
        self.landing = False
        self.landing_pending = False
        """A landing asked past a flight's apex, armed at the next liftoff (set_landing)."""
        self.attitude_offset = 0.0
        """Added to mocap attitude (chapter 2 experiments: touchdown-angle noise), rad."""
        self.hop_infos: list[HopInfo] = []
        self.events: deque[tuple[str, float]] = deque(maxlen=64)
        """("touchdown" | "liftoff", time) since the last pop_events(), for a radio link
        (bounded: nobody pops them in the plain simulator)."""
        self.reset()

    # --- the controller interface the simulator and node use -----------------------------
    @property
    def params(self) -> BrainParams:
        """Command limits live in the brain's parameters (vx_max, vz_min, vz_max)."""
        return self.brain.params

    @property
    def vx_cmd(self) -> float:
        return self.brain.vx_cmd

    @property
    def vz_cmd(self) -> float:
        return self.brain.vz_cmd

    @property
    def td_angle_cmd(self) -> float:
        return self.brain.td_pitch_cmd

    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]:
        """Velocity-command mode, m/s; returns the limited (vx, vz, clamped)."""
        return self.brain.set_velocity(vx, vz)

    def set_footholds(self, targets: list[Target]) -> None:
        """Follow these footholds (empty list: velocity mode); ends station-keeping."""
        self.holding = None
        self.brain.set_footholds(targets)

    def hold_position(self, vz: float) -> Target:
        """Station-keeping: hop onto the spot where the robot is now (its own estimate of the
        CG's x, the last foothold's height; takeoff vz ``vz``, m/s) until ``set_footholds``.

        A zero-velocity command drifts (each hop's small velocity error adds up: ~1 cm/s
        here); a foothold under the robot is held by the foot placement controller instead,
        as well as the estimate allows (motion capture: millimetres; dead reckoning drifts
        with it)."""
        self.holding = Target(self.x, self.foot[1], vz)
        self.brain.set_footholds([self.holding])
        return self.holding

    def set_estop(self, on: bool) -> None:
        self.estop = bool(on)

    def start_leap(self, a: float, T: float, push: float) -> bool:
        """Leap from standing (section 4.2): lean along the Fig. 4.4 trajectory (scale a rad/s^2,
        T s) under the leaning controller with its feedforward, start the leg motor ``push`` rad
        above the standing angle ``leap_push_lead`` before liftoff at 317 T / 36, then land
        balanced. Returns False (nothing done) unless standing."""
        if not (self.phase == Phase.STANCE and self._standing) or self.estop:
            return False
        self._fold_balance_offset()  # the observer stops just before the launch (section 4.2)
        if self.fw.leap_coupling_correction and a > 0.0:  # forward leaps, as the thesis
            q3c = motor_angle_at_rest(self.fw.leg, self.leg_length) + push
            theta_c = 9.0 * a * T * T / 8.0 + coupling_correction(1.0, q3c, self.fw.leaning)
            a = 8.0 * theta_c / (9.0 * T * T)  # eq. 4.8
        self._leap = (self.t, a, T, push)
        self.hopping = False
        return True

    def set_landing(self, on: bool) -> None:
        """Land (chapter 4): a flight that ends in eq. 4.12's touchdown angle for the predicted
        touchdown velocity and a balanced stand, whatever the speed.

        Asked in stance or before the apex, it is the coming (or this) flight. Asked past the
        apex it is the next one: the hop under way touches down and pushes off as planned
        and the landing starts at its liftoff (:attr:`landing_pending`). Armed in a descent,
        eq. 4.20 sends the leg from the held length toward full extension at once (the
        faster the fall, the longer): the motor's reaction twists the spring past
        ``td_twist`` with the toe still in the air, a touchdown that is none, and the leg
        then crouches to stand before the real impact, too late to turn to eq. 4.12's
        angle."""
        self.landing_pending = False
        if on and not self.landing and self.phase == Phase.FLIGHT and self.vz < 0.0:
            self.landing_pending = True
            return
        self.landing = bool(on)
        if self.landing:
            self.hopping = False

    def set_hopping(self, on: bool) -> None:
        self.hopping = bool(on)
        if self.hopping:
            self.landing = False
            self.landing_pending = False

    @property
    def standing(self) -> bool:
        """Standing balanced on the foot (after stop, land or a leap's landing)."""
        return self.phase == Phase.STANCE and self._standing and self._leap is None

    def reset(self) -> None:
        """Forget phase and estimates (the robot was put back): flight, at rest, x = 0."""
        self.phase = Phase.FLIGHT
        self.hops = 0
        self.t = 0.0
        self.t_lo = -math.inf
        self.t_td = -math.inf
        self.pitch = 0.0
        self.pitch_rate = 0.0
        self.x = 0.0
        self.z = 0.0
        self.vx = 0.0
        self.vz = 0.0
        self.leg_length = self.fw.td_leg_length
        self.foot = (0.0, 0.0)
        self._align_sum = (0.0, 0.0)
        """Sums of the accelerometer's (x, z) over the align_stance's samples, m/s^2."""
        self._flights_unanchored = 0
        """Flights since the height estimate was last known (reset, a foothold's surface)."""
        if getattr(self, "holding", None) is not None:
            self.brain.set_footholds([])  # the held spot was in the forgotten frame
        self.holding: Target | None = None
        """The spot held while no command comes (:meth:`hold_position`), or None."""
        self.pitch_td = 0.0
        self.v_lo = (math.nan, math.nan)
        self.v_cmd_lo = (math.nan, math.nan)
        """The takeoff velocity planned for the last stance (m/s), read at its liftoff."""
        self.stance_time = math.nan
        """The last stance's touchdown-to-liftoff time (s)."""
        self._gyro_sum = 0.0
        self.gyro_bias = 0.0
        """The estimated gyro bias, rad/s, subtracted before integration (learned from the
        SHOVE corrections when ``gyro_bias_gain`` > 0; 0 after a reset)."""
        self._ticks = 0
        self._standing = False
        self._t_standing = 0.0
        self.balance_offset = 0.0
        """The balance offset observer's estimate of the pitch estimate's error, rad (positive:
        the estimate reads more forward than the truth); subtracted while standing."""
        self._motor_cmd = self._q_td
        self._first_stance = True
        self._tail_prev: float | None = None
        self._gyro_recent: deque[tuple[float, float]] = deque(maxlen=max(1, self.fw.shock_median))
        """The last ``shock_median`` (time s, gyro rate rad/s) samples."""
        self._shock_sum: float | None = None
        """Sum of the gyro's departures from its running median since the touchdown, rad/s
        (None outside a landing shock's window; FirmwareParams.shock_median)."""
        self._land_pitch = math.radians(-1.0)
        self._leap: tuple[float, float, float, float] | None = None
        self.landing_pending = False

    def assume_flight(self, x: float, z: float, vx: float, vz: float, pitch: float) -> None:
        """Start from a known flight state (m, m/s, rad) with the touchdown lockout over:
        for experiments that drop the robot onto the ground in a given state."""
        self.phase = Phase.FLIGHT
        self.x, self.z, self.vx, self.vz, self.pitch = x, z, vx, vz, pitch
        self.t_lo = -math.inf
        self._flights_unanchored = 0
        self.brain.td_pitch_cmd = pitch
        self._land_pitch = pitch

    def initialize_attitude(self, accel_x: float, accel_z: float) -> None:
        """Initial pitch from an accelerometer sample taken at rest (section 3.2)."""
        _, self.pitch = attitude_from_accelerometer(accel_x, 0.0, accel_z)

    def set_position(self, x: float, z: float) -> None:
        """Dead-reckoning origin (m), e.g. where the robot was put down."""
        self.x, self.z = x, z
        self._flights_unanchored = 0

    def on_mocap(self, x: float, z: float, vx: float, vz: float, pitch: float) -> None:
        """Motion capture (chapter 2): CG position (m), velocity (m/s), pitch (rad). Used in
        flight only (the lab's Kalman filter was off in stance)."""
        if not self.fw.mocap or self.phase != Phase.FLIGHT:
            return
        self.x, self.z, self.vx, self.vz = x, z, vx, vz
        self.pitch = pitch + self.attitude_offset

    def apply_correction(self, pitch_correction: float) -> None:
        """Add a SHOVE correction (rad) to the pitch estimate (at liftoff, or when it arrives
        over the radio from a brain on the ground)."""
        self.pitch += pitch_correction

    def pop_events(self) -> list[tuple[str, float]]:
        out = list(self.events)
        self.events.clear()
        return out

    def pop_hop_infos(self) -> list[HopInfo]:
        out, self.hop_infos = self.hop_infos, []
        return out

    # --- the tick --------------------------------------------------------------------------
    def step(self, r) -> ControllerOutput:  # noqa: C901 - one phase machine, read top-down
        """One firmware tick with sensor reading ``r``; returns the (reused) output."""
        fw = self.fw
        out = self.out
        out.touchdown = out.liftoff = False
        dt = fw.tick
        self.t = r.t
        # attitude: integrate the gyro at 500 Hz (samples summed between updates)
        self._gyro_sum += r.gyro_y - self.gyro_bias
        self._ticks += 1
        if self._ticks % fw.attitude_every == 0:
            self.pitch += self._gyro_sum * dt
            self._gyro_sum = 0.0
        if fw.shock_median:
            self._shock_step(r)
        self.pitch_rate = r.gyro_y - self.gyro_bias
        pitch = self.pitch
        if self.phase == Phase.FALLEN or abs(pitch) > fw.estop_angle:
            self.phase = Phase.FALLEN
            return self._limp(r)
        if self.estop:
            self.phase = Phase.IDLE
            self._motor_cmd = self._q_td
            return self._limp(r)
        out.leg_limp = False
        if self.phase == Phase.IDLE:  # leaving e-stop: wait in flight for a load
            self.phase = Phase.FLIGHT
            self.t_lo = r.t - fw.lockout
        twist = r.spring_twist
        l_enc = self.observer.leg_length_from_encoder(r.crank_angle)
        self.leg_length = l_enc
        s, c = math.sin(pitch), math.cos(pitch)

        if self.phase == Phase.FLIGHT:
            self.vz -= fw.gravity * dt
            self.x += self.vx * dt
            self.z += self.vz * dt
            if r.t - self.t_lo >= fw.lockout and twist > fw.td_twist:
                self._touchdown(r, l_enc, s, c)
            else:
                if self._ticks % fw.plan_every == 0:
                    self._plan()
                target = self._land_pitch if self.landing else self.brain.td_pitch_cmd
                tau = fw.kp_pitch * (target - pitch) - fw.kd_pitch * r.gyro_y
                out.tail_torque = min(max(tau, -fw.tail_torque_max), fw.tail_torque_max)
                # _flight_leg_angle, inlined (90 % of the ticks are in flight)
                out.leg_motor_cmd = landing_leg_angle(fw, self.vz) if self.landing else self._q_td
                return out

        # stance
        obs = self.observer
        obs.update(r.crank_angle, twist, pitch, dt)
        self.vx, self.vz = cg_velocity_from_leg(obs.leg_length, obs.leg_rate, pitch, r.gyro_y)
        self.x = self.foot[0] + obs.leg_length * s
        self.z = self.foot[1] + obs.leg_length * c
        ts = r.t - self.t_td
        if (
            self.hops == fw.align_stance
            and not self._standing
            and ts >= fw.align_after
            and fw.align_force[0] < math.hypot(r.accel_x, r.accel_z) < fw.align_force[1]
        ):
            self._align_sum = (self._align_sum[0] + r.accel_x, self._align_sum[1] + r.accel_z)
        if self._leap is not None:
            tau = self._leap_tick(r, obs, l_enc)
            if self._leap is None:  # lifted off this tick
                return out
            out.tail_torque = min(max(tau, -fw.tail_torque_max), fw.tail_torque_max)
            return out
        if self._standing and self.hopping:
            self._standing = False
            self._fold_balance_offset()
            q0 = motor_angle_at_rest(fw.leg, l_enc)
            self._motor_cmd = min(q0 + fw.stand_push, fw.motor_angle_max)
        elif (
            not self._standing
            and ts >= fw.min_stance
            and (
                l_enc >= fw.leg.leg_max - fw.lo_extension_margin
                or (twist < fw.lo_twist and obs.leg_rate > 0.0)
            )
        ):
            self._liftoff(r)
            return out
        if self._standing:
            observe = fw.offset_observer and r.t - self._t_standing >= fw.offset_observer_delay
            tau = self._balance_torque(
                pitch - self.balance_offset,
                r.gyro_y,
                self._tail_rate(r),
                obs.leg_length,
                observe=observe,
            )
            rest = fw.stand_leg_length - fw.stand_damping * obs.leg_rate
            out.leg_motor_cmd = motor_angle_at_rest(fw.leg, rest)
        else:
            tau = fw.kd_tail_brake * self._tail_rate(r)
            out.leg_motor_cmd = self._motor_cmd
        out.tail_torque = min(max(tau, -fw.tail_torque_max), fw.tail_torque_max)
        return out

    # --- helpers --------------------------------------------------------------------------------
    def _shock_step(self, r) -> None:
        """The landing shock's ringing (FirmwareParams.shock_median): in the stance's first
        ``shock_window``, sum how far each gyro sample stands from the median of the samples
        around it; at the window's end take that sum's angle out of the pitch estimate."""
        fw = self.fw
        recent = self._gyro_recent
        recent.append((r.t, r.gyro_y - self.gyro_bias))
        if self._shock_sum is None or len(recent) < fw.shock_median:
            return
        t_c, departure = median_departure(recent)
        age = t_c - self.t_td
        if age >= fw.shock_window:
            self._end_shock()
        elif age >= 0.0:
            self._shock_sum += departure

    def _end_shock(self) -> None:
        if self._shock_sum is not None:
            self.pitch -= self._shock_sum * self.fw.tick
            self._shock_sum = None

    def _tail_rate(self, r) -> float:
        """Wheel speed relative to the chassis from the tail encoder, rad/s."""
        prev = self._tail_prev
        self._tail_prev = r.tail_angle
        if prev is None:
            return 0.0
        return (r.tail_angle - prev) / self.fw.tick

    def leap_to(self, x_c: float, z_c: float, v_zc: float, T: float = 0.07) -> bool:
        """Leap from standing to land the foot at (x_c, z_c) (m) with liftoff vz ``v_zc``
        (m/s): the jump planner (eqs. 4.6-4.8, solved exactly for this robot's touchdown plan
        by :func:`.launch_landing.leap_plan`) from the estimated foot position gives the lean
        and ``a``; the liftoff leg speed ``v_zc / cos(theta_c)`` gives the push (eq. 4.19)."""
        theta_c, a, _ = plan_leap(self.fw, self.foot, (x_c, z_c), v_zc, T)
        return self.start_leap(a, T, self.leap_push(v_zc / math.cos(theta_c)))

    def _flight_leg_angle(self, v_z: float) -> float:
        """Leg motor angle in flight, rad: the held touchdown length, or in a landing flight
        :func:`landing_leg_angle`."""
        return landing_leg_angle(self.fw, v_z) if self.landing else self._q_td

    def leap_push(self, r_c: float) -> float:
        """Push-off angle (rad above the crouched standing angle) for liftoff leg speed r_c
        (m/s), eq. 4.19's linear form with this robot's constants."""
        return self.fw.leap_push_slope * r_c + self.fw.leap_push_offset

    def _push_delay(self, push: float) -> float:
        table = self.fw.leap_push_delay
        if push <= table[0][0]:
            return table[0][1]
        for (p0, d0), (p1, d1) in zip(table, table[1:], strict=False):
            if push <= p1:
                return d0 + (d1 - d0) * (push - p0) / (p1 - p0)
        return table[-1][1]

    def _leap_tick(self, r, obs, l_enc: float) -> float:
        fw = self.fw
        t0, a, T, push = self._leap
        t_rel = r.t - t0
        m_c = launch_momentum_command(t_rel, a, T)
        tau = self._balance_torque(self.pitch, r.gyro_y, self._tail_rate(r), obs.leg_length, m_c)
        if t_rel >= launch_liftoff_time(T) - self._push_delay(push):
            if self._standing:  # the push starts: from here on a normal stance to liftoff
                self._standing = False
                q0 = motor_angle_at_rest(fw.leg, l_enc)
                self._motor_cmd = min(q0 + push, fw.motor_angle_max)
            self.out.leg_motor_cmd = self._motor_cmd
            ts = r.t - self.t_td
            if ts >= fw.min_stance and (
                l_enc >= fw.leg.leg_max - fw.lo_extension_margin
                or (r.spring_twist < fw.lo_twist and obs.leg_rate > 0.0)
            ):
                self._leap = None
                self.landing = True  # the flight ends in a balanced landing (eq. 4.12)
                self._liftoff(r)
        else:
            rest = fw.stand_leg_length - fw.stand_damping * obs.leg_rate
            self.out.leg_motor_cmd = motor_angle_at_rest(fw.leg, rest)
        return tau

    def _balance_torque(
        self,
        pitch: float,
        rate: float,
        wheel_rate: float,
        r: float,
        m_c: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        *,
        observe: bool = False,
    ) -> float:
        """Standing: the leaning controller of section 4.2 balancing upright (M_c = 0), its
        theta'' turned into a wheel torque by eq. 4.1; returned as the torque on the chassis.
        Unlike a PD on the pitch alone it also regulates the wheel's speed (through M), which
        would otherwise creep up to its free speed and leave no torque to balance with.
        ``observe``: also advance the balance offset observer on this tick's M."""
        lp = self.fw.leaning
        t_t = toppling_time_constant(lp, r)
        states = leaning_states(pitch, rate, wheel_rate, t_t, wheel_velocity_gain(lp, r))
        extended = r > self.fw.leaning.r_min + self.fw.extended_margin
        gains = self._balance_gains_extended if extended else self._balance_gains
        if observe:
            fw = self.fw
            self.balance_offset = balance_offset_step(
                self.balance_offset,
                states[0],
                gains,
                fw.tick,
                fw.offset_observer_tau,
                fw.offset_observer_limit,
            )
        theta_ddot = leaning_control(states, gains, m_c)
        return -tail_torque(lp, r, pitch, theta_ddot)

    def _fold_balance_offset(self) -> None:
        """Leaving the stand: correct the attitude estimate itself by what the balance offset
        observer learned, so the leap's lean and the flight start from the true vertical."""
        self.pitch -= self.balance_offset
        self.balance_offset = 0.0

    def _limp(self, r) -> ControllerOutput:
        out = self.out
        out.tail_torque = 0.0
        out.leg_limp = True
        out.leg_motor_cmd = r.motor_angle
        return out

    def _plan(self) -> None:
        if self.landing:
            _, _, vz_td = self.brain.predicted_touchdown(
                self.x, self.z, self.vx, self.vz, self.foot[1]
            )
            self._land_pitch = touchdown_angle(
                self.vx, min(vz_td, -0.5), p=self.fw.leaning, offset=self.fw.land_pitch_offset
            )
            return
        self.brain.plan_flight(self.x, self.z, self.vx, self.vz, self.foot[1], self.hopping)

    def _touchdown(self, r, l_enc: float, s: float, c: float) -> None:
        fw = self.fw
        self.phase = Phase.STANCE
        self.t_td = r.t
        self.hops += 1
        self.pitch_td = self.pitch
        self.foot = (self.x - l_enc * s, self.z - l_enc * c)
        self.observer.start(r.crank_angle, self.vx * s + self.vz * c)
        if fw.shock_median and not fw.mocap:
            self._shock_sum = 0.0
        arrived = self.brain.on_touchdown()
        self._flights_unanchored += 1
        gate = fw.foothold_height_gate * self._flights_unanchored
        if arrived is not None and not fw.mocap and abs(self.foot[1] - arrived.z) <= gate:
            # on the foothold's surface: its height is the foot's (foothold_height_gate)
            self.foot = (self.foot[0], arrived.z)
            self.z = arrived.z + l_enc * c
            self._flights_unanchored = 0
        hop = self.hopping or self.landing_pending  # a pending landing's hop pushes off
        if not self.landing and (hop or abs(self.vx) > fw.stand_max_speed):
            push = self.brain.touchdown_push()
            self._motor_cmd = min(max(self._q_td + push, 0.0), fw.motor_angle_max)
            self._standing = False
        else:
            self._standing = True
            self._t_standing = r.t
        self.hop_infos.append(
            HopInfo(
                hop=self.hops,
                target=arrived,
                td_pitch_cmd=self.brain.td_pitch_cmd,
                td_pitch_est=self.pitch,
                v_lo=self.v_lo,
                shove_correction=self.brain.last_correction,
                foot_x=self.foot[0],
                foot_z=self.foot[1],
                v_cmd=self.v_cmd_lo,
                stance_time=self.stance_time,
                attitude_error=self.attitude_offset if self.fw.mocap else 0.0,
            )
        )
        self.out.touchdown = True
        self.events.append(("touchdown", r.t))

    def _liftoff(self, r) -> None:
        out = self.out
        self._end_shock()
        self.v_lo = self.observer.liftoff_velocity(self.pitch, r.gyro_y)
        # what this stance was asked to leave with (a brain on the ground: not known here)
        self.v_cmd_lo = getattr(self.brain, "planned", (math.nan, math.nan))
        self.stance_time = r.t - self.t_td if math.isfinite(self.t_td) else math.nan
        align = self.hops == self.fw.align_stance and self._align_sum[1] > 0.0 and not self.fw.mocap
        if align:  # the leg's axis in the accelerometer's frame (FirmwareParams.align_stance)
            self.pitch -= math.atan2(-self._align_sum[0], self._align_sum[1])
            self.v_lo = self.observer.liftoff_velocity(self.pitch, r.gyro_y)
        if not self.fw.mocap:
            self.vx, self.vz = self.v_lo
        first = self._first_stance or align
        corr = self.brain.on_liftoff(self.v_lo, self.pitch_td, first=first)
        self._first_stance = False
        if not self.fw.mocap:
            self.apply_correction(corr)
            fw = self.fw
            self.gyro_bias = gyro_bias_from_correction(
                self.gyro_bias, corr, r.t - self.t_lo, fw.gyro_bias_gain, fw.gyro_bias_limit
            )
            if fw.liftoff_after_correction and corr != 0.0:
                # v_LO = R [0, 0, l_dot] + ...: R is the corrected attitude's (the flight
                # and dead reckoning then start from it; the brain judged the uncorrected one)
                self.vx, self.vz = self.observer.liftoff_velocity(self.pitch, r.gyro_y)
        elif self.fw.mocap_attitude_noise > 0.0:
            self.attitude_offset = self._rng.gauss(0.0, self.fw.mocap_attitude_noise)
        if self.landing_pending:  # set_landing past the last flight's apex: this flight
            self.landing_pending = False
            self.landing, self.hopping = True, False
        self.phase = Phase.FLIGHT
        self.t_lo = r.t
        self.events.append(("liftoff", r.t))
        out.liftoff = True
        out.leg_motor_cmd = self._q_td
        out.tail_torque = 0.0
