"""SHOVE attitude corrector (thesis section 3.2, "Attitude Corrector"), pure functions.

At liftoff, the horizontal liftoff velocity error ``v_ex = v_LO - v_c`` betrays an attitude
estimate error: ``theta_s = K_x v_ex - K_e (theta_TD - theta_c)`` is added to the pitch
estimate (and ``phi_s = -K_y v_ey + K_e (phi_TD - phi_c)`` to roll on a 3D robot). As run on
Salto-1P (docs/robot.md) the velocity error is clamped to +-0.5 m/s and
the correction to ~0.92 degrees per hop.

Sign check in this project's convention (positive pitch puts the foot behind the CG and speeds
the robot up): an estimate reading too high by eps makes the robot touch down eps too low,
so v_LO falls short by S eps (S ~ 0.17 (m/s)/deg here, 0.2 in the thesis); theta_s = K_x v_ex
is then negative and lowers the estimate: the correction has the right sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ShoveParams", "pitch_correction", "roll_correction"]


@dataclass(frozen=True)
class ShoveParams:
    """Corrector gains and clamps (thesis values)."""

    k_x: float = math.radians(1.5)
    """K_x, rad per m/s (1.5 degrees per m/s)."""
    k_y: float = math.radians(1.0)
    """K_y, rad per m/s (1.0 degree per m/s)."""
    k_e: float = 0.5
    """K_e, share of the controller's own touchdown-angle error, 1 (0..1)."""
    velocity_error_max: float = 0.5
    """Clamp of |v_e|, m/s."""
    correction_max: float = math.radians(0.92)
    """Clamp of one hop's correction, rad."""


def _clamp(v: float, m: float) -> float:
    return -m if v < -m else m if v > m else v


def pitch_correction(
    p: ShoveParams, v_lo_x: float, v_c_x: float, theta_td: float, theta_c: float
) -> float:
    """theta_s (rad) to add to the pitch estimate right after liftoff, from the liftoff and
    commanded horizontal velocities (m/s) and the estimated and commanded touchdown pitch."""
    v_ex = _clamp(v_lo_x - v_c_x, p.velocity_error_max)
    return _clamp(p.k_x * v_ex - p.k_e * (theta_td - theta_c), p.correction_max)


def roll_correction(
    p: ShoveParams, v_lo_y: float, v_c_y: float, phi_td: float, phi_c: float
) -> float:
    """phi_s (rad) for a 3D robot: ``-K_y v_ey + K_e (phi_TD - phi_c)``, clamped."""
    v_ey = _clamp(v_lo_y - v_c_y, p.velocity_error_max)
    return _clamp(-p.k_y * v_ey + p.k_e * (phi_td - phi_c), p.correction_max)
