"""Attitude estimation from the rate gyro, as Salto-1P's firmware does it (thesis section 3.2,
"Hardware Platform" and "Initial Attitude Estimate"). Pure functions.

ZXY Euler angles (yaw psi about z, roll phi about x, pitch theta about y; R = Rz Rx Ry) are
integrated from body rates. Salto-1P used Riemann integration with Bhaskara I's cosine
approximation to save dsPIC cycles; here the exact sine and cosine are used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "RollYaw",
    "attitude_from_accelerometer",
    "euler_zxy_rates",
    "gyro_bias_from_correction",
    "integrate_euler_zxy",
    "median_departure",
    "roll_yaw_tick",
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


@dataclass(frozen=True)
class RollYaw:
    """The roll and yaw half of the ZXY attitude estimate (the pitch is the planar firmware's,
    ``OnboardController.pitch``): ``roll`` phi and ``yaw`` psi (rad), and the Euler rates
    summed since their last integration step, ``roll_sum`` and ``yaw_sum`` (rad/s), over
    ``ticks`` firmware ticks."""

    roll: float = 0.0
    yaw: float = 0.0
    roll_sum: float = 0.0
    yaw_sum: float = 0.0
    ticks: int = 0


def roll_yaw_tick(
    state: RollYaw,
    pitch: float,
    wx: float,
    wy: float,
    wz: float,
    every: int,
    tick: float,
) -> tuple[RollYaw, float, float, float]:
    """One firmware tick of the ZXY attitude (section 3.2, "Hardware Platform": Riemann
    integration of the Euler angles from the rate gyros): the Euler rates of
    :func:`euler_zxy_rates` at the estimate (roll, ``pitch``) from the body rates (wx, wy, wz,
    rad/s, bias removed), ``phi_dot = cos(theta) wx + sin(theta) wz``, ``psi_dot =
    (-sin(theta) wx + cos(theta) wz) / cos(phi)``, ``theta_dot = wy - sin(phi) psi_dot``; roll
    and yaw advance by their summed rates times ``tick`` (s) every ``every`` ticks (2: 500 Hz,
    as the planar firmware's pitch). Returns (the new state, phi_dot, theta_dot, psi_dot): the
    planar firmware integrates theta_dot as its pitch rate, which at roll 0 is wy, the
    planar robot's gyro."""
    dphi, dtheta, dpsi = euler_zxy_rates(state.roll, pitch, wx, wy, wz)
    roll_sum, yaw_sum, ticks = state.roll_sum + dphi, state.yaw_sum + dpsi, state.ticks + 1
    roll, yaw = state.roll, state.yaw
    if ticks % every == 0:
        roll += roll_sum * tick
        yaw += yaw_sum * tick
        roll_sum = yaw_sum = 0.0
    return RollYaw(roll, yaw, roll_sum, yaw_sum, ticks), dphi, dtheta, dpsi


def median_departure(recent: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """(time s, departure rad/s) of the middle one of ``recent``'s (time, rate) samples from
    their median: what a landing shock's ringing adds to the rate there (``FirmwareParams.
    shock_median``; section 3.1: the landings' vibrations can saturate the gyro)."""
    half = len(recent) // 2
    t_c, w_c = recent[half]
    return t_c, w_c - sorted(w for _, w in recent)[half]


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
