"""Deadbeat foot placement hopping controller (DFPHC), thesis chapter 2, pure code.

Two parts (section 2.2):

* the velocity planner: the takeoff velocity that carries the robot from its upcoming foot
  placement ``p_l`` to the target ``p_t`` (:func:`flight_time`, :func:`planned_takeoff_velocity`);
* the velocity controller: touchdown conditions that turn the touchdown velocity ``v_i`` into the
  planned takeoff velocity ``v_t``, as third-order Taylor polynomials fitted to simulated stances
  (eq. 2.1 gives the thesis' f_theta) and centred at hopping in place with ``-v_iz = v_oz = 3.3``
  m/s (0.55 m apex).

Planar subset (the simulator is planar): variables ``a = v_ix``, ``c = v_iz + 3.3``,
``b = v_tx``, ``d = v_tz - 3.3``. ``f_theta`` is odd in (a, b) jointly (section 2.2 symmetry:
``f_theta(-v_ix, v_iz, -v_tx, v_tz) = -f_theta(...)``), so only monomials of odd total degree
in a and b appear; the thrust function is even in (a, b). The thesis' third output is the
touchdown leg length; on this robot the push-off is a leg motor angle sent at touchdown, so the
second fitted function is ``f_push``: motor angle above the relaxed touchdown angle, rad.

Tail wheel (beyond the thesis): in flight the tail holds the body at the touchdown angle, so
the wheel carries the angular momentum the last stance left the robot with (tens of rad/s); the
stance's tail brake hands it back to the body, which shifts the takeoff velocity by ~0.0025
m/s per rad/s (0.04 m/s at the random walk's typical 17 rad/s, worth 0.2 degrees of touchdown
angle). The thesis neglected the tail's momentum (section 2.2). Here the wheel speed at
touchdown ``w`` (relative to the chassis, rad/s) enters f_theta linearly,
``f_theta(a, c, b, d) + w/100 * g(a, c, b, d)`` with ``g`` even in (a, b) and of degree <= 2, and
a third fitted function, ``f_spin``, predicts the wheel speed at the NEXT touchdown from the
stance's touchdown and takeoff velocities and its own touchdown wheel speed (the angular
momentum about the CG at takeoff over the wheel inertia; the body is held still in flight).
A model without these coefficients (zeros) is the thesis' controller.

Sign convention (as everywhere here): pitch is about +y, positive puts the foot behind the CG.
Eq. 2.1's linear terms, ``-0.2071 v_ix + 0.078 v_tx``, are in the same convention (moving
forward needs a negative pitch: the foot ahead).
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from importlib import resources

__all__ = [
    "CENTER_VZ",
    "DfphcModel",
    "flight_time",
    "load_default_model",
    "planned_takeoff_velocity",
    "push_monomials",
    "theta_monomials",
    "wheel_monomials",
]

CENTER_VZ = 3.3
"""Taylor expansion point: -v_iz = v_oz = 3.3 m/s (hopping in place, 0.55 m apex)."""

_Exps = tuple[int, int, int, int]  # exponents of (a, c, b, d)


def _monomials(odd: bool) -> tuple[_Exps, ...]:
    out = []
    for degree in range(0, 4):
        for e in itertools.product(range(degree + 1), repeat=4):
            if sum(e) != degree:
                continue
            ab = e[0] + e[2]
            if (ab % 2 == 1) == odd:
                out.append(e)
    return tuple(out)


_THETA_MONOMIALS = _monomials(odd=True)
_PUSH_MONOMIALS = _monomials(odd=False)  # built once: the controller evaluates at 200 Hz
_WHEEL_MONOMIALS = tuple(e for e in _PUSH_MONOMIALS if sum(e) <= 2)

WHEEL_SCALE = 100.0
"""The wheel-speed variable is ``w / WHEEL_SCALE`` (w in rad/s)."""


def theta_monomials() -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of f_theta's monomials: odd in (v_ix, v_tx), degree <= 3 (16)."""
    return _THETA_MONOMIALS


def push_monomials() -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of f_push's monomials: even in (v_ix, v_tx), degree <= 3 (19)."""
    return _PUSH_MONOMIALS


def wheel_monomials() -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of the monomials multiplying the wheel speed in f_theta and
    f_spin: even in (v_ix, v_tx), degree <= 2 (9)."""
    return _WHEEL_MONOMIALS


def _powers(a: float, c: float, b: float, d: float) -> tuple[float, ...]:
    """1 and the first three powers of each variable, in the index order of :func:`_terms`."""
    a2, c2, b2, d2 = a * a, c * c, b * b, d * d
    return (1.0, a, a2, a2 * a, c, c2, c2 * c, b, b2, b2 * b, d, d2, d2 * d)


def _terms(exps: tuple[_Exps, ...], coeffs: tuple[float, ...]) -> tuple[tuple, ...]:
    """Each monomial as (coefficient, i, j, k): its value is ``p[i] * p[j] * p[k]`` of
    :func:`_powers`' ``p``, the non-unit factors in the order (a, c, b, d), padded with
    index 0 (1.0). Leaving out factors of 1.0 is exact, so :func:`_evaluate` gives the same
    floats as multiplying all four powers; it only skips the work."""
    out = []
    for k, e in zip(coeffs, exps, strict=True):
        idx = [3 * n + p for n, p in enumerate(e) if p > 0]
        out.append((k, *idx, *(0,) * (3 - len(idx))))
    return tuple(out)


def _evaluate(terms: tuple[tuple, ...], p: tuple[float, ...]) -> float:
    """Sum of the monomials ``terms`` (:func:`_terms`) at powers ``p``, left to right."""
    acc = 0.0
    for k, i, j, m in terms:
        acc += k * (p[i] * p[j] * p[m])
    return acc


@dataclass(frozen=True)
class DfphcModel:
    """Fitted velocity-controller polynomials (see module docstring).

    ``theta``: coefficients of :func:`theta_monomials` (rad per (m/s)^degree); ``push``:
    coefficients of :func:`push_monomials` (rad of motor angle per (m/s)^degree). The fit's
    validity box: |v_ix|, |v_tx| <= ``vx_max`` and touchdown / takeoff vz within
    ``vz_range`` (m/s); inputs are clamped to it.
    """

    theta: tuple[float, ...]
    push: tuple[float, ...]
    vx_max: float = 2.2
    vz_range: tuple[float, float] = (2.0, 4.4)
    source: str = ""
    """How the coefficients were made (command, grid, residuals)."""
    theta_wheel: tuple[float, ...] = (0.0,) * 9
    """f_theta's wheel-speed terms: coefficients of :func:`wheel_monomials` times
    ``w / WHEEL_SCALE``, rad."""
    spin: tuple[float, ...] = (0.0,) * 16
    """f_spin: wheel speed at the next touchdown over WHEEL_SCALE, coefficients of
    :func:`theta_monomials` (odd: the speed flips with the motion)."""
    spin_wheel: tuple[float, ...] = (0.0,) * 9
    """f_spin's terms in this touchdown's ``w / WHEEL_SCALE`` (:func:`wheel_monomials`)."""
    wheel_max: float = 60.0
    """Wheel speeds are clamped to +-this (the fit's range), rad/s."""

    def __post_init__(self) -> None:
        n_t, n_p, n_w = len(theta_monomials()), len(push_monomials()), len(wheel_monomials())
        if (
            len(self.theta) != n_t
            or len(self.push) != n_p
            or len(self.spin) != n_t
            or len(self.theta_wheel) != n_w
            or len(self.spin_wheel) != n_w
        ):
            raise ValueError(
                f"DFPHC model needs {n_t} theta, {n_p} push, {n_t} spin and {n_w} + {n_w} "
                f"wheel coefficients, got {len(self.theta)}, {len(self.push)}, "
                f"{len(self.spin)}, {len(self.theta_wheel)} and {len(self.spin_wheel)}"
            )
        coeffs = self.theta + self.push + self.spin + self.theta_wheel + self.spin_wheel
        if not all(math.isfinite(v) for v in coeffs):
            raise ValueError("DFPHC coefficients must be finite")

        # the polynomials as (coefficient, factor indices) tuples: the controller evaluates
        # them at 200 Hz through flight (not dataclass fields: derived, excluded from eq/repr)
        for name, coeffs, exps in (
            ("_theta_terms", self.theta, _THETA_MONOMIALS),
            ("_push_terms", self.push, _PUSH_MONOMIALS),
            ("_spin_terms", self.spin, _THETA_MONOMIALS),
            ("_theta_wheel_terms", self.theta_wheel, _WHEEL_MONOMIALS),
            ("_spin_wheel_terms", self.spin_wheel, _WHEEL_MONOMIALS),
        ):
            object.__setattr__(self, name, _terms(exps, coeffs))

    def _powers(self, v_ix: float, v_iz: float, v_tx: float, v_tz: float) -> tuple[float, ...]:
        """:func:`_powers` of the variables (a, c, b, d), inputs clamped to the fit's box."""
        lo, hi = self.vz_range
        m = self.vx_max
        # min(max(v, lo), hi) written out (the same value, NaN included; no builtin calls)
        a = -m if v_ix < -m else m if v_ix > m else v_ix
        b = -m if v_tx < -m else m if v_tx > m else v_tx
        c = (-hi if v_iz < -hi else -lo if v_iz > -lo else v_iz) + CENTER_VZ
        d = (lo if v_tz < lo else hi if v_tz > hi else v_tz) - CENTER_VZ
        return _powers(a, c, b, d)

    def _w(self, wheel: float) -> float:
        return min(max(wheel, -self.wheel_max), self.wheel_max) / WHEEL_SCALE

    def touchdown_pitch(
        self, v_ix: float, v_iz: float, v_tx: float, v_tz: float, wheel: float = 0.0
    ) -> float:
        """f_theta: touchdown pitch (rad) that turns touchdown velocity (v_ix, v_iz) into
        takeoff velocity (v_tx, v_tz) (m/s; v_iz < 0 falling), with the tail wheel turning at
        ``wheel`` rad/s relative to the chassis at touchdown."""
        p = self._powers(v_ix, v_iz, v_tx, v_tz)
        th = _evaluate(self._theta_terms, p)
        if wheel != 0.0:
            th += self._w(wheel) * _evaluate(self._theta_wheel_terms, p)
        return th

    def next_wheel_speed(
        self, v_ix: float, v_iz: float, v_ox: float, v_oz: float, wheel: float = 0.0
    ) -> float:
        """f_spin: tail wheel speed (rad/s, relative to the chassis) at the touchdown after the
        flight that follows a stance from (v_ix, v_iz) to (v_ox, v_oz) (m/s) that started with
        the wheel at ``wheel`` rad/s. Clamped to +-wheel_max."""
        p = self._powers(v_ix, v_iz, v_ox, v_oz)
        s = _evaluate(self._spin_terms, p)
        s += self._w(wheel) * _evaluate(self._spin_wheel_terms, p)
        return min(max(s * WHEEL_SCALE, -self.wheel_max), self.wheel_max)

    def push_angle(self, v_ix: float, v_iz: float, v_tx: float, v_tz: float) -> float:
        """f_push: push-off motor angle above the relaxed touchdown angle, rad."""
        return _evaluate(self._push_terms, self._powers(v_ix, v_iz, v_tx, v_tz))

    def to_json(self) -> str:
        return json.dumps(
            {
                "center_vz": CENTER_VZ,
                "variables": ["v_ix", "v_iz + 3.3", "v_tx", "v_tz - 3.3"],
                "theta_monomials": [list(e) for e in theta_monomials()],
                "theta": list(self.theta),
                "push_monomials": [list(e) for e in push_monomials()],
                "push": list(self.push),
                "wheel_scale": WHEEL_SCALE,
                "wheel_monomials": [list(e) for e in wheel_monomials()],
                "theta_wheel": list(self.theta_wheel),
                "spin": list(self.spin),
                "spin_wheel": list(self.spin_wheel),
                "wheel_max": self.wheel_max,
                "vx_max": self.vx_max,
                "vz_range": list(self.vz_range),
                "source": self.source,
            },
            indent=1,
        )

    @classmethod
    def from_json(cls, text: str) -> DfphcModel:
        """Parse :meth:`to_json` output; raises ValueError on a mismatched file."""
        d = json.loads(text)
        if [tuple(e) for e in d["theta_monomials"]] != list(theta_monomials()) or [
            tuple(e) for e in d["push_monomials"]
        ] != list(push_monomials()):
            raise ValueError("DFPHC file's monomials do not match this code's")
        wheel = {}
        if "wheel_monomials" in d:  # older files: the thesis' controller (no wheel terms)
            if [tuple(e) for e in d["wheel_monomials"]] != list(wheel_monomials()) or d.get(
                "wheel_scale"
            ) != WHEEL_SCALE:
                raise ValueError("DFPHC file's wheel terms do not match this code's")
            wheel = {
                "theta_wheel": tuple(d["theta_wheel"]),
                "spin": tuple(d["spin"]),
                "spin_wheel": tuple(d["spin_wheel"]),
                "wheel_max": d["wheel_max"],
            }
        return cls(
            theta=tuple(d["theta"]),
            push=tuple(d["push"]),
            vx_max=d["vx_max"],
            vz_range=tuple(d["vz_range"]),
            source=d.get("source", ""),
            **wheel,
        )


def load_default_model() -> DfphcModel:
    """The committed fit, ``robot_link/onboard/dfphc_planar.json`` (``hopper fit-dfphc``)."""
    text = resources.files("robot_link.onboard").joinpath("dfphc_planar.json").read_text()
    return DfphcModel.from_json(text)


def flight_time(v_tz: float, p_tz: float, p_lz: float, g: float = 9.81) -> float:
    """Section 2.2: ``t_f = v_tz / g + sqrt(v_tz^2 - 2 g (p_tz - p_lz)) / g`` (s): the time from
    takeoff at height ``p_lz`` with vertical speed ``v_tz`` to landing at ``p_tz`` (m).
    Raises ValueError when the target is out of reach at this v_tz."""
    disc = v_tz * v_tz - 2.0 * g * (p_tz - p_lz)
    if v_tz <= 0.0 or disc < 0.0:
        raise ValueError(f"a takeoff at {v_tz:.2f} m/s cannot reach {p_tz - p_lz:.2f} m higher")
    return (v_tz + math.sqrt(disc)) / g


def planned_takeoff_velocity(
    p_l: tuple[float, float], p_t: tuple[float, float], v_tz: float, g: float = 9.81
) -> tuple[float, float]:
    """Velocity planner (section 2.2): takeoff velocity (v_tx, v_tz) (m/s) from foot placement
    ``p_l = (x, z)`` to target ``p_t = (x, z)`` (m) at the given vertical speed:
    ``v_tx = (p_tx - p_lx) / t_f``."""
    t_f = flight_time(v_tz, p_t[1], p_l[1], g)
    return (p_t[0] - p_l[0]) / t_f, v_tz
