"""Salto-1P's series-elastic, variable-mechanical-advantage leg, as pure functions.

The leg (thesis section 1.4 and section 3.2 "Velocity Estimation"; section 4.2 "Robot Model"):
the leg motor turns, through a 25:1 gearbox, one end of a torsional spring whose other end
drives the input crank of an eight-bar straight-line linkage. The linkage moves the foot along
the leg axis through the CG. Its mechanical advantage ``MA = d theta_crank / d l`` (foot force
per crank torque, rad/m) is low crouched and high extended (SE+MA, section 1.4).

Quantities (SI):

* ``l``: CG-to-foot distance, from ``leg_min`` (crouched) to ``leg_max`` (extended), m.
* ``theta_crank(l)``: crank angle, zero crouched, rad. What the leg linkage encoder reads.
* ``q3``: leg motor angle, motor side, zero where the spring is relaxed with the leg crouched,
  rad. The motor encoder reads it.
* ``theta_spring = q3 / G - theta_crank(l)``: spring twist, rad; positive pushes the foot out
  (the thesis' ``theta_spring`` of section 3.2, sign chosen so that a loaded leg is positive).
* spring torque ``f_spring(theta) = k1 theta + k2 theta |theta|`` (N m), the quadratic model of
  section 3.2 with ``k1 = 0.384 N m/rad``, ``k2 = 0.0293 N m/rad^2``
  (docs/robot.md).
* foot force along the leg ``F = MA(l) f_spring(theta_spring)`` (N), before friction; the
  thesis' observer uses ``F_foot = MA (1 - K_f) f_spring`` (section 3.2).

The linkage shape is not published. ``MA(l) = ma_crouched + (ma_extended - ma_crouched) u^p``
with ``u = (l - leg_min) / (leg_max - leg_min)``; the crank angle is its integral. The defaults
were tuned so that hopping at 3 m/s gives ~70 ms stances and ~14 g peaks (section 1.4);
``hopper experiment hop-in-place`` measures them. The effective stiffness at touchdown,
``MA^2 k1`` ~ 300 N/m, is higher than the thesis' ~140 N/m (section 3.3, foam): with the
published spring and a 140 N/m leg the stance would last ~100 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "LegLookup",
    "LegParams",
    "crank_angle",
    "leg_length_from_crank",
    "mechanical_advantage",
    "motor_angle_at_rest",
    "spring_energy",
    "spring_torque",
    "spring_twist",
    "spring_twist_for_energy",
]


@dataclass(frozen=True)
class LegParams:
    """Leg transmission and spring (SI units)."""

    leg_min: float = 0.090
    """CG-to-foot distance crouched (hard stop), m (Table 4.1 r_min)."""
    leg_max: float = 0.234
    """CG-to-foot distance extended (hard stop), m (Table 4.1 r_max)."""
    gear_ratio: float = 25.0
    """Leg motor gearbox ratio G, 1 (section 4.2: 25:1)."""
    spring_k1: float = 0.384
    """Torsional spring linear coefficient, N m/rad."""
    spring_k2: float = 0.0293
    """Torsional spring quadratic coefficient, N m/rad^2."""
    ma_crouched: float = 7.0
    """Mechanical advantage d theta_crank / d l at leg_min, rad/m (low: SE+MA)."""
    ma_extended: float = 30.0
    """Mechanical advantage at leg_max, rad/m (high)."""
    ma_exponent: float = 2.0
    """Shape exponent p of MA(u) = ma_crouched + (ma_extended - ma_crouched) u^p, 1."""
    friction: float = 0.2
    """Dry friction coefficient K_f of the linkage: the foot force is MA f_spring (1 - K_f)
    while extending and (1 + K_f) while compressing (section 3.2), 1."""

    @property
    def stroke(self) -> float:
        """leg_max - leg_min, m."""
        return self.leg_max - self.leg_min


def _u(p: LegParams, leg_length: float) -> float:
    u = (leg_length - p.leg_min) / (p.leg_max - p.leg_min)
    return 0.0 if u < 0.0 else 1.0 if u > 1.0 else u


def mechanical_advantage(p: LegParams, leg_length: float) -> float:
    """MA(l) = d theta_crank / d l, rad/m (foot force per spring torque), clamped to the stroke."""
    return p.ma_crouched + (p.ma_extended - p.ma_crouched) * _u(p, leg_length) ** p.ma_exponent


def crank_angle(p: LegParams, leg_length: float) -> float:
    """theta_crank(l) = integral of MA from leg_min to l, rad (clamped to the stroke)."""
    u = _u(p, leg_length)
    e = p.ma_exponent
    return p.stroke * (p.ma_crouched * u + (p.ma_extended - p.ma_crouched) * u ** (e + 1) / (e + 1))


def leg_length_from_crank(p: LegParams, theta_crank: float) -> float:
    """Inverse of :func:`crank_angle` (what firmware gets from the leg encoder), m.

    theta_crank is monotonic in l, so a few Newton steps from a linear guess converge.
    Values outside the stroke clamp to leg_min / leg_max.
    """
    top = crank_angle(p, p.leg_max)
    if theta_crank <= 0.0:
        return p.leg_min
    if theta_crank >= top:
        return p.leg_max
    lo, hi = p.leg_min, p.leg_max
    length = lo + (hi - lo) * theta_crank / top
    for _ in range(20):
        err = crank_angle(p, length) - theta_crank
        if abs(err) < 1e-12:
            break
        length -= err / mechanical_advantage(p, length)
        length = lo if length < lo else hi if length > hi else length
    return length


def motor_angle_at_rest(p: LegParams, leg_length: float) -> float:
    """Motor angle q3 that leaves the spring relaxed at leg length l: G theta_crank(l), rad."""
    return p.gear_ratio * crank_angle(p, leg_length)


def spring_twist(p: LegParams, motor_angle: float, leg_length: float) -> float:
    """theta_spring = q3 / G - theta_crank(l), rad (positive pushes the foot out)."""
    return motor_angle / p.gear_ratio - crank_angle(p, leg_length)


def spring_torque(p: LegParams, twist: float) -> float:
    """f_spring(theta) = k1 theta + k2 theta |theta|, N m (section 3.2 quadratic model)."""
    return p.spring_k1 * twist + p.spring_k2 * twist * abs(twist)


def spring_energy(p: LegParams, twist: float) -> float:
    """Elastic energy at twist theta: k1 theta^2 / 2 + k2 |theta|^3 / 3, J."""
    a = abs(twist)
    return 0.5 * p.spring_k1 * a * a + p.spring_k2 * a * a * a / 3.0


def spring_twist_for_energy(p: LegParams, energy: float) -> float:
    """The positive twist that stores ``energy`` (J), rad (Newton on the cubic)."""
    if energy <= 0.0:
        return 0.0
    th = math.sqrt(2.0 * energy / p.spring_k1)
    for _ in range(6):
        th -= (spring_energy(p, th) - energy) / spring_torque(p, th)
    return th


class LegLookup:
    """Firmware-style lookup table indexed by the leg encoder (section 3.2: the observer's
    ``l_enc[theta_leg]`` and ``MA[theta_leg]`` tables), linear interpolation between entries.

    ``size`` entries over the crank's range; 1024 keeps the interpolation error below 1 um.
    """

    def __init__(self, p: LegParams, size: int = 1024) -> None:
        self.params = p
        self._top = crank_angle(p, p.leg_max)
        self._step = self._top / (size - 1)
        self._inv_step = 1.0 / self._step
        self._length = [leg_length_from_crank(p, i * self._step) for i in range(size)]
        self._length.append(p.leg_max)  # guard entry for the top index
        self._last = size - 1

    def leg_length(self, theta_crank: float) -> float:
        """Leg length for a leg-encoder crank angle, m (clamped to the stroke)."""
        if theta_crank <= 0.0:
            return self.params.leg_min
        f = theta_crank * self._inv_step
        i = int(f)
        if i >= self._last:
            return self.params.leg_max
        a = self._length[i]
        return a + (self._length[i + 1] - a) * (f - i)
