"""Launch and landing plans of thesis chapter 4 (sections 4.2-4.3), pure functions.

* the launch lean trajectory of Fig. 4.4 (piecewise cubic theta_c(t), six segments of constant
  jerk, scaled by a (rad/s^2) and T (s)), its dwell angle ``9 a T^2 / 8`` from ``8.5 T`` and the
  liftoff time ``317 T / 36`` where ``M = integral of theta = 0``;
* the jump planner (eqs. 4.6-4.8) and :func:`leap_plan`, the same planner solved without eq.
  4.6's approximations for where the touchdown plan really puts the foot;
* the leg push-off relations (eqs. 4.19, 4.20) and the leg-motor coupling correction
  (eqs. 4.21-4.22);
* the touchdown plan (eq. 4.12 with the -1 degree offset) and the balance limits
  (eqs. 4.13-4.14).

Constants of eqs. 4.19 and 4.20 are Salto-1P's measured ones; this simulator's leg differs and
would need its own (a later issue fits them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .leaning import LeaningParams, toppling_time_constant

__all__ = [
    "LAUNCH_SEGMENTS",
    "LeapFlight",
    "balance_angle_limit",
    "balance_velocity_limit",
    "coupling_correction",
    "jump_plan",
    "launch_lean",
    "launch_momentum_command",
    "launch_liftoff_time",
    "leap_flight",
    "leap_plan",
    "leg_angle_after_apex",
    "push_off_motor_angle",
    "touchdown_angle",
]

LAUNCH_SEGMENTS = (
    # (start / T, end / T, theta_c'' at the start (x a), theta_c''' (x a / T)): Fig. 4.4 table
    (0.0, 1.0, -1.0, 0.5),
    (1.0, 3.0, 1.0, -0.5),
    (3.0, 5.5, 0.0, 0.0),
    (5.5, 7.5, 0.0, 0.25),
    (7.5, 8.5, -1.5, 1.5),
    (8.5, math.inf, 0.0, 0.0),
)
"""The launch lean trajectory as data (the figure's "M_c'' initial" and its rate)."""


def launch_lean(t: float, a: float, T: float) -> tuple[float, float, float]:
    """(theta_c, its rate, its acceleration) of the launch lean at time t (s) from its start,
    for angular acceleration scale ``a`` (rad/s^2) and time scale ``T`` (s): exact integration
    of :data:`LAUNCH_SEGMENTS` from rest at theta = 0."""
    return launch_momentum_command(t, a, T)[1:]


def launch_momentum_command(t: float, a: float, T: float) -> tuple[float, float, float, float]:
    """The leaning controller's command along the launch: M_c and its first three
    derivatives, i.e. (integral of theta_c, theta_c, its rate, its acceleration) since eq. 4.2
    has M' = theta; from rest."""
    m = th = w = 0.0
    for t0n, t1n, acc0, jerk in LAUNCH_SEGMENTS:
        t0, t1 = t0n * T, t1n * T
        if t <= t0:
            break
        d = min(t, t1) - t0
        acc, j = acc0 * a, jerk * a / T
        m += th * d + w * d * d / 2.0 + acc * d**3 / 6.0 + j * d**4 / 24.0
        th += w * d + acc * d * d / 2.0 + j * d**3 / 6.0
        w += acc * d + j * d * d / 2.0
        if t < t1:
            return m, th, w, acc + j * d
    return m, th, w, 0.0


def launch_liftoff_time(T: float) -> float:
    """``317 T / 36`` (s): where M (the integral of theta) returns to zero after the dwell."""
    return 317.0 * T / 36.0


def jump_plan(
    x: float,
    z: float,
    x_c: float,
    z_c: float,
    v_zc: float,
    T: float,
    p: LeaningParams | None = None,
) -> tuple[float, float, float]:
    """Eqs. 4.6-4.8: liftoff horizontal velocity (m/s), lean angle (rad) and trajectory scale a
    (rad/s^2) that land the foot at (x_c, z_c) from (x, z) (m) with liftoff vz ``v_zc``.

    Eq. 4.6 read as ``v_xc = (x_c - x) g v_zc / (2 r_max g + v_zc^2 + v_zc sqrt(v_zc^2 -
    2 (z_c - z) g))``: the flight time ``(v_zc + sqrt(...)) / g`` plus the CG's offsets from the
    foot, ``r_max theta`` at liftoff and at touchdown (small angles).
    """
    p = p if p is not None else LeaningParams()
    g = p.gravity
    disc = v_zc * v_zc - 2.0 * (z_c - z) * g
    if disc < 0.0:
        raise ValueError(f"liftoff vz {v_zc} m/s cannot reach {z_c - z:.2f} m higher")
    v_xc = (x_c - x) * g * v_zc / (2.0 * p.r_max * g + v_zc * v_zc + v_zc * math.sqrt(disc))
    theta_c = math.atan(v_xc / v_zc)
    return v_xc, theta_c, 8.0 * theta_c / (9.0 * T * T)


@dataclass(frozen=True)
class LeapFlight:
    """The flight a leap plan assumes (:func:`leap_flight`), SI, world frame (x forward, z up).

    ``liftoff_cg`` (m): the CG when the foot leaves; ``velocity`` (m/s): at liftoff;
    ``flight_time`` (s): liftoff to touchdown; ``touchdown_angle`` (rad): eq. 4.12's, with the
    offset; ``touchdown_leg`` (m): CG to foot at touchdown; ``foot_x`` (m): where the foot lands.
    """

    liftoff_cg: tuple[float, float]
    velocity: tuple[float, float]
    flight_time: float
    touchdown_angle: float
    touchdown_leg: float
    foot_x: float

    def cg_at(self, t: float, gravity: float = 9.81) -> tuple[float, float]:
        """The CG t s after liftoff (m): the ballistic parabola."""
        (x, z), (vx, vz) = self.liftoff_cg, self.velocity
        return x + vx * t, z + vz * t - 0.5 * gravity * t * t


def leap_flight(
    x: float,
    z: float,
    z_c: float,
    v_xc: float,
    v_zc: float,
    p: LeaningParams | None = None,
    *,
    r_liftoff: float,
    r_touchdown: Callable[[float], float],
    touchdown_offset: float = math.radians(-1.0),
) -> LeapFlight:
    """The flight of a leap from the foot at (x, z) (m) with liftoff velocity (v_xc, v_zc)
    (m/s) onto ground at height ``z_c`` (m), followed without eq. 4.6's approximations: the CG
    leaves ``r_liftoff`` (m) from the foot at the lean ``atan(v_xc / v_zc)`` (eq. 4.7), flies
    ballistically, and touches down with the leg ``r_touchdown(v_z)`` long (m; eq. 4.20's leg
    after apex) at eq. 4.12's angle for the touchdown velocity, plus ``touchdown_offset``
    (rad). Raises ValueError if v_zc cannot reach that height."""
    p = p if p is not None else LeaningParams()
    g = p.gravity
    th = math.atan(v_xc / v_zc)
    x_lo, z_lo = x + r_liftoff * math.sin(th), z + r_liftoff * math.cos(th)
    r_td, th_td = r_touchdown(-v_zc), 0.0
    for _ in range(3):  # the landing height depends on the angle, the angle on the time
        disc = v_zc * v_zc - 2.0 * g * (z_c + r_td * math.cos(th_td) - z_lo)
        if disc < 0.0:
            raise ValueError(f"liftoff vz {v_zc} m/s cannot reach {z_c - z:.2f} m higher")
        t_f = (v_zc + math.sqrt(disc)) / g
        vz_td = v_zc - g * t_f
        r_td = r_touchdown(vz_td)
        th_td = touchdown_angle(v_xc, min(vz_td, -0.5), p=p, offset=touchdown_offset)
    foot_x = x_lo + v_xc * t_f - r_td * math.sin(th_td)
    return LeapFlight((x_lo, z_lo), (v_xc, v_zc), t_f, th_td, r_td, foot_x)


def leap_plan(
    x: float,
    z: float,
    x_c: float,
    z_c: float,
    v_zc: float,
    T: float,
    p: LeaningParams | None = None,
    *,
    r_liftoff: float,
    r_touchdown: Callable[[float], float],
    touchdown_offset: float = math.radians(-1.0),
) -> tuple[float, float, float]:
    """Eqs. 4.6-4.8 without eq. 4.6's small angles and its mirror-image landing: the liftoff
    horizontal velocity (m/s), lean (rad) and scale a (rad/s^2) that put the foot at
    (x_c, z_c) from (x, z) (m) with liftoff vz ``v_zc`` (m/s), along :func:`leap_flight`.

    Eq. 4.6 puts the landing foot ``r_max theta_c`` ahead of the CG, where eq. 4.12 puts it
    nearer (a 0.30 m leap of this robot at vz 2.2 m/s lands ~1.7 cm short). The one unknown,
    v_xc, is found by the secant method from eq. 4.6's value. Raises ValueError if vz cannot
    reach the target's height.
    """

    def miss(v_xc: float) -> float:
        flight = leap_flight(
            x,
            z,
            z_c,
            v_xc,
            v_zc,
            p,
            r_liftoff=r_liftoff,
            r_touchdown=r_touchdown,
            touchdown_offset=touchdown_offset,
        )
        return flight.foot_x - x_c

    v0 = jump_plan(x, z, x_c, z_c, v_zc, T, p)[0]
    v1 = v0 * 1.05 + 1e-3
    f0, f1 = miss(v0), miss(v1)
    for _ in range(20):
        if abs(f1) < 1e-6 or f1 == f0:
            break
        v0, v1, f0 = v1, v1 - f1 * (v1 - v0) / (f1 - f0), f1
        f1 = miss(v1)
    theta_c = math.atan(v1 / v_zc)
    return v1, theta_c, 8.0 * theta_c / (9.0 * T * T)


def push_off_motor_angle(r_dot_c: float, slope: float = 17.0, offset: float = 18.5) -> float:
    """Eq. 4.19 with Salto-1P's numbers: ``q3c = 17 (rad s/m) r_c + 18.5 rad``, the leg motor
    angle for liftoff leg speed ``r_dot_c`` (m/s)."""
    return slope * r_dot_c + offset


def leg_angle_after_apex(v_z: float, slope: float = -10.0, offset: float = 25.0) -> float:
    """Eq. 4.20: leg motor angle in flight after apex, ``q3c = -10 v_z + 25`` rad (v_z < 0
    falling, m/s; Salto-1P's constants by default): the faster the fall, the longer the leg at
    touchdown."""
    return slope * v_z + offset


def coupling_correction(v_xc: float, q3c: float, p: LeaningParams | None = None) -> float:
    """Eqs. 4.21-4.22: ``Delta theta = -sign(v_xc) G_omega3 (q3c - 30)`` (rad) with
    ``G_omega3 = -I3 / (m r_min^2 + I1 + I2 + I3)`` (~ -5e-4): the lean added for forward jumps
    because the leg motor's reaction saturates the wheel."""
    p = p if p is not None else LeaningParams()
    g3 = -p.i3 / (p.mass * p.r_min**2 + p.i1 + p.i2 + p.i3)
    return -math.copysign(1.0, v_xc) * g3 * (q3c - 30.0) if v_xc != 0.0 else 0.0


def touchdown_angle(
    v_x: float,
    v_z: float,
    r: float | None = None,
    p: LeaningParams | None = None,
    offset: float = math.radians(-1.0),
) -> float:
    """Eq. 4.12: ``theta_c = -T_t v_x / (r - T_t v_z)`` (rad) for the touchdown velocity
    (v_x, v_z < 0) (m/s), ``r = r_min``, plus the -1 degree offset that compensates the leg
    motor's retraction kick (section 4.3)."""
    p = p if p is not None else LeaningParams()
    r = p.r_min if r is None else r
    t_t = toppling_time_constant(p, r)
    return -t_t * v_x / (r - t_t * v_z) + offset


def balance_angle_limit(v_z: float, r: float | None = None, p: LeaningParams | None = None):
    """Eq. 4.13: the largest touchdown angle error that can still be balanced, rad:
    ``r theta_max / (r - T_t v_z)`` (0.040 rad at r_min and v_z = -4 m/s)."""
    p = p if p is not None else LeaningParams()
    r = p.r_min if r is None else r
    return r * p.theta_max / (r - toppling_time_constant(p, r) * v_z)


def balance_velocity_limit(r: float | None = None, p: LeaningParams | None = None) -> float:
    """Eq. 4.14: the largest horizontal velocity error at touchdown that can still be
    balanced, ``r theta_max / T_t`` (m/s; ~0.20 at r_min)."""
    p = p if p is not None else LeaningParams()
    r = p.r_min if r is None else r
    return r * p.theta_max / toppling_time_constant(p, r)
