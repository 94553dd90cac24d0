"""The robot's actuators for one physics step, as pure functions: the series-elastic leg force,
the leg motor and the tail motor's torque-speed limit.

One model, two simulators: the planar one's Python physics loop
(``Simulation._step_python``) and the 3D one (``sim3d``) call these; the planar one's compiled
loop (``_physics_loop.c``, ``finish_step``) computes the same operations in the same order
(``tests/test_physics_loop.py`` holds the two planar loops to the same trajectory bit for bit,
so these functions are held to the C). Change them together.

The model (:mod:`onboard.leg_model`, thesis section 3.2 and 4.2): the motor turns, through
the gearbox, one end of the quadratic torsional spring whose other end drives the linkage's
crank; the foot force along the leg is the spring torque times the linkage's mechanical
advantage, less a dry friction K_f |F| against the leg speed (ramped over ``v_fric``) and a
viscous damping. The motor (rotor inertia I_3) follows its commanded angle with a PD driver
limited by its torque-speed line, integrated implicitly, with hard stops; its reaction torque
acts on the chassis. The tail motor's torque is limited by its own torque-speed line (back-EMF)
when the drive and the wheel's speed relative to the chassis agree.

:func:`leg_physics` binds a :class:`~sim2d.SimParams`' constants into closures (their reads
then cost what a local's does: these run 2000 times per simulated second).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from ._params import SimParams

__all__ = ["LegPhysics", "leg_physics"]


class LegPhysics(NamedTuple):
    """The per-step functions of one robot (all SI: m, m/s, rad, rad/s, N, N m).

    * ``crank(leg) -> (ma, th_c)``: the linkage's mechanical advantage (rad/m) and crank angle
      (rad) at leg length ``leg`` (``onboard.leg_model.mechanical_advantage`` and
      ``crank_angle``, clamped to the stroke).
    * ``leg_force(q, th_c, ma, leg_rate) -> (force, tau_s)``: the force along the leg (N,
      positive pushes the foot out of the body and the body away from the foot) and the spring
      torque (N m) for motor angle ``q`` (rad, motor side) and leg speed ``leg_rate`` (m/s).
    * ``leg_motor(q, qd, q_cmd, limp, tau_s) -> (q, qd, m_react)``: the motor angle (rad) and
      rate (rad/s) after one step toward ``q_cmd`` (``limp``: the driver is off), and the
      rotor's reaction torque on the chassis about body +y (N m).
    * ``tail_torque(ut, w_rel) -> ut``: the torque on the chassis about body +y (N m; the wheel
      gets its opposite) that the tail motor gives for the command ``ut`` at wheel speed
      ``w_rel`` relative to the chassis about +y (rad/s).
    """

    crank: Callable[[float], tuple[float, float]]
    leg_force: Callable[[float, float, float, float], tuple[float, float]]
    leg_motor: Callable[[float, float, float, bool, float], tuple[float, float, float]]
    tail_torque: Callable[[float, float], float]


def leg_physics(p: SimParams) -> LegPhysics:
    """The actuator functions of the robot of ``p`` (its leg, leg motor, tail motor and ``dt``)."""
    lp = p.leg
    dt = p.dt
    lmin, span = lp.leg_min, lp.leg_max - lp.leg_min
    ma0, dma, ma_e = lp.ma_crouched, lp.ma_extended - lp.ma_crouched, lp.ma_exponent
    ma_e1 = lp.ma_exponent + 1.0
    k1, k2, kf = lp.spring_k1, lp.spring_k2, lp.friction
    inv_gear = 1.0 / lp.gear_ratio
    c_leg, v_fric = p.leg_damping, p.leg_friction_speed
    i3, m_stall, m_free = p.leg_motor_inertia, p.leg_motor_stall_torque, p.leg_motor_free_speed
    kp, kd = p.leg_motor_kp, p.leg_motor_kd
    q_lo, q_hi = p.leg_motor_angle_min, p.leg_motor_angle_max
    unsat_den = i3 + dt * kd + dt * dt * kp
    sat_den = i3 + dt * m_stall / m_free
    stall, inv_free = p.tail_stall_torque, 1.0 / p.tail_free_speed

    def crank(leg: float) -> tuple[float, float]:
        u = (leg - lmin) / span
        u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
        return ma0 + dma * u**ma_e, span * (ma0 * u + dma * u**ma_e1 / ma_e1)

    def leg_force(q: float, th_c: float, ma: float, leg_rate: float) -> tuple[float, float]:
        twist = q * inv_gear - th_c
        tau_s = k1 * twist + k2 * twist * abs(twist)
        f_spring = ma * tau_s
        # dry friction ~ K_f |F| against the leg speed, viscous damping
        force = f_spring - kf * abs(f_spring) * leg_rate / (abs(leg_rate) + v_fric)
        force -= c_leg * leg_rate
        return force, tau_s

    def leg_motor(
        q: float, qd: float, q_cmd: float, limp: bool, tau_s: float
    ) -> tuple[float, float, float]:
        # I3 q'' = u_m - tau_s / G, u_m = PD, torque-speed line; implicit
        load = tau_s * inv_gear
        if limp:
            qd_new = (i3 * qd - dt * load) / i3
        else:
            qd_new = (i3 * qd + dt * (kp * (q_cmd - q) - load)) / unsat_den
            u_m = kp * (q_cmd - q - qd_new * dt) - kd * qd_new
            u_hi = m_stall * (1.0 - qd_new / m_free) if qd_new > 0.0 else m_stall
            u_lo = -m_stall * (1.0 + qd_new / m_free) if qd_new < 0.0 else -m_stall
            if u_m > u_hi:  # saturated forward: I3 (v1 - v0)/dt = stall (1 - v1/free) - L
                qd_new = (i3 * qd + dt * (m_stall - load)) / sat_den
            elif u_m < u_lo:
                qd_new = (i3 * qd + dt * (-m_stall - load)) / sat_den
        q += qd_new * dt
        if q > q_hi:
            q, qd_new = q_hi, 0.0
        elif q < q_lo:
            q, qd_new = q_lo, 0.0
        return q, qd_new, -i3 * (qd_new - qd) / dt

    def tail_torque(ut: float, w_rel: float) -> float:
        if ut != 0.0:
            # the motor drives the wheel with -u; back-EMF limits it when -u and w_rel agree
            if -ut * w_rel > 0.0:
                lim = stall * (1.0 - abs(w_rel) * inv_free)
                if lim < 0.0:
                    lim = 0.0
            else:
                lim = stall
            if ut > lim:
                ut = lim
            elif ut < -lim:
                ut = -lim
        return ut

    return LegPhysics(crank, leg_force, leg_motor, tail_torque)
