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

__all__ = ["ShoveParams", "pitch_correction", "roll_correction", "scheduled_gains"]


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
    deadbeat_fraction: float = 0.0
    """0: K_x and K_e as above (the thesis). g > 0: the gains scheduled per stance from the
    velocity controller's own sensitivity, K_x = g K_vx and K_e = g (:func:`scheduled_gains`);
    g = 1 is the thesis' "approximately deadbeat" estimator."""


def _clamp(v: float, m: float) -> float:
    return -m if v < -m else m if v > m else v


def scheduled_gains(p: ShoveParams, k_vx: float | None) -> tuple[float, float]:
    """(K_x rad per m/s, K_e) for one stance. The thesis relates the liftoff velocity error to
    the touchdown angle error by ``K_vx v_ex ~ theta_TD - theta_c`` (section 3.2, "Attitude
    Corrector"; K_vx ~ 3 deg per m/s on Salto-1P) and so ``theta_d ~ (theta_TD_hat - theta_c)
    - K_vx v_ex_hat``: a fraction g of that estimate removed per hop is ``theta_s = g K_vx
    v_ex - g (theta_TD_hat - theta_c)``, the thesis' corrector with K_x = g K_vx, K_e = g.
    K_vx (rad per m/s) is not one number: the sensitivity grows with the hop's vertical speed
    (section 2.3, Fig. 2.7A: 0.13 to 0.35 (m/s)/deg), so it is taken per stance from the
    velocity controller's fit (``k_vx``; None, or ``deadbeat_fraction`` 0: the fixed gains)."""
    g = p.deadbeat_fraction
    if g <= 0.0 or k_vx is None or not math.isfinite(k_vx) or k_vx <= 0.0:
        return p.k_x, p.k_e
    return g * k_vx, g


def pitch_correction(
    p: ShoveParams,
    v_lo_x: float,
    v_c_x: float,
    theta_td: float,
    theta_c: float,
    *,
    k_vx: float | None = None,
) -> float:
    """theta_s (rad) to add to the pitch estimate right after liftoff, from the liftoff and
    commanded horizontal velocities (m/s) and the estimated and commanded touchdown pitch;
    ``k_vx``: this stance's K_vx, rad per m/s (:func:`scheduled_gains`)."""
    k_x, k_e = scheduled_gains(p, k_vx)
    v_ex = _clamp(v_lo_x - v_c_x, p.velocity_error_max)
    return _clamp(k_x * v_ex - k_e * (theta_td - theta_c), p.correction_max)


def roll_correction(
    p: ShoveParams, v_lo_y: float, v_c_y: float, phi_td: float, phi_c: float
) -> float:
    """phi_s (rad) to add to the roll estimate right after liftoff (a 3D robot): ``phi_s =
    -K_y v_ey + K_e (phi_TD - phi_c)`` from the liftoff and commanded lateral velocities (m/s)
    and the estimated and commanded touchdown roll (rad), clamped as the pitch's.

    As the thesis prints it (section 3.2, "Attitude Corrector"). Its own derivation, ``-K_vy
    v_ey ~ phi_TD_hat - phi_d - phi_c``, would give ``- K_e (phi_TD - phi_c)`` (the pitch
    corrector has the derivation's sign); on the 3D robot hopping in place (realistic
    sensors, our estimator, 20 s) that sign measured worse: roll estimate error std 0.30
    degrees (median of seeds 6-15) against 0.26 with the printed ``+`` and 0.25 without the
    term (seeds 0-5: 0.37, 0.30, 0.28). The cause is not established; the printed form
    stays."""
    v_ey = _clamp(v_lo_y - v_c_y, p.velocity_error_max)
    return _clamp(-p.k_y * v_ey + p.k_e * (phi_td - phi_c), p.correction_max)
