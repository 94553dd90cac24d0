"""The 3D robot's onboard firmware: the planar stack in the sagittal plane with the roll and
yaw channels around it, on the robot's own sensors. Pure code, one :meth:`step` per 1 kHz tick.

What it adds to :class:`.firmware.OnboardController` (thesis sections 1.4, 2.2 and 3.2):

* the ZXY attitude (yaw psi, roll phi, pitch theta) from the three gyros at 500 Hz
  (:func:`.attitude.roll_yaw_tick`): roll and yaw here, the pitch in the planar firmware,
  which is fed the Euler pitch rate ``theta_dot = w_y - sin(phi) psi_dot`` in place of the
  gyro's w_y (the planar robot is the case phi = 0); initial roll and pitch from the
  accelerometer at rest (section 3.2, "Initial Attitude Estimate"), yaw zero;
* in flight, three 1 kHz PD loops on the estimates (section 2.2, "Physical experiments"):
  pitch on the tail (the planar firmware's), roll on the thrusters' sum and yaw on their
  difference (:mod:`.thrusters`, section 1.4), the thrusters also in stance (section 4.2);
  e-stop beyond 60 degrees of roll, as of pitch (``FirmwareParams.estop_angle``);
* the lateral velocity from the stance observer, ``v_LO = R [0, 0, l_dot] + R (omega x [0, 0,
  l]) + [v_bx, v_by, 0]`` with the full R (section 3.2, "Velocity Estimation";
  :meth:`.observer.StanceObserver.liftoff_velocity_3d`), ballistic in flight, dead reckoning
  of y; the lateral foot placement's roll target from that estimate;
* SHOVE in roll (section 3.2, "Attitude Corrector"; :func:`.shove.roll_correction`) and, where
  the planar estimator has them, the same estimator features on roll: the align-stance
  correction of the initial roll and the landing shock's median on the roll and yaw rates.

Velocities and y are in the heading frame (world axes turned by the estimated yaw), as the
planar firmware's x is along its sagittal axis.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

from .attitude import RollYaw, attitude_from_accelerometer, median_departure, roll_yaw_tick
from .firmware import OnboardController
from .observer import cg_velocity_from_leg_3d
from .phase import Phase
from .shove import roll_correction
from .thrusters import ThrusterGains, ThrusterGeometry, lateral_roll_target, thruster_forces

__all__ = ["Firmware3dParams", "OnboardController3d", "Output3d"]


@dataclass(frozen=True)
class Firmware3dParams:
    """What the 3D firmware adds to ``FirmwareParams`` (SI)."""

    thrusters: ThrusterGains = field(default_factory=ThrusterGains)
    """The roll and yaw PD gains and the lateral foot placement."""
    geometry: ThrusterGeometry = field(default_factory=ThrusterGeometry)
    """The thrusters' mounting and limits (section 1.4)."""
    roll_shove: bool = True
    """SHOVE's roll corrector on (gains: the brain's ``ShoveParams.k_y``, ``k_e``, clamps)."""
    bias_vy: float = 0.0
    """v_by: the lateral liftoff velocity's bias term, m/s (section 3.2; tuned on a robot)."""


@dataclass(slots=True)
class Output3d:
    """One tick's actuator commands: ``tail_torque`` on the chassis about body +y (N m),
    ``leg_motor_cmd`` (rad, motor side), ``leg_limp``, ``thrust_front`` and ``thrust_back``
    along body +y (N), and ``touchdown`` / ``liftoff`` on the tick the firmware saw one."""

    tail_torque: float = 0.0
    leg_motor_cmd: float = 0.0
    leg_limp: bool = False
    thrust_front: float = 0.0
    thrust_back: float = 0.0
    touchdown: bool = False
    liftoff: bool = False


@dataclass(slots=True)
class _SagittalReading:
    """The reading the planar firmware gets: the 3-axis one's sagittal fields, with
    ``gyro_y`` the Euler pitch rate."""

    t: float = 0.0
    gyro_y: float = 0.0
    accel_x: float = 0.0
    accel_z: float = 9.81
    crank_angle: float = 0.0
    motor_angle: float = 0.0
    tail_angle: float = 0.0
    spring_twist: float = 0.0


class OnboardController3d:
    """Firmware + brain of the 3D robot. ``step(reading)`` each tick with a reading that has
    ``sim3d.SensorReading3d``'s fields (the planar ones plus gyro_x, gyro_z, accel_y)."""

    input_kind = "sensors3d"

    def __init__(
        self, sagittal: OnboardController | None = None, params: Firmware3dParams | None = None
    ) -> None:
        self.sagittal = sagittal if sagittal is not None else OnboardController()
        self.params = params if params is not None else Firmware3dParams()
        self.out = Output3d()
        self._rs = _SagittalReading()
        self.reset()

    # --- estimates --------------------------------------------------------------------------
    @property
    def roll(self) -> float:
        """Estimated roll phi, rad."""
        return self.att.roll

    @property
    def yaw(self) -> float:
        """Estimated yaw psi, rad."""
        return self.att.yaw

    @property
    def pitch(self) -> float:
        """Estimated pitch theta, rad (the planar firmware's)."""
        return self.sagittal.pitch

    def reset(self) -> None:
        """Forget phase and estimates (the robot was put back)."""
        self.sagittal.reset()
        self.att = RollYaw()
        self.roll_rate = self.yaw_rate = 0.0
        """Euler rates phi_dot, psi_dot from the gyros, rad/s."""
        self.vy = 0.0
        """Lateral velocity estimate, m/s (heading frame)."""
        self.y = 0.0
        """Dead-reckoned lateral position, m (heading frame)."""
        self.foot_y = 0.0
        self.roll_cmd = 0.0
        """Roll target of the lateral foot placement, rad (set in flight, held in stance)."""
        self.yaw_cmd = 0.0
        """Yaw target, rad."""
        self.roll_td = self.roll_cmd_td = 0.0
        self.last_roll_correction = 0.0
        """SHOVE's roll correction at the last liftoff, rad."""
        self.v_lo_y = math.nan
        self._first = True
        self._align = [0.0, 0.0, 0.0]  # sums of the accelerometer (x, y, z) in the align stance
        n = max(1, self.sagittal.fw.shock_median)
        self._recent: deque[tuple[float, float, float]] = deque(maxlen=n)
        self._shock: list[float] | None = None  # summed roll and yaw rate departures

    def initialize_attitude(self, accel_x: float, accel_y: float, accel_z: float) -> None:
        """Initial roll and pitch from an accelerometer sample at rest, yaw 0 (section 3.2)."""
        roll, pitch = attitude_from_accelerometer(accel_x, accel_y, accel_z)
        self.sagittal.pitch = pitch
        self.att = replace(self.att, roll=roll, yaw=0.0)

    def set_roll_error(self, error: float) -> None:
        """Add ``error`` (rad) to the roll estimate (the roll form of Fig. 3.6's injected
        attitude error)."""
        self.att = replace(self.att, roll=self.att.roll + error)

    # --- the tick ---------------------------------------------------------------------------
    def step(self, r) -> Output3d:
        """One firmware tick with 3-axis reading ``r``; returns the (reused) output."""
        sag, fw = self.sagittal, self.sagittal.fw
        wy = r.gyro_y - sag.gyro_bias
        self.att, dphi, dtheta, dpsi = roll_yaw_tick(
            self.att, sag.pitch, r.gyro_x, wy, r.gyro_z, fw.attitude_every, fw.tick
        )
        self.roll_rate, self.yaw_rate = dphi, dpsi
        if fw.shock_median:
            self._shock_step(r.t, dphi, dpsi)
        rs = self._rs
        rs.t, rs.gyro_y = r.t, dtheta + sag.gyro_bias  # the planar firmware removes its bias
        rs.accel_x, rs.accel_z = r.accel_x, r.accel_z
        rs.crank_angle, rs.motor_angle = r.crank_angle, r.motor_angle
        rs.tail_angle, rs.spring_twist = r.tail_angle, r.spring_twist
        if abs(self.att.roll) > fw.estop_angle:  # e-stop beyond 60 degrees of roll
            sag.phase = Phase.FALLEN
        s = sag.step(rs)
        if s.touchdown:
            self._touchdown()
        elif s.liftoff:
            self._liftoff(r.gyro_x, wy)
        elif sag.phase == Phase.FLIGHT:
            self.y += self.vy * fw.tick
        elif sag.phase == Phase.STANCE:
            self._stance(r, wy)
        out = self.out
        out.tail_torque, out.leg_motor_cmd = s.tail_torque, s.leg_motor_cmd
        out.leg_limp = s.leg_limp
        out.touchdown, out.liftoff = s.touchdown, s.liftoff
        if sag.estop or s.leg_limp:  # e-stop or a fall: every actuator off
            out.thrust_front = out.thrust_back = 0.0
            return out
        g = self.params.thrusters
        if sag.phase == Phase.FLIGHT:  # in stance: the last flight's target
            self.roll_cmd = lateral_roll_target(g, self.vy)
        out.thrust_front, out.thrust_back = thruster_forces(
            g,
            self.params.geometry,
            self.att.roll - self.roll_cmd,
            dphi,
            self.att.yaw - self.yaw_cmd,
            dpsi,
        )
        return out

    # --- helpers ----------------------------------------------------------------------------
    def _touchdown(self) -> None:
        sag = self.sagittal
        self.roll_td, self.roll_cmd_td = self.att.roll, self.roll_cmd
        roll, l_enc = self.att.roll, sag.leg_length
        self.foot_y = self.y + l_enc * math.sin(roll) * math.cos(sag.pitch)  # CG - l R e_z
        self._align = [0.0, 0.0, 0.0]
        if sag.fw.shock_median and not sag.fw.mocap:
            self._shock = [0.0, 0.0]

    def _stance(self, r, wy: float) -> None:
        sag, fw = self.sagittal, self.sagittal.fw
        obs, roll, pitch = sag.observer, self.att.roll, sag.pitch
        _, self.vy, _ = cg_velocity_from_leg_3d(
            obs.leg_length, obs.leg_rate, roll, pitch, r.gyro_x, wy
        )
        self.y = self.foot_y - obs.leg_length * math.sin(roll) * math.cos(pitch)
        if (  # the planar firmware's align-stance samples (FirmwareParams.align_stance)
            sag.hops == fw.align_stance
            and not sag.standing
            and r.t - sag.t_td >= fw.align_after
            and fw.align_force[0] < math.hypot(r.accel_x, r.accel_z) < fw.align_force[1]
        ):
            a = self._align
            a[0] += r.accel_x
            a[1] += r.accel_y
            a[2] += r.accel_z

    def _liftoff(self, wx: float, wy: float) -> None:
        """At liftoff (the planar firmware's has just run): the lateral liftoff velocity, the
        align stance's roll, SHOVE's roll correction."""
        sag, fw = self.sagittal, self.sagittal.fw
        self._end_shock()
        obs, bias = sag.observer, self.params.bias_vy

        def v_lo_y() -> float:
            return obs.liftoff_velocity_3d(self.att.roll, sag.pitch, wx, wy, bias)[1]

        vy = v_lo_y()
        a = self._align
        align = sag.hops == fw.align_stance and a[2] > 0.0 and not fw.mocap
        if align:  # the leg's axis in the accelerometer's frame: its roll (section 3.2)
            self.set_roll_error(-math.atan2(a[1], math.hypot(a[0], a[2])))
            vy = v_lo_y()
        corr = 0.0
        if self.params.roll_shove and not (self._first or align) and not fw.mocap:
            shove = sag.brain.params.shove
            corr = roll_correction(shove, vy, 0.0, self.roll_td, self.roll_cmd_td)
            self.set_roll_error(corr)
            if fw.liftoff_after_correction and corr != 0.0:
                vy = v_lo_y()
        self._first = False
        self.last_roll_correction = corr
        self.v_lo_y = self.vy = vy

    def _shock_step(self, t: float, dphi: float, dpsi: float) -> None:
        """The planar firmware's landing-shock median (``FirmwareParams.shock_median``) on the
        roll and yaw rates: in the stance's first ``shock_window``, the departures from the
        running median are summed and taken out of the roll and yaw at the window's end."""
        recent = self._recent
        recent.append((t, dphi, dpsi))
        fw = self.sagittal.fw
        if self._shock is None or len(recent) < fw.shock_median:
            return
        t_c, d_roll = median_departure([(s[0], s[1]) for s in recent])
        _, d_yaw = median_departure([(s[0], s[2]) for s in recent])
        age = t_c - self.sagittal.t_td
        if age >= fw.shock_window:
            self._end_shock()
        elif age >= 0.0:
            self._shock[0] += d_roll
            self._shock[1] += d_yaw

    def _end_shock(self) -> None:
        if self._shock is not None:
            k = self.sagittal.fw.tick
            a = self.att
            self.att = replace(a, roll=a.roll - self._shock[0] * k, yaw=a.yaw - self._shock[1] * k)
            self._shock = None
