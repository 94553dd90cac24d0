"""The 3D robot's controller interface, and its controller: the 3D onboard stack
(``onboard.OnboardController3d``) on the robot's own 3-axis sensors.

A controller of the 3D simulation has :meth:`Controller3d.step` (one 1 kHz firmware tick:
:class:`Input3d` in, :class:`Output3d` out) and the commands and bookkeeping the simulation
calls. :class:`SagittalController3d` is the default: the planar robot's firmware and brain
(``onboard.OnboardController``, the same code the planar simulator runs) in the sagittal
plane inside the 3D firmware, which integrates the ZXY attitude from the three gyros and holds
roll on the thrusters' sum and yaw on their difference (thesis section 1.4), toward the roll
of a lateral foot placement from its own lateral velocity estimate. Nothing it uses is truth:
:class:`Input3d`'s true attitude and lateral speed are there for a truth-fed controller and
for the records. :class:`ThrusterPd` is the thruster mixing of ``onboard.thrusters`` with the
robot's own geometry (for tests and truth-fed use).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from onboard.firmware3d import Firmware3dParams, OnboardController3d, Output3d
from onboard.phase import Phase
from onboard.thrusters import (
    ThrusterGains,
    ThrusterGeometry,
    lateral_roll_target,
    thruster_forces,
)

from ._params import Sim3dParams
from ._sensors import SensorReading3d

__all__ = [
    "Controller3d",
    "Input3d",
    "Output3d",
    "SagittalController3d",
    "ThrusterPd",
    "ThrusterPdParams",
]

ThrusterPdParams = ThrusterGains
"""The roll and yaw PD gains and the lateral placement (``onboard.thrusters.ThrusterGains``)."""


@dataclass(slots=True)
class Input3d:
    """One firmware tick's input (the simulation reuses one instance).

    ``reading``: the 3-axis IMU and the encoders (:class:`sim3d.SensorReading3d`, the planar
    sensor model on every axis); ``t`` (s). Truth, for a truth-fed controller and the
    records, never read by :class:`SagittalController3d`: ``roll``, ``yaw`` (rad, ZXY Euler
    angles, section 1.4), ``roll_rate``, ``yaw_rate`` (rad/s, their derivatives) and ``vy``
    (m/s, the CG's velocity along the heading's left axis).
    """

    reading: SensorReading3d
    t: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    roll_rate: float = 0.0
    yaw_rate: float = 0.0
    vy: float = 0.0


class Controller3d(Protocol):
    """What :class:`sim3d.Simulation3d` needs of a controller."""

    hops: int
    """Touchdowns counted."""

    def step(self, inp: Input3d) -> Output3d: ...

    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]: ...

    def set_estop(self, on: bool) -> None: ...

    def set_hopping(self, on: bool) -> None: ...

    def reset(self) -> None: ...

    def initialize_at_rest(self, reading: SensorReading3d, x: float, z: float) -> None: ...


def _geometry(robot: Sim3dParams) -> ThrusterGeometry:
    return ThrusterGeometry(
        robot.thruster_height,
        robot.thruster_offset,
        robot.thruster_force_min,
        robot.thruster_force_max,
    )


class ThrusterPd:
    """Roll on the thrusters' sum, yaw on their difference, each thruster within its limits
    (``onboard.thrusters``, section 1.4) on ``robot``'s thrusters."""

    def __init__(self, gains: ThrusterGains | None = None, robot: Sim3dParams | None = None):
        self.gains = gains if gains is not None else ThrusterGains()
        self.geometry = _geometry(robot if robot is not None else Sim3dParams())

    def roll_target(self, vy: float) -> float:
        """The touchdown roll (rad) of the lateral foot placement at ``vy`` (m/s)."""
        return lateral_roll_target(self.gains, vy)

    def forces(
        self, roll: float, roll_rate: float, yaw: float, yaw_rate: float, roll_cmd: float = 0.0
    ) -> tuple[float, float]:
        """(front, back) thruster forces (N) toward roll = ``roll_cmd``, yaw = 0 (rad, rad/s)."""
        return thruster_forces(self.gains, self.geometry, roll - roll_cmd, roll_rate, yaw, yaw_rate)


class SagittalController3d:
    """The 3D onboard stack: ``sagittal`` (an ``onboard.OnboardController``, default the
    thesis' firmware and brain) inside ``onboard.OnboardController3d``, its thrusters'
    gains those of ``thrusters`` (a :class:`ThrusterPd`)."""

    input_kind = "sensors3d"

    def __init__(self, sagittal: object = None, thrusters: ThrusterPd | None = None) -> None:
        pd = thrusters if thrusters is not None else ThrusterPd()
        self.thrusters = pd
        params = Firmware3dParams(thrusters=pd.gains, geometry=pd.geometry)
        self.onboard = OnboardController3d(sagittal, params)
        self.sagittal = self.onboard.sagittal
        self._estop = False

    # --- the interface ---------------------------------------------------------------------
    def step(self, inp: Input3d) -> Output3d:
        return self.onboard.step(inp.reading)

    def set_command(self, vx: float, vz: float) -> tuple[float, float, bool]:
        return self.sagittal.set_command(vx, vz)

    def set_estop(self, on: bool) -> None:
        self._estop = bool(on)
        self.sagittal.set_estop(on)

    def set_hopping(self, on: bool) -> None:
        self.sagittal.set_hopping(on)

    def reset(self) -> None:
        self.onboard.reset()

    def initialize_at_rest(self, reading: SensorReading3d, x: float, z: float) -> None:
        """Held at rest before release: initial roll and pitch from the accelerometer (section
        3.2), dead reckoning from where it was put down (as the planar simulator does)."""
        self.onboard.initialize_attitude(reading.accel_x, reading.accel_y, reading.accel_z)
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
