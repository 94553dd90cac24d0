"""Stance velocity observer and liftoff velocity: the velocity half of SHOVE (thesis section
3.2, "Velocity Estimation"). Pure code, one update per firmware tick.

Leg extension dynamics with states ``l`` and ``l_dot``, driven by the modelled foot force and
corrected by the leg encoder:

    F_foot = MA[theta_leg] (1 - K_f) f_spring(theta_spring)
    e = l_enc[theta_leg] - l
    l[t+1] = l[t] + l_dot[t] dt + K_l e
    l_dot[t+1] = l_dot[t] + (F_foot / m - g cos(theta)) dt + K_i e

(the thesis writes ``+ g`` with its own sign of g and neglects the cosine). Two deliberate
departures: the dry friction acts against the motion, ``(1 - K_f)`` while extending and
``(1 + K_f)`` while compressing (the thesis' form holds for extension only), and ``m`` is the
mass the spring carries (the robot without its foot). At liftoff
``v_LO = R [0, 0, l_dot] + R (omega x [0, 0, l]) + [v_bx, 0, 0]``; in the plane with the body
z axis ``(sin theta, cos theta)`` and x axis ``(cos theta, -sin theta)``:
``v_LO = l_dot b_z + l omega b_x + (v_bx, 0)``. As SHOVE ran on the robot
(docs/robot.md), ``l_dot`` is the peak leg velocity of the stance's
last 20 ms; and since the foot, at rest on the ground, is jerked to the body's speed when the
leg hits full extension (an inelastic takeoff, section 2.2), the CG keeps the share
``(m - m_foot) / m`` of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .leg_model import LegLookup, LegParams, mechanical_advantage, spring_torque

__all__ = ["ObserverParams", "StanceObserver", "cg_velocity_from_leg", "cg_velocity_from_leg_3d"]


@dataclass(frozen=True)
class ObserverParams:
    """Observer gains and model (SI)."""

    leg: LegParams = field(default_factory=LegParams)
    """The leg's lookup tables and spring model (calibrated on the test stand, Fig. 3.4)."""
    mass: float = 0.106
    """Mass carried by the leg spring (robot without the foot), kg."""
    gravity: float = 9.81
    """g, m/s^2."""
    k_l: float = 0.3
    """K_l: leg length correction per tick, 1."""
    k_i: float = 50.0
    """K_i: leg velocity correction per metre of encoder error per tick, 1/s (with K_l, an
    alpha-beta filter: alpha = 0.3, beta = K_i dt = 0.05 at 1 kHz)."""
    bias_vx: float = 0.0
    """v_bx: horizontal liftoff velocity bias term, m/s (tuned on the robot)."""
    damping: float = 0.5
    """Viscous leg damping identified on the test stand (Fig. 3.4), N s/m."""
    foot_mass: float = 0.005
    """Mass jerked into motion at takeoff (the foot), kg."""
    peak_window: float = 0.020
    """Window of the peak leg velocity used at liftoff, s."""


def cg_velocity_from_leg_3d(
    leg_length: float, leg_rate: float, roll: float, pitch: float, rate_x: float, rate_y: float
) -> tuple[float, float, float]:
    """CG velocity (vx, vy, vz) in m/s of a robot pivoting on a fixed foot, in the heading
    frame (world axes turned by the yaw): section 3.2's ``R [0, 0, l_dot] + R (omega x [0, 0,
    l])`` with ``R = Rx(roll) Ry(pitch)`` (ZXY, yaw taken out) and ``omega x [0, 0, l] = (l
    omega_y, -l omega_x, 0)``. Leg length (m), rate (m/s), roll and pitch (rad), body rates
    about x and y (rad/s). The planar robot's :func:`cg_velocity_from_leg` is this at roll =
    omega_x = 0."""
    s, c = math.sin(pitch), math.cos(pitch)
    # Ry(pitch) (l omega_y, -l omega_x, l_dot), written as the planar robot's
    vx = leg_rate * s + leg_length * rate_y * c
    vz = leg_rate * c - leg_length * rate_y * s
    vy = -(leg_length * rate_x)
    if roll == 0.0:  # the planar robot (and exactly its numbers)
        return vx, vy, vz
    sr, cr = math.sin(roll), math.cos(roll)
    return vx, cr * vy - sr * vz, sr * vy + cr * vz


def cg_velocity_from_leg(
    leg_length: float, leg_rate: float, pitch: float, pitch_rate: float
) -> tuple[float, float]:
    """CG velocity (vx, vz) in m/s of a robot pivoting on a fixed foot: ``l_dot b_z +
    l omega b_x`` with leg length (m), rate (m/s), pitch (rad), pitch rate (rad/s): the 3D
    :func:`cg_velocity_from_leg_3d` with roll and omega_x zero."""
    vx, _, vz = cg_velocity_from_leg_3d(leg_length, leg_rate, 0.0, pitch, 0.0, pitch_rate)
    return vx, vz


class StanceObserver:
    """The two-state leg observer; :meth:`start` at touchdown, :meth:`update` every tick."""

    def __init__(self, params: ObserverParams | None = None) -> None:
        self.params = params if params is not None else ObserverParams()
        self._lookup = LegLookup(self.params.leg)
        self.leg_length = self.params.leg.leg_max
        """l, m."""
        self.leg_rate = 0.0
        """l_dot, m/s."""
        self._recent: list[tuple[float, float]] = []
        self._t = 0.0

    def leg_length_from_encoder(self, crank_angle: float) -> float:
        """l_enc[theta_leg], m (lookup table)."""
        return self._lookup.leg_length(crank_angle)

    def start(self, crank_angle: float, velocity_along_leg: float) -> None:
        """Touchdown: l from the encoder, l_dot from the flight velocity along the leg."""
        self.leg_length = self.leg_length_from_encoder(crank_angle)
        self.leg_rate = velocity_along_leg
        self._recent: list[tuple[float, float]] = []
        self._t = 0.0

    def update(self, crank_angle: float, spring_twist: float, pitch: float, dt: float) -> None:
        """One observer step (encoders in rad, pitch estimate in rad, dt in s)."""
        p = self.params
        l_enc = self.leg_length_from_encoder(crank_angle)
        friction = p.leg.friction if self.leg_rate > 0.0 else -p.leg.friction
        force = (
            mechanical_advantage(p.leg, l_enc)
            * (1.0 - friction)
            * spring_torque(p.leg, spring_twist)
        )
        force -= p.damping * self.leg_rate
        e = l_enc - self.leg_length
        self.leg_length += self.leg_rate * dt + p.k_l * e
        self.leg_rate += (force / p.mass - p.gravity * math.cos(pitch)) * dt + p.k_i * e
        self._t += dt
        recent = self._recent
        recent.append((self._t, self.leg_rate))
        while recent[0][0] < self._t - p.peak_window:
            recent.pop(0)

    def liftoff_velocity(self, pitch: float, pitch_rate: float) -> tuple[float, float]:
        """v_LO (vx, vz), m/s, from the observer state and the IMU: the planar robot's
        :meth:`liftoff_velocity_3d` (roll and omega_x zero)."""
        vx, _, vz = self.liftoff_velocity_3d(0.0, pitch, 0.0, pitch_rate)
        return vx, vz

    def liftoff_velocity_3d(
        self, roll: float, pitch: float, rate_x: float, rate_y: float, bias_vy: float = 0.0
    ) -> tuple[float, float, float]:
        """v_LO (vx, vy, vz), m/s, in the heading frame: section 3.2's ``R [0, 0, l_dot] + R
        (omega x [0, 0, l]) + [v_bx, v_by, 0]`` (:func:`cg_velocity_from_leg_3d`) with the
        peak l_dot of the last ``peak_window`` and the CG's share of it; ``bias_vy``: v_by."""
        p = self.params
        peak = max((r for _, r in self._recent), default=self.leg_rate)
        vx, vy, vz = cg_velocity_from_leg_3d(self.leg_length, peak, roll, pitch, rate_x, rate_y)
        share = (p.mass) / (p.mass + p.foot_mass)
        return share * vx + p.bias_vx, share * vy + bias_vy, share * vz
