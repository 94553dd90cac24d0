"""Roll and yaw on the two thrusters (thesis section 1.4), and the lateral foot placement that
gives the roll loop its target. Pure functions.

Both thrusters push along body +y at height ``h`` above the CG, the front one ``d`` ahead of
it and the back one ``d`` behind: the torque about body x is ``tau_x = -h (F_f + F_b)``, about
body z ``tau_z = d (F_f - F_b)`` (section 1.4: "the sum of the thruster's forces applies a roll
torque, while the difference of their forces applies a yaw torque"), each force within its
asymmetric -5..+7 gram-force. In flight two PD loops (section 2.2, "Physical experiments":
"three 1 kHz PD controllers on yaw, roll, and pitch") ask ``tau_x = -K_p,phi (phi - phi_c) -
K_d,phi phi_dot`` and ``tau_z = -K_p,psi (psi - psi_c) - K_d,psi psi_dot``; the thrusters keep
stabilising the robot in stance too (section 4.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "GRAM_FORCE",
    "ThrusterGains",
    "ThrusterGeometry",
    "lateral_roll_target",
    "thruster_forces",
]

GRAM_FORCE = 9.80665e-3
"""One gram-force, N."""


@dataclass(frozen=True)
class ThrusterGeometry:
    """Where the thrusters are and what they can push (section 1.4)."""

    height: float = 0.08
    """Height h above the CG along body z, m."""
    offset: float = 0.04
    """Distance d ahead of (front) and behind (back) the CG along body x, m."""
    force_min: float = -5.0 * GRAM_FORCE
    """Each thruster's least force along body +y, N (-5 gram-force)."""
    force_max: float = 7.0 * GRAM_FORCE
    """Each thruster's largest force along body +y, N (+7 gram-force)."""


@dataclass(frozen=True)
class ThrusterGains:
    """Gains of the roll and yaw PD loops and of the lateral foot placement (SI)."""

    kp_roll: float = 0.03
    """K_p,phi: roll torque per roll angle, N m/rad (~9 rad/s on the flight's ~3.7e-4 kg m^2)."""
    kd_roll: float = 0.006
    """K_d,phi: roll torque per roll rate, N m s/rad."""
    kp_yaw: float = 0.015
    """K_p,psi: yaw torque per yaw angle, N m/rad (~14 rad/s on ~7.2e-5 kg m^2)."""
    kd_yaw: float = 0.002
    """K_d,psi: yaw torque per yaw rate, N m s/rad."""
    lateral_stance_time: float = 0.065
    """Expected stance time T_s for the lateral neutral point, s (the robot's ~65-70 ms)."""
    lateral_gain: float = 0.03
    """Raibert's lateral foot placement in flight: the foot lands (T_s / 2 + this) v_y to the
    side, s, by rolling the leg (section 2.3's Raibert baseline, in y; 0: roll held at 0)."""
    lateral_leg: float = 0.2275
    """Leg length the lateral placement turns into a roll angle, m (the touchdown length)."""
    roll_max: float = 0.2
    """Largest roll target of the lateral placement, rad."""


def lateral_roll_target(g: ThrusterGains, vy: float) -> float:
    """The touchdown roll phi_c (rad) that puts the foot ``y_f = (T_s / 2 + K) v_y`` to the side
    (section 2.3's Raibert foot placement in y; a positive roll moves the foot toward +y:
    ``phi_c = asin(y_f / l)``), within ``roll_max``; ``vy`` (m/s) along the heading's left."""
    if not g.lateral_gain and not g.lateral_stance_time:
        return 0.0
    offset = (0.5 * g.lateral_stance_time + g.lateral_gain) * vy
    target = math.asin(max(-1.0, min(1.0, offset / g.lateral_leg)))
    return max(-g.roll_max, min(g.roll_max, target))


def thruster_forces(
    g: ThrusterGains,
    geo: ThrusterGeometry,
    roll_error: float,
    roll_rate: float,
    yaw_error: float,
    yaw_rate: float,
) -> tuple[float, float]:
    """(front, back) thruster forces (N) of the two PD loops: ``tau_x = -K_p,phi e_phi -
    K_d,phi phi_dot``, ``tau_z = -K_p,psi e_psi - K_d,psi psi_dot`` (errors ``phi - phi_c``,
    ``psi - psi_c`` in rad, rates in rad/s), mixed by ``F_f + F_b = -tau_x / h`` and ``F_f -
    F_b = tau_z / d`` (section 1.4), each clipped to its limits."""
    tau_x = -g.kp_roll * roll_error - g.kd_roll * roll_rate
    tau_z = -g.kp_yaw * yaw_error - g.kd_yaw * yaw_rate
    total = -tau_x / geo.height
    diff = tau_z / geo.offset
    lo, hi = geo.force_min, geo.force_max
    front = min(max(0.5 * (total + diff), lo), hi)
    back = min(max(0.5 * (total - diff), lo), hi)
    return front, back
