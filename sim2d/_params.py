"""Physical and numerical parameters of the simulated Salto-1P (SI units, Table 4.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from onboard.leg_model import LegParams
from onboard.raibert import RaibertParams

from ._sensors import SensorParams, default_sensor_params

__all__ = ["SimParams"]


@dataclass(frozen=True)
class SimParams:
    """Everything the simulated robot is made of. Frozen: build a new one to change it."""

    dt: float = 0.0005
    """Physics step, s (2 kHz)."""
    control_every: int = 2
    """Physics steps per firmware tick (2 -> 1 kHz)."""
    iterations: int = 10
    """pymunk solver iterations."""
    gravity: float = 9.81
    """g, m/s^2."""

    # --- bodies (Table 4.1: m = 0.111 kg, I1 = 1.2e-4, I2 = 3.3e-5, I3 = 5e-7 kg m^2) -------
    chassis_mass: float = 0.100
    """Chassis mass, kg (chassis + wheel + foot = 0.111 kg)."""
    chassis_inertia: float = 1.2e-4
    """Chassis moment of inertia about y, kg m^2 (I_1)."""
    wheel_mass: float = 0.006
    """Reaction-wheel mass, kg (at the CG: its rotation does not move the CG, Fig. 4.3)."""
    wheel_inertia: float = 3.3e-5
    """Reaction-wheel inertia about y, kg m^2 (I_2)."""
    foot_mass: float = 0.005
    """Foot (lower leg) point mass, kg."""
    foot_inertia: float = 1.0e-6
    """Foot body inertia, kg m^2 (its rotation is locked to the chassis)."""
    foot_radius: float = 0.005
    """Toe circle radius, m (Salto-1P's spherical toe). See :meth:`with_line_foot`."""
    body_half_width: float = 0.03
    """Chassis box half width along body x, m."""
    body_bottom: float = -0.04
    """Chassis box bottom along body z (below the CG), m: the heel. Touching terrain = fall."""
    body_top: float = 0.08
    """Chassis box top along body z, m."""

    # --- contact ------------------------------------------------------------------------
    foot_friction: float = 1.0
    """Toe friction coefficient; the contact's mu is this times the terrain's."""
    ground_friction: float = 1.0
    """Terrain friction coefficient (mu = 1 by default)."""
    body_friction: float = 0.8
    """Chassis friction coefficient."""

    # --- series-elastic leg ------------------------------------------------------------------
    leg: LegParams = field(default_factory=LegParams)
    """Linkage, gearbox and torsional spring (onboard.leg_model)."""
    leg_damping: float = 0.5
    """Viscous damping along the leg (linkage bushings), N s/m."""
    leg_friction_speed: float = 0.02
    """Leg speed over which the dry friction K_f ramps to full strength, m/s (smooths sign)."""
    leg_motor_inertia: float = 5.0e-7
    """Leg motor rotor inertia, kg m^2 (Table 4.1 I_3)."""
    leg_motor_stall_torque: float = 0.12
    """Leg motor stall torque, motor side, N m."""
    leg_motor_free_speed: float = 2000.0
    """Leg motor free-running speed, rad/s (brushless motor on a 3S battery)."""
    leg_motor_kp: float = 2.0
    """Motor driver PD proportional gain, N m/rad (motor side)."""
    leg_motor_kd: float = 0.004
    """Motor driver PD derivative gain, N m s/rad."""
    leg_motor_angle_min: float = -2.0
    """Motor hard stop low, rad (motor side)."""
    leg_motor_angle_max: float = 110.0
    """Motor hard stop high, rad (motor side; the spring's safe twist)."""

    # --- tail ---------------------------------------------------------------------------------
    tail_stall_torque: float = 0.045
    """Tail motor stall torque, N m (Table 4.1)."""
    tail_free_speed: float = 120.0
    """Tail motor free-running speed (wheel relative to chassis), rad/s (Table 4.1)."""

    # --- start and sensors --------------------------------------------------------------------
    td_leg_length: float = 0.2275
    """Leg length at start and after reset, m (operating length 0.2275)."""
    drop_height: float = 0.15
    """Foot clearance above the terrain at start / reset, m."""
    sensors: SensorParams = field(default_factory=default_sensor_params)
    """IMU and encoder ranges, resolutions, noise and imperfections: the current sensor model
    (``sim2d._sensors.use_sensor_model``; "ideal" unless changed, ``--sensors``)."""
    attitude_noise: float = math.radians(0.05)
    """Noise of the attitude estimate the controller gets, rad (stand-in for the firmware's
    gyro integration, which is the onboard-stack issue)."""

    def with_line_foot(self) -> SimParams:
        """Chapter 4's foot: a bar parallel to y that acts as a pin joint while the force is
        in the friction cone (section 4.2). In the plane a bar is a point that does not roll:
        a 0.5 mm toe radius (the 5 mm ball rolls ~1 mm in a stance; this ~0.1 mm)."""
        return replace(self, foot_radius=0.0005)

    @property
    def total_mass(self) -> float:
        """Robot mass m, kg."""
        return self.chassis_mass + self.wheel_mass + self.foot_mass

    def controller_params(self, **overrides) -> RaibertParams:
        """RaibertParams whose robot model matches these physical parameters."""
        kw = dict(
            mass=self.total_mass,
            gravity=self.gravity,
            leg=self.leg,
            td_leg_length=self.td_leg_length,
            tail_torque_max=self.tail_stall_torque,
        )
        kw.update(overrides)
        return RaibertParams(**kw)
