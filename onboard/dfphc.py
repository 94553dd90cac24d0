"""Deadbeat foot placement hopping controller (DFPHC), thesis chapter 2, pure code.

Two parts (section 2.2):

* the velocity planner: the takeoff velocity that carries the robot from its upcoming foot
  placement ``p_l`` to the target ``p_t`` (:func:`flight_time`, :func:`planned_takeoff_velocity`);
* the velocity controller: touchdown conditions that turn the touchdown velocity ``v_i`` into the
  planned takeoff velocity ``v_t``, as Taylor polynomials fitted to simulated stances (eq. 2.1
  gives the thesis' third-order f_theta) and centred at hopping in place with ``-v_iz = v_oz =
  3.3`` m/s (0.55 m apex).

Degree: the thesis fitted third-order polynomials; the committed fit is of degree 5 (same
variables, symmetries and centre; ``DfphcModel.degree``). On the random walk's stances the
third-order f_theta misses the touchdown angle that produced each stance's takeoff velocity by
0.10 degrees (std), the fifth-order one by 0.05, and the walk's foot error without injected
noise falls from 0.0165 to 0.0121 m (median of seeds 10-29; docs/experiments.md). Above degree 3
each polynomial is compiled into one nested (Horner) expression, as cheap to evaluate as the
degree-3 terms.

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

DEGREE = 3
"""Degree of the thesis' polynomials (section 2.2: third-order Taylor series)."""


def _monomials(odd: bool, degree: int = DEGREE) -> tuple[_Exps, ...]:
    out = []
    for total in range(0, degree + 1):
        for e in itertools.product(range(total + 1), repeat=4):
            if sum(e) != total:
                continue
            ab = e[0] + e[2]
            if (ab % 2 == 1) == odd:
                out.append(e)
    return tuple(out)


_MONOMIALS: dict[tuple[bool, int], tuple[_Exps, ...]] = {}


def _cached(odd: bool, degree: int) -> tuple[_Exps, ...]:
    key = (odd, degree)
    if key not in _MONOMIALS:  # built once per degree: the controller evaluates at 200 Hz
        _MONOMIALS[key] = _monomials(odd, degree)
    return _MONOMIALS[key]


WHEEL_SCALE = 100.0
"""The wheel-speed variable is ``w / WHEEL_SCALE`` (w in rad/s)."""


def theta_monomials(degree: int = DEGREE) -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of f_theta's monomials: odd in (v_ix, v_tx), of total degree
    <= ``degree`` (16 at the thesis' 3)."""
    return _cached(True, degree)


def push_monomials(degree: int = DEGREE) -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of f_push's monomials: even in (v_ix, v_tx), of total degree
    <= ``degree`` (19 at the thesis' 3)."""
    return _cached(False, degree)


def wheel_monomials(degree: int = DEGREE) -> tuple[_Exps, ...]:
    """Exponents (a, c, b, d) of the monomials multiplying the wheel speed in f_theta and
    f_spin: even in (v_ix, v_tx), of degree <= ``degree - 1`` (9 at the thesis' 3)."""
    return tuple(e for e in push_monomials(degree) if sum(e) <= degree - 1)


def _powers(a: float, c: float, b: float, d: float, degree: int = DEGREE) -> tuple[float, ...]:
    """Degree 3: 1 and the first three powers of each variable, in the index order of
    :func:`_terms`. Above: the variables themselves (:func:`_horner`'s functions take them)."""
    if degree > 3:
        return (a, c, b, d)
    a2, c2, b2, d2 = a * a, c * c, b * b, d * d
    return (1.0, a, a2, a2 * a, c, c2, c2 * c, b, b2, b2 * b, d, d2, d2 * d)


def _terms(exps: tuple[_Exps, ...], coeffs: tuple[float, ...], degree: int = DEGREE):
    """Degree 3: each monomial as (coefficient, i, j, k): its value is ``p[i] * p[j] * p[k]``
    of :func:`_powers`' ``p``, the non-unit factors in the order (a, c, b, d), padded with
    index 0 (1.0). Leaving out factors of 1.0 is exact, so :func:`_evaluate` gives the same
    floats as multiplying all four powers; it only skips the work. Above degree 3: the
    polynomial as a compiled function of (a, c, b, d) (:func:`_horner`)."""
    if degree > 3:
        return _horner(exps, coeffs)
    out = []
    for k, e in zip(coeffs, exps, strict=True):
        idx = [3 * n + p for n, p in enumerate(e) if p > 0]
        out.append((k, *idx, *(0,) * (3 - len(idx))))
    return tuple(out)


_VARS = ("a", "c", "b", "d")


def _horner_source(terms: list[tuple[_Exps, float]], var: int = 0) -> str:
    """The sum of ``terms`` ((exponents, coefficient) pairs) as nested Horner expressions in
    the variables from ``var`` on: as many multiplications as monomials, no powers."""
    if var == len(_VARS):
        return repr(sum(k for _, k in terms))
    groups: dict[int, list] = {}
    for e, k in terms:
        groups.setdefault(e[var], []).append((e, k))
    v = _VARS[var]
    top = max(groups)
    expr = _horner_source(groups[top], var + 1)
    for n in range(top - 1, -1, -1):
        inner = f"{v} * ({expr})"
        expr = f"{_horner_source(groups[n], var + 1)} + {inner}" if n in groups else inner
    return expr


def _horner(exps: tuple[_Exps, ...], coeffs: tuple[float, ...]):
    """A polynomial of degree > 3 as one compiled Python function of ``p = (a, c, b, d)``:
    60 monomials as a loop of index look-ups cost ~3x more than the degree-3 terms; one
    expression of nested products costs about as much as they do. Built from this model's
    own coefficients (``repr`` of each float: exact)."""
    terms = [(e, k) for e, k in zip(exps, coeffs, strict=True) if k != 0.0]
    src = _horner_source(terms) if terms else "0.0"
    code = f"def poly(p):\n    a, c, b, d = p\n    return {src}\n"
    namespace: dict = {}
    exec(compile(code, "<dfphc polynomial>", "exec"), namespace)  # noqa: S102 - our numbers
    return namespace["poly"]


def _evaluate(terms, p: tuple[float, ...]) -> float:
    """Sum of the monomials ``terms`` (:func:`_terms`) at powers ``p``, left to right (a
    compiled polynomial above degree 3: called on ``p``)."""
    if terms.__class__ is not tuple:
        return terms(p)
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
    theta_wheel: tuple[float, ...] = ()
    """f_theta's wheel-speed terms: coefficients of :func:`wheel_monomials` times
    ``w / WHEEL_SCALE``, rad (empty: zeros)."""
    spin: tuple[float, ...] = ()
    """f_spin: wheel speed at the next touchdown over WHEEL_SCALE, coefficients of
    :func:`theta_monomials` (odd: the speed flips with the motion; empty: zeros)."""
    spin_wheel: tuple[float, ...] = ()
    """f_spin's terms in this touchdown's ``w / WHEEL_SCALE`` (:func:`wheel_monomials`;
    empty: zeros)."""
    wheel_max: float = 60.0
    """Wheel speeds are clamped to +-this (the fit's range), rad/s."""
    degree: int = DEGREE
    """Total degree of f_theta, f_push and f_spin (the wheel terms: one less); the thesis'
    Taylor series are of degree 3 (section 2.2)."""

    def __post_init__(self) -> None:
        deg = self.degree
        n_t, n_p = len(theta_monomials(deg)), len(push_monomials(deg))
        n_w = len(wheel_monomials(deg))
        for name, n in (("theta_wheel", n_w), ("spin", n_t), ("spin_wheel", n_w)):
            if not getattr(self, name):  # no wheel terms: the thesis' controller
                object.__setattr__(self, name, (0.0,) * n)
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
            ("_theta_terms", self.theta, theta_monomials(deg)),
            ("_push_terms", self.push, push_monomials(deg)),
            ("_spin_terms", self.spin, theta_monomials(deg)),
            ("_theta_wheel_terms", self.theta_wheel, wheel_monomials(deg)),
            ("_spin_wheel_terms", self.spin_wheel, wheel_monomials(deg)),
        ):
            object.__setattr__(self, name, _terms(exps, coeffs, deg))

    def _powers(self, v_ix: float, v_iz: float, v_tx: float, v_tz: float) -> tuple[float, ...]:
        """:func:`_powers` of the variables (a, c, b, d), inputs clamped to the fit's box."""
        lo, hi = self.vz_range
        m = self.vx_max
        # min(max(v, lo), hi) written out (the same value, NaN included; no builtin calls)
        a = -m if v_ix < -m else m if v_ix > m else v_ix
        b = -m if v_tx < -m else m if v_tx > m else v_tx
        c = (-hi if v_iz < -hi else -lo if v_iz > -lo else v_iz) + CENTER_VZ
        d = (lo if v_tz < lo else hi if v_tz > hi else v_tz) - CENTER_VZ
        return _powers(a, c, b, d, self.degree)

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
        deg = self.degree
        return json.dumps(
            {
                "center_vz": CENTER_VZ,
                "variables": ["v_ix", "v_iz + 3.3", "v_tx", "v_tz - 3.3"],
                "degree": deg,
                "theta_monomials": [list(e) for e in theta_monomials(deg)],
                "theta": list(self.theta),
                "push_monomials": [list(e) for e in push_monomials(deg)],
                "push": list(self.push),
                "wheel_scale": WHEEL_SCALE,
                "wheel_monomials": [list(e) for e in wheel_monomials(deg)],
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
        deg = int(d.get("degree", DEGREE))  # older files: the thesis' degree 3
        if [tuple(e) for e in d["theta_monomials"]] != list(theta_monomials(deg)) or [
            tuple(e) for e in d["push_monomials"]
        ] != list(push_monomials(deg)):
            raise ValueError("DFPHC file's monomials do not match this code's")
        wheel = {}
        if "wheel_monomials" in d:  # older files: the thesis' controller (no wheel terms)
            if [tuple(e) for e in d["wheel_monomials"]] != list(wheel_monomials(deg)) or d.get(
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
            degree=deg,
            **wheel,
        )


def load_default_model() -> DfphcModel:
    """The committed fit, ``onboard/dfphc_planar.json`` (``hopper fit-dfphc``)."""
    text = resources.files("onboard").joinpath("dfphc_planar.json").read_text()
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
