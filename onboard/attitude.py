"""Attitude estimation from the rate gyro, as Salto-1P's firmware does it (thesis section 3.2,
"Hardware Platform" and "Initial Attitude Estimate"). Pure functions.

ZXY Euler angles (yaw psi about z, roll phi about x, pitch theta about y; R = Rz Rx Ry) are
integrated from body rates. Salto-1P used Riemann integration with Bhaskara I's cosine
approximation to save dsPIC cycles; here the exact sine and cosine are used.
"""

from __future__ import annotations

import math

__all__ = [
    "attitude_from_accelerometer",
    "euler_zxy_rates",
    "gyro_bias_from_correction",
    "integrate_euler_zxy",
]


def euler_zxy_rates(
    phi: float, theta: float, wx: float, wy: float, wz: float
) -> tuple[float, float, float]:
    """ZXY Euler angle rates (phi_dot, theta_dot, psi_dot) in rad/s from body rates
    (wx, wy, wz) rad/s, at roll ``phi`` and pitch ``theta`` (rad).

    From ``w_body = Ry^T Rx^T (0, 0, psi_dot) + Ry^T (phi_dot, 0, 0) + (0, theta_dot, 0)``:
    ``phi_dot = cos(theta) wx + sin(theta) wz``,
    ``psi_dot = (-sin(theta) wx + cos(theta) wz) / cos(phi)``,
    ``theta_dot = wy - sin(phi) psi_dot``. Singular at phi = +-90 degrees (never reached).
    """
    st, ct = math.sin(theta), math.cos(theta)
    phi_dot = ct * wx + st * wz
    psi_dot = (-st * wx + ct * wz) / math.cos(phi)
    theta_dot = wy - math.sin(phi) * psi_dot
    return phi_dot, theta_dot, psi_dot


def integrate_euler_zxy(
    phi: float, theta: float, psi: float, wx: float, wy: float, wz: float, dt: float
) -> tuple[float, float, float]:
    """One Riemann step of the ZXY Euler angles over ``dt`` (s); returns (phi, theta, psi)."""
    dphi, dtheta, dpsi = euler_zxy_rates(phi, theta, wx, wy, wz)
    return phi + dphi * dt, theta + dtheta * dt, psi + dpsi * dt


def attitude_from_accelerometer(fx: float, fy: float, fz: float) -> tuple[float, float]:
    """Roll and pitch (rad) of a robot at rest from the accelerometer's specific force (body
    frame, m/s^2): with ``f = R^T (0, 0, g) = g (-sin(theta) cos(phi), sin(phi),
    cos(theta) cos(phi))``, ``phi = atan2(fy, hypot(fx, fz))`` and ``theta = atan2(-fx, fz)``
    (section 3.2, the first step of the initial estimate; yaw is set to zero)."""
    if not all(math.isfinite(v) for v in (fx, fy, fz)) or fx == fy == fz == 0.0:
        raise ValueError(f"no gravity in the accelerometer reading ({fx}, {fy}, {fz})")
    return math.atan2(fy, math.hypot(fx, fz)), math.atan2(-fx, fz)


def gyro_bias_from_correction(
    bias: float, correction: float, interval: float, gain: float, limit: float
) -> float:
    """The gyro bias estimate (rad/s) after a SHOVE correction: the integral term that turns
    the thesis' proportional corrector (section 3.2, "Attitude Corrector", theta_s) into a PI
    estimator. ``correction`` (rad) is theta_s added at this liftoff, ``interval`` (s) the
    time since the previous one; a bias b makes the integrated pitch gain ``b interval`` per
    hop, which theta_s removes, so ``-theta_s / interval`` measures what the bias estimate
    misses: ``b_hat <- b_hat - gain theta_s / interval``, clamped to +-``limit`` (rad/s).

    What it learns is whatever drifts the estimate hop after hop the same way: the gyro's
    in-run bias walk, its g-sensitivity in every 14 g stance, and the mean of the landing
    shocks' ringing (section 3.1); the proportional term alone leaves a standing pitch error
    of that drift divided by its loop gain, which the dead-reckoned velocity turns into drift
    (docs/robot.md, "Estimation")."""
    if interval <= 0.0 or gain == 0.0:
        return bias
    b = bias - gain * correction / interval
    return -limit if b < -limit else limit if b > limit else b
