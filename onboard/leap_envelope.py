"""Which leaps this robot makes, and which it refuses (thesis chapter 4; docs/robot.md, "Leap
envelope"). Pure code, shared by the robot side (which refuses a leap beyond the envelope,
whoever asks) and the station (which marks it unreachable before anything is sent).

Two parts:

* :func:`choose_leap`: the liftoff vz of a leap. The launch lean of section 4.2 ("Leaning
  Trajectory") can only reach ``|theta_c| <= theta_max`` (the trajectory must end with zero
  angular velocity, zero angular momentum and an unsaturated wheel), and the thesis tested
  it to 75 % of ``theta_max`` (section 4.4, Fig. 4.6). A fixed vz asks for more lean the
  farther the target (eqs. 4.6-4.7: ``theta_c = atan(v_xc / v_zc)``); so the leap takes off at
  the lowest vz whose lean stays within :attr:`LeapLimits.lean_max` and whose flight clears
  the target's height with :attr:`LeapLimits.clearance` to spare. The lowest such vz also
  lands softest and most precisely (eq. 4.15: the foot error grows with vz and the flight
  time).
* :func:`refusal`: the measured envelope (``_leap_envelope_table``, landing rate over the
  horizontal distance and height change of a leap, from ``hopper experiment leap-envelope``):
  a leap is within it when the grid cells around it all landed at least
  :data:`MIN_LANDING_RATE` of their trials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import _leap_envelope_table as table
from .firmware import plan_leap
from .firmware_params import FirmwareParams
from .launch_landing import LeapFlight

__all__ = [
    "MIN_LANDING_RATE",
    "LeapChoice",
    "LeapLimits",
    "choose_leap",
    "landing_rate",
    "refusal",
]

MIN_LANDING_RATE = 0.95
"""A grid cell is inside the envelope when at least this share of its trials landed balanced
and kept hopping (the thesis' grid landed 57 of 60, Fig. 4.6)."""


@dataclass(frozen=True)
class LeapLimits:
    """How a leap's liftoff vz is chosen (SI)."""

    lean_max: float = 0.75 * 0.218
    """Largest launch lean |theta_c|, rad: 75 % of theta_max (Table 4.1), the range the
    thesis' launch grid tested (section 4.4, Fig. 4.6)."""
    vz_min: float = 1.9
    """Lowest liftoff vz, m/s (the thesis' leaps: 1.9-3.9 m/s, Table 4.2)."""
    vz_max: float = 4.4
    """Highest liftoff vz, m/s (the leg's push-off span, section 4.3)."""
    vz_step: float = 0.05
    """Resolution of the search for the lowest vz, m/s."""
    clearance: float = 0.10
    """The CG's apex above the height it needs to land on the target, m: the foot must come
    down onto a higher target, not graze its edge on the way up."""


@dataclass(frozen=True)
class LeapChoice:
    """A planned leap: liftoff vz (m/s), lean theta_c (rad), trajectory scale a (rad/s^2)
    and the flight (:func:`onboard.plan_leap`)."""

    vz: float
    theta_c: float
    a: float
    flight: LeapFlight


def choose_leap(
    fw: FirmwareParams,
    foot: tuple[float, float],
    target: tuple[float, float],
    *,
    limits: LeapLimits = LeapLimits(),
) -> LeapChoice:
    """The leap from the foot at ``foot`` to ``target`` (x, z, m) at the lowest liftoff vz
    that keeps the lean of eqs. 4.6-4.8 within ``limits.lean_max`` and clears the target's
    height. Raises ValueError saying why when no vz up to ``limits.vz_max`` does."""
    g = fw.gravity
    dz = target[1] - foot[1]
    # the CG rises from the liftoff leg to at least the touchdown leg above the target
    rise = dz + fw.td_leg_length - fw.leap_liftoff_leg + limits.clearance
    vz = max(limits.vz_min, math.sqrt(2.0 * g * rise) if rise > 0.0 else 0.0)
    vz = math.ceil(vz / limits.vz_step - 1e-9) * limits.vz_step
    if vz > limits.vz_max + 1e-9:
        top = rise - dz - limits.vz_max**2 / (2.0 * g)
        raise ValueError(
            f"too high for a leap: {dz:.2f} m up, at most {-top:.2f} m at liftoff vz "
            f"{limits.vz_max:.1f} m/s"
        )
    lean = math.nan
    steps = int(round((limits.vz_max - vz) / limits.vz_step))
    for k in range(steps + 1):
        v = round(vz + k * limits.vz_step, 6)  # the same vz on every machine and side
        try:
            theta_c, a, flight = plan_leap(fw, foot, target, v)
        except ValueError:
            theta_c = math.inf
        if abs(theta_c) <= limits.lean_max:
            return LeapChoice(v, theta_c, a, flight)
        lean = theta_c
    if not math.isfinite(lean):
        raise ValueError(f"no leap reaches {target[0] - foot[0]:+.2f} m, {dz:+.2f} m up")
    raise ValueError(
        f"too far for a leap: {target[0] - foot[0]:+.2f} m needs a lean of {abs(lean):.3f} rad "
        f"at vz {limits.vz_max:.1f} m/s, more than the launch's {limits.lean_max:.3f} rad "
        "(thesis 4.2: |theta_c| <= theta_max)"
    )


HEIGHT_ON_ROW = 0.03
"""m: a height change this close to a row of the table is taken as on it. The robot side
knows its foot's height only from its estimate (a centimetre or so off after a few hops), and
a leap across the flat floor must not fall between the rows."""


def _around(grid: tuple[float, ...], v: float, on: float = 1e-6) -> tuple[int, ...]:
    """The indices of the grid values on either side of ``v`` (one when v is within ``on``
    of a grid value); empty outside the grid."""
    for i, g in enumerate(grid):
        if abs(v - g) <= on:
            return (i,)
        if v < g:
            return (i - 1, i) if i > 0 else ()
    return ()


def landing_rate(dx: float, dz: float) -> float:
    """The measured landing rate of a leap ``dx`` forward and ``dz`` up (m, foot to target):
    the lowest rate of the grid cells around it (0 outside the measured grid)."""
    rows = _around(table.HEIGHTS_M, dz, HEIGHT_ON_ROW)
    cells = [(j, i) for j in rows for i in _around(table.DISTANCES_M, dx)]
    if not cells:
        return 0.0
    rates = [table.LANDED[j][i] / table.TRIALS for j, i in cells]
    return min(rates)


def refusal(
    foot: tuple[float, float],
    target: tuple[float, float],
    *,
    fw: FirmwareParams | None = None,
    limits: LeapLimits = LeapLimits(),
) -> str:
    """Why a leap from ``foot`` to ``target`` (x, z, m) cannot be made, or "" when it is
    within the measured envelope and has a plan (:func:`choose_leap`)."""
    fw = fw if fw is not None else FirmwareParams()
    dx, dz = target[0] - foot[0], target[1] - foot[1]
    for name, v in (("foot", foot), ("target", target)):
        if not all(math.isfinite(c) for c in v):
            return f"the {name} position is not a number"
    try:
        choose_leap(fw, foot, target, limits=limits)
    except ValueError as e:
        return str(e)
    rate = landing_rate(dx, dz)
    if rate < MIN_LANDING_RATE:
        d_lo, d_hi = table.DISTANCES_M[0], table.DISTANCES_M[-1]
        z_lo, z_hi = table.HEIGHTS_M[0], table.HEIGHTS_M[-1]
        inside_z = z_lo - HEIGHT_ON_ROW <= dz <= z_hi + HEIGHT_ON_ROW
        if not (d_lo - 1e-9 <= dx <= d_hi + 1e-9 and inside_z):
            where = f"outside the measured {d_lo:+.1f}..{d_hi:+.1f} m x {z_lo:+.1f}..{z_hi:+.1f} m"
        else:
            where = f"{rate * table.TRIALS:.0f} of {table.TRIALS} measured leaps around it landed"
        updown = f"{dz:.2f} m up" if dz >= 0.0 else f"{-dz:.2f} m down"
        return f"{dx:+.2f} m, {updown} is beyond the leap envelope ({where})"
    return ""
