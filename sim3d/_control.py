"""The 3D robot's controller interface, and this slice's controller: the planar onboard stack
in the sagittal plane plus a roll and yaw PD on the thrusters.

A controller of the 3D simulation has :meth:`Controller3d.step` (one 1 kHz firmware tick:
:class:`Input3d` in, :class:`Output3d` out) and the commands and bookkeeping the simulation
calls. :class:`SagittalController3d` is this slice's: the planar robot's firmware and brain
(``onboard.OnboardController``, the same code the planar simulator runs) read the sagittal
sensors (gyro about body y, accelerometer along body x and z, the three encoders) and drive
the tail and the leg; :class:`ThrusterPd` holds roll and yaw at zero with the thrusters (thesis
section 1.4: their sum rolls the robot, their difference yaws it). A full 3D firmware (ZXY
attitude from the gyros, the three PD loops of section 2.2) replaces it behind the same
interface.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from onboard.phase import Phase
from sim2d import SensorReading

from ._params import Sim3dParams

__all__ = [
    "Controller3d",
    "Input3d",
    "Output3d",
    "SagittalController3d",
    "ThrusterPd",
    "ThrusterPdParams",
]


@dataclass(slots=True)
class Input3d:
    """One firmware tick's input (the simulation reuses one instance).

    ``reading``: the sagittal sensors, as the planar robot's (``sim2d.SensorReading``: body y
    gyro, body x and z accelerometer, encoders; the planar sensor model). ``roll``, ``yaw``
    (rad, ZXY Euler angles, section 1.4) and ``roll_rate``, ``yaw_rate`` (rad/s, their
    derivatives): the TRUE attitude in this slice (the 3D sensors and the gyro attitude are
    the next one); ``t`` (s); ``vy`` (m/s): the TRUE lateral velocity of the CG along the
    heading's left axis (for the lateral foot placement, until a 3D estimator exists).
    """

    reading: SensorReading
    t: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    roll_rate: float = 0.0
    yaw_rate: float = 0.0
    vy: float = 0.0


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


class Controller3d(Protocol):
    """What :class:`sim3d.Simulation3d` needs of a controller."""

    hops: int
    """Touchdowns counted."""

    def step(self, inp: Input3d) -> Output3d: ...

    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]: ...

    def set_estop(self, on: bool) -> None: ...

    def set_hopping(self, on: bool) -> None: ...

    def reset(self) -> None: ...

    def initialize_at_rest(self, reading: SensorReading, x: float, z: float) -> None: ...


@dataclass(frozen=True)
class ThrusterPdParams:
    """Gains of the roll and yaw PD loops on the thrusters (section 2.2: 1 kHz PD on yaw, roll
    and pitch in flight; section 4.2: the thrusters stabilise the x-z plane in stance too)."""

    kp_roll: float = 0.03
    """Roll torque per roll angle, N m/rad (~9 rad/s on the flight's ~3.7e-4 kg m^2)."""
    kd_roll: float = 0.006
    """Roll torque per roll rate, N m s/rad."""
    kp_yaw: float = 0.015
    """Yaw torque per yaw angle, N m/rad (~14 rad/s on ~7.2e-5 kg m^2)."""
    kd_yaw: float = 0.002
    """Yaw torque per yaw rate, N m s/rad."""
    lateral_stance_time: float = 0.065
    """Expected stance time T_s for the lateral neutral point, s (the robot's ~65-70 ms)."""
    lateral_gain: float = 0.03
    """Raibert's lateral foot placement in flight: the foot lands (T_s / 2 + this) v_y to the
    side, s, by rolling the leg (section 2.3's Raibert baseline, in y; 0: roll held at 0)."""
    lateral_leg: float = 0.2275
    """Leg length the lateral placement turns into a roll angle, m (the touchdown length)."""
    roll_max: float = 0.2
    """Largest roll target of the lateral placement, rad."""


class ThrusterPd:
    """Roll on the thrusters' sum, yaw on their difference, each thruster within its limits.

    Both thrusters push along body +y at height h above the CG, the front one d ahead of it
    and the back one d behind: the torque about body x is -h (F_f + F_b), about body z
    d (F_f - F_b) (section 1.4).
    """

    def __init__(self, gains: ThrusterPdParams | None = None, robot: Sim3dParams | None = None):
        self.gains = gains if gains is not None else ThrusterPdParams()
        r = robot if robot is not None else Sim3dParams()
        self._h, self._d = r.thruster_height, r.thruster_offset
        self._lo, self._hi = r.thruster_force_min, r.thruster_force_max

    def roll_target(self, vy: float) -> float:
        """The touchdown roll (rad) that puts the foot ``(T_s / 2 + lateral_gain) vy`` to the
        side (a positive roll moves the foot toward +y), within ``roll_max``."""
        g = self.gains
        if not g.lateral_gain and not g.lateral_stance_time:
            return 0.0
        offset = (0.5 * g.lateral_stance_time + g.lateral_gain) * vy
        target = math.asin(max(-1.0, min(1.0, offset / g.lateral_leg)))
        return max(-g.roll_max, min(g.roll_max, target))

    def forces(
        self, roll: float, roll_rate: float, yaw: float, yaw_rate: float, roll_cmd: float = 0.0
    ) -> tuple[float, float]:
        """(front, back) thruster forces (N) toward roll = ``roll_cmd``, yaw = 0 (rad, rad/s)."""
        g = self.gains
        tau_x = -g.kp_roll * (roll - roll_cmd) - g.kd_roll * roll_rate
        tau_z = -g.kp_yaw * yaw - g.kd_yaw * yaw_rate
        total = -tau_x / self._h
        diff = tau_z / self._d
        lo, hi = self._lo, self._hi
        front = min(max(0.5 * (total + diff), lo), hi)
        back = min(max(0.5 * (total - diff), lo), hi)
        return front, back


@dataclass
class SagittalController3d:
    """The planar onboard stack (``sagittal``: an ``onboard.OnboardController``, default the
    thesis' firmware and brain) on the sagittal sensors, and :class:`ThrusterPd`."""

    sagittal: object = None
    thrusters: ThrusterPd = field(default_factory=ThrusterPd)
    out: Output3d = field(default_factory=Output3d)

    input_kind = "sensors3d"

    def __post_init__(self) -> None:
        if self.sagittal is None:
            from onboard import OnboardController

            self.sagittal = OnboardController()
        self._estop = False
        self._roll_cmd = 0.0

    # --- the interface ---------------------------------------------------------------------
    def step(self, inp: Input3d) -> Output3d:
        s = self.sagittal.step(inp.reading)
        out = self.out
        out.tail_torque = s.tail_torque
        out.leg_motor_cmd = s.leg_motor_cmd
        out.leg_limp = s.leg_limp
        out.touchdown = s.touchdown
        out.liftoff = s.liftoff
        if self._estop or s.leg_limp:  # e-stop or the firmware's fall: every actuator off
            out.thrust_front = out.thrust_back = 0.0
            return out
        if self.sagittal.phase == Phase.FLIGHT:  # in stance: the last flight's target
            self._roll_cmd = self.thrusters.roll_target(inp.vy)
        out.thrust_front, out.thrust_back = self.thrusters.forces(
            inp.roll, inp.roll_rate, inp.yaw, inp.yaw_rate, self._roll_cmd
        )
        return out

    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]:
        return self.sagittal.set_command(vx, vz)

    def set_estop(self, on: bool) -> None:
        self._estop = bool(on)
        self.sagittal.set_estop(on)

    def set_hopping(self, on: bool) -> None:
        self.sagittal.set_hopping(on)

    def reset(self) -> None:
        self.sagittal.reset()
        self._roll_cmd = 0.0

    def initialize_at_rest(self, reading: SensorReading, x: float, z: float) -> None:
        """Held at rest before release: initial pitch from the accelerometer (section 3.2),
        dead reckoning from where it was put down (as the planar simulator does)."""
        self.sagittal.initialize_attitude(reading.accel_x, reading.accel_z)
        self.sagittal.set_position(x, z)

    @property
    def hops(self) -> int:
        return self.sagittal.hops

    @property
    def phase(self) -> Phase:
        return self.sagittal.phase

    @property
    def td_angle_cmd(self) -> float:
        return self.sagittal.td_angle_cmd

    @property
    def command(self) -> tuple[float, float]:
        return self.sagittal.vx_cmd, self.sagittal.vz_cmd


def euler_zxy(R: Sequence[Sequence[float]]) -> tuple[float, float, float]:
    """(yaw, roll, pitch), rad, of the rotation matrix ``R`` (rows of 3) = Rz(yaw) Rx(roll)
    Ry(pitch) (section 1.4's ZXY Euler angles)."""
    r21 = R[2][1]
    roll = math.asin(-1.0 if r21 < -1.0 else 1.0 if r21 > 1.0 else r21)
    return math.atan2(-R[0][1], R[1][1]), roll, math.atan2(-R[2][0], R[2][2])
