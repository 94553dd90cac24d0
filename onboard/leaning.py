"""Leaning control for launch and balanced landing (thesis section 4.2), pure functions.

The plant (the robot on its foot as a reaction-wheel pendulum, eq. 4.1) in scaled angular
momentum ``M = L / (m r g)``, its full-state feedback by pole placement (eqs. 4.2-4.4), the
feedforward zeros (eq. 4.5) and the conversion of the controller's output ``M''' = theta''``
into a tail torque through eq. 4.1. Sign convention as everywhere here: theta about +y,
positive leans the body (and the CG) toward +x over the foot.

Also the balance offset observer of section 4.2, which learns a slowly varying error of the
estimated vertical while the robot stands. The launch and landing behaviours that use all this
live in :mod:`.firmware` and :mod:`.launch_landing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "LeaningGains",
    "balance_offset_step",
    "LeaningParams",
    "feedforward_gains",
    "leaning_control",
    "leaning_states",
    "pole_placement_gains",
    "tail_torque",
    "toppling_time_constant",
    "wheel_velocity_gain",
]


@dataclass(frozen=True)
class LeaningParams:
    """Table 4.1 (crouch), SI."""

    mass: float = 0.111
    """m, kg."""
    i1: float = 1.2e-4
    """Chassis moment of inertia, kg m^2."""
    i2: float = 3.3e-5
    """Reaction wheel moment of inertia, kg m^2."""
    i3: float = 5e-7
    """Leg motor rotor moment of inertia, kg m^2."""
    r_min: float = 0.090
    """Crouched CG-to-foot distance, m."""
    r_max: float = 0.234
    """Extended CG-to-foot distance, m."""
    gravity: float = 9.81
    """g, m/s^2."""
    theta_max: float = 0.218
    """Largest angle from which the robot can recover balance at rest, rad."""


def _inertia_about_foot(p: LeaningParams, r: float) -> float:
    return p.mass * r * r + p.i1 + p.i2 + p.i3


def toppling_time_constant(p: LeaningParams, r: float) -> float:
    """T_t = sqrt((m r^2 + I1 + I2 + I3) / (m r g)), s (section 4.2; 0.10 s crouched)."""
    return math.sqrt(_inertia_about_foot(p, r) / (p.mass * r * p.gravity))


def wheel_velocity_gain(p: LeaningParams, r: float) -> float:
    """G_omega = -I2 / (m r^2 + I1 + I2 + I3), 1 (section 4.2; -0.032 crouched)."""
    return -p.i2 / _inertia_about_foot(p, r)


@dataclass(frozen=True)
class LeaningGains:
    """Feedback gains of eq. 4.3 and feedforward gains of eq. 4.5."""

    k_dd: float
    k_d: float
    k_m: float
    alpha1: float = 0.0
    alpha2: float = 0.0
    alpha3: float = 0.0


def pole_placement_gains(l1: float, l2: float, l3: float) -> tuple[float, float, float]:
    """(k_dd, k_d, k_m) placing the closed-loop poles of eq. 4.4 at l1, l2, l3 (1/s):
    ``k_dd = l1 + l2 + l3``, ``k_d = -(l1 l2 + l2 l3 + l1 l3)``, ``k_m = l1 l2 l3``."""
    return l1 + l2 + l3, -(l1 * l2 + l2 * l3 + l1 * l3), l1 * l2 * l3


def feedforward_gains(m1: float, m2: float, m3: float) -> tuple[float, float, float]:
    """(alpha1, alpha2, alpha3) putting the zeros of eq. 4.5 at m1, m2, m3 (1/s)."""
    prod = m1 * m2 * m3
    return (m1 * m2 + m2 * m3 + m1 * m3) / prod, (m1 + m2 + m3) / prod, 1.0 / prod


def leaning_states(
    theta: float, theta_dot: float, q2_dot: float, t_t: float, g_omega: float
) -> tuple[float, float, float]:
    """Eq. 4.2: ``M = T_t^2 (theta_dot - G_omega q2_dot)``, ``M' = theta``,
    ``M'' = theta_dot`` (rad s, rad, rad/s), from the lean (rad), its rate and the wheel's
    rate relative to the body (rad/s)."""
    return t_t * t_t * (theta_dot - g_omega * q2_dot), theta, theta_dot


def leaning_control(
    states: tuple[float, float, float],
    gains: LeaningGains,
    m_c: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
) -> float:
    """Eq. 4.3: ``M''' = k_dd M'' + k_d M' + k_m (M - u)`` with the feedforward
    ``u = M_c - alpha1 M_c' + alpha2 M_c'' - alpha3 M_c'''`` (``m_c`` = M_c and its first
    three derivatives; all zero to balance upright). Returns M''' = theta'' (rad/s^2)."""
    m, m1, m2 = states
    u = m_c[0] - gains.alpha1 * m_c[1] + gains.alpha2 * m_c[2] - gains.alpha3 * m_c[3]
    return gains.k_dd * m2 + gains.k_d * m1 + gains.k_m * (m - u)


def tail_torque(p: LeaningParams, r: float, theta: float, theta_ddot: float) -> float:
    """Eq. 4.1 solved for the wheel torque that gives ``theta'' = theta_ddot`` (N m):
    ``q2c'' = (m r g sin(theta) - H11 theta'') / H12``, ``tau = H21 theta'' + H22 q2c''`` with
    ``H11 = m r g T_t^2`` and ``H12 = H21 = H22 = -G_omega H11``. ``tau`` acts on the wheel
    (the q2 joint); the chassis feels ``-tau``, which is what this project's
    ``ControllerOutput.tail_torque`` (on the chassis, about +y) takes."""
    t_t = toppling_time_constant(p, r)
    h11 = p.mass * r * p.gravity * t_t * t_t
    h12 = -wheel_velocity_gain(p, r) * h11
    q2_ddot = (p.mass * r * p.gravity * math.sin(theta) - h11 * theta_ddot) / h12
    return h12 * theta_ddot + h12 * q2_ddot


def balance_offset_step(
    offset: float, m: float, gains: LeaningGains, dt: float, tau: float, limit: float
) -> float:
    """One step of the balance offset observer (section 4.2, after [20]): the new estimate of
    the error of the estimated vertical (rad), from the scaled angular momentum ``m`` (rad s).

    Why M tells the offset: if the pitch estimate reads ``e`` more than the truth, eq. 4.3
    settles with the robot truly upright (M' = sin theta must be 0 for M to stay put) and the
    wheel spinning, at ``M = -k_d e / k_m`` (about -e / 4 with the -12 poles). So
    ``-(k_m / k_d) M`` is the offset still uncorrected; the observer integrates it with time
    constant ``tau`` (s), slow beside the balance poles as the drift is assumed slow. The
    caller subtracts the estimate from the pitch it feeds the controller, which drives that
    wheel speed back to zero. Clamped to +-``limit`` (rad)."""
    rate = -(gains.k_m / gains.k_d) * m / tau
    return min(max(offset + rate * dt, -limit), limit)
