"""Physical and numerical parameters of the 3D simulated Salto-1P (SI units, +z up).

Where the robot is the planar simulator's robot, the numbers are the planar simulator's own
(:class:`sim2d.SimParams`, held in :attr:`Sim3dParams.planar`): masses, the pitch inertia, the
leg (``onboard.leg_model``), the leg motor, the tail motor, the toe, the physics step and the
firmware rate, the sensor model. What only a 3D robot has is here: the roll and yaw inertias
(Table 4.1's class, docs/robot.md "Mass properties and actuators"), the chassis' depth, the
two thrusters of section 1.4, and MuJoCo's contact softness.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from onboard.thrusters import GRAM_FORCE
from sim2d import SimParams

__all__ = ["GRAM_FORCE", "Sim3dParams"]


@dataclass(frozen=True)
class Sim3dParams:
    """Everything the 3D simulated robot is made of. Frozen: build a new one to change it."""

    planar: SimParams = field(default_factory=SimParams)
    """The robot as the planar simulator has it (units in its fields): ``dt`` (s, 2 kHz),
    ``control_every`` (1 kHz firmware), ``gravity`` (m/s^2), chassis, wheel and foot masses
    (kg), the chassis' pitch inertia ``chassis_inertia`` (I_y, kg m^2), the wheel's
    ``wheel_inertia`` about y (kg m^2), the leg and its motor, the tail motor's torque-speed
    line, the toe radius (m), the frictions, the start pose and the sensor model."""

    chassis_inertia_x: float = 9.3e-5
    """Chassis moment of inertia about body x (roll), kg m^2 (docs/robot.md: I_x)."""
    chassis_inertia_z: float = 5.5e-5
    """Chassis moment of inertia about body z (yaw), kg m^2 (docs/robot.md: I_z)."""
    wheel_inertia_xz: float = 1.7e-5
    """Tail wheel inertia about body x and z, kg m^2: a disc's, half its 3.3e-5 about y (MuJoCo
    holds every body to I_x + I_z >= I_y); it adds to the chassis' roll and yaw inertia."""
    body_half_depth: float = 0.03
    """Chassis box half size along body y, m (its x and z extent: the planar model's)."""

    thruster_height: float = 0.08
    """Thrusters' height above the CG along body z, m (section 1.4)."""
    thruster_offset: float = 0.04
    """Thrusters' distance ahead of (front) and behind (back) the CG along body x, m (1.4)."""
    thruster_force_min: float = -5.0 * GRAM_FORCE
    """Each thruster's least force along body +y, N (-5 gram-force, section 1.4)."""
    thruster_force_max: float = 7.0 * GRAM_FORCE
    """Each thruster's largest force along body +y, N (+7 gram-force, section 1.4)."""

    contact_timeconst: float = 0.001
    """MuJoCo contact (and leg hard stop) time constant, s (solref; 2 physics steps, the
    least MuJoCo allows: a stiff toe, ~0.1 mm deep at the stance's 14 g)."""
    contact_dampratio: float = 1.0
    """MuJoCo contact damping ratio, 1 (critically damped: the toe does not bounce)."""
    start_height: float = 1.0
    """Chassis height when the model is built, m (``Simulation3d.reset`` places it)."""

    @property
    def total_mass(self) -> float:
        """Robot mass m, kg (the planar robot's)."""
        return self.planar.total_mass
