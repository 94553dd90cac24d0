"""``hopper experiment leap-envelope``: which leaps land (thesis chapter 4, the leaps of
section 4.4 taken over distance and height).

For each cell of a grid of horizontal distance (``--distances``, foot to target, m) and height
change (``--heights``, m) the robot stands crouched (motion capture, as in section 4.4), leaps
to the target the way the robot side plans it (:func:`onboard.leap_envelope.
choose_leap`: the lowest liftoff vz whose lean stays in the launch's range, eqs. 4.6-4.8) and
is judged: it **landed** when, 2.5 s after the launch, it stands balanced on the target's
surface (not fallen, foot down, upright within 0.1 rad), its foot within ``--tolerance``
(0.10 m) of the target, and, told to hop again, is still
hopping ``--hops-after`` hops later. A leap up lands on a block whose near edge is half-way
(at most 0.15 m before the target); a leap down starts from one whose edge is as far ahead.
A cell with no plan (too high, or too far for the lean) counts as not landed.

Keys: ``distances_m``, ``heights_m``; per cell, height-major, ``landed`` (1 or 0),
``planned`` (1 or 0), ``vz_mps`` (the chosen liftoff vz, NaN without a plan) and
``foot_error_m`` (foot x minus target x, NaN unless it landed); ``landed_cells``.
``python -m sim2d.experiments.leap_table RESULT.json`` turns the JSON of a ``--seeds`` run into
the robot's table (``onboard/_leap_envelope_table.py``).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

from ._common import Experiment
from ._options import ExperimentOptions

__all__ = ["envelope", "leap_once"]

DISTANCES = "-0.6,-0.4,-0.2,0,0.2,0.3,0.4,0.5,0.6,0.7,0.8"
HEIGHTS = "-0.4,-0.2,0,0.2,0.4,0.6,0.8"
_EDGE = 0.15
"""m: a block's edge is half-way between foot and target, at most this far from the target
(leaping up) or from the start (leaping down)."""
_BLOCK = 0.6
"""m: length of the block beyond the target (up) or behind the start (down)."""


def _scenario(dx: float, dz: float):
    """Flat ground, plus the block a leap of ``dx`` forward and ``dz`` up starts from or
    lands on (the robot starts at x = 0)."""
    from sim2d._terrain import Box, Ground, Scenario

    if dz == 0.0:
        return Scenario((Ground(),))
    s = 1.0 if dx >= 0.0 else -1.0
    edge = min(_EDGE, abs(dx) / 2.0)
    if dz > 0.0:  # the block under the target
        near, far = dx - s * edge, dx + s * _BLOCK
    else:  # the block under the start
        near, far = s * edge, -s * _BLOCK
    lo, hi = min(near, far), max(near, far)
    return Scenario((Ground(), Box(lo, hi, abs(dz))))


def leap_once(
    dx: float,
    dz: float,
    seed: int,
    *,
    hops_after: int = 3,
    tolerance: float = 0.10,
    lean_max: float | None = None,
    vz: float | None = None,
) -> dict:
    """One leap of ``dx`` forward and ``dz`` up (m) from a crouched stand; its verdict.
    ``vz`` (m/s): take off at this vz whatever the lean (the robot side before the envelope:
    the foothold's vz) instead of :func:`choose_leap`'s."""
    from onboard import FirmwareParams, OnboardController
    from onboard.leap_envelope import LeapLimits, choose_leap
    from sim2d import Simulation

    out = {"planned": 0, "landed": 0, "vz_mps": math.nan, "foot_error_m": math.nan}
    if dx == 0.0 and dz != 0.0:
        return out  # no block can be under the target and not under the start
    limits = LeapLimits() if lean_max is None else LeapLimits(lean_max=lean_max)
    ctl = OnboardController(FirmwareParams(mocap=True))
    sim = Simulation(scenario=_scenario(dx, dz), seed=seed, controller=ctl)
    sim.reset(x=0.0)
    ctl.set_hopping(False)
    sim.step(2.0)  # the drop, a bounce or two, then standing still
    if not ctl.standing:
        return out
    foot = ctl.foot
    target = (foot[0] + dx, sim.truth().foot_z + dz)
    try:
        v_zc = choose_leap(ctl.fw, foot, target, limits=limits).vz if vz is None else vz
        if not ctl.leap_to(target[0], target[1], v_zc):
            return out
    except ValueError:  # no vz within the limits; or (fixed vz) it cannot reach that high
        return out
    out.update(planned=1, vz_mps=v_zc)
    sim.step(2.5)  # launch ~0.6 s, flight up to ~0.9 s, landing and settling
    tr = sim.truth()
    on_target = abs(tr.foot_z - target[1]) < 0.03
    if tr.fallen or not (tr.in_stance and ctl.standing and abs(tr.pitch) < 0.1 and on_target):
        return out
    error = tr.foot_x - target[0]
    if abs(error) > tolerance:
        return out
    hops = sim.hop_count
    ctl.set_hopping(True)  # what mode Hop does: hop again, holding the spot
    ctl.hold_position(3.0)
    t_end = sim.t + 1.0 + 0.8 * hops_after
    while sim.t < t_end and sim.hop_count - hops < hops_after and not sim.fallen:
        sim.step(0.05)
    sim.step(0.3)
    if sim.fallen or sim.hop_count - hops < hops_after:
        return out
    out.update(landed=1, foot_error_m=error)
    return out


def _floats(text: str) -> list[float]:
    try:
        return sorted({round(float(v), 6) for v in text.split(",") if v.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment leap-envelope``'s options."""

    distances: tuple[float, ...] = tuple(_floats(DISTANCES))
    """Foot to target, m: the grid's columns."""
    heights: tuple[float, ...] = tuple(_floats(HEIGHTS))
    """Height change, m: the grid's rows."""
    hops_after: int = 3
    """Hops the robot must make after landing for the leap to count."""
    tolerance: float = 0.10
    """Largest foot error, m."""
    lean_max: float | None = None
    """Launch lean limit, rad (None: the robot's)."""
    vz: float | None = None
    """Take off at this vz whatever the lean (the robot side before the envelope), m/s."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    o = Options
    p.add_argument("--distances", type=_floats, default=o.distances, help="foot to target, m")
    p.add_argument("--heights", type=_floats, default=o.heights, help="height change, m")
    p.add_argument(
        "--hops-after", type=int, default=o.hops_after, help="hops the robot must make after"
    )
    p.add_argument("--tolerance", type=float, default=o.tolerance, help="largest foot error, m")
    p.add_argument(
        "--lean-max", type=float, default=None, help="launch lean limit, rad (default the robot's)"
    )
    p.add_argument(
        "--vz",
        type=float,
        default=None,
        help="take off at this vz whatever the lean (the robot side before the envelope), m/s",
    )


def run(options: Options) -> dict:
    cells = [(dx, dz) for dz in options.heights for dx in options.distances]
    rows = []
    for dx, dz in cells:
        r = leap_once(
            dx,
            dz,
            options.seed,
            hops_after=options.hops_after,
            tolerance=options.tolerance,
            lean_max=options.lean_max,
            vz=options.vz,
        )
        rows.append(r)
    if not options.json:
        _print_grid(options.distances, options.heights, [r["landed"] for r in rows])
    return {
        "experiment": "leap-envelope",
        "seed": options.seed,
        "vz": options.vz,
        "lean_max_rad": options.lean_max,
        "distances_m": list(options.distances),
        "heights_m": list(options.heights),
        "landed": [r["landed"] for r in rows],
        "planned": [r["planned"] for r in rows],
        "vz_mps": [r["vz_mps"] for r in rows],
        "foot_error_m": [r["foot_error_m"] for r in rows],
        "landed_cells": sum(r["landed"] for r in rows),
        "cells": len(rows),
    }


def _print_grid(distances, heights, landed) -> None:
    n = len(distances)
    print("dz \\ dx " + " ".join(f"{d:+5.1f}" for d in distances), file=sys.stderr)
    for j, dz in enumerate(reversed(heights)):
        row = landed[(len(heights) - 1 - j) * n : (len(heights) - j) * n]
        print(f"{dz:+6.1f}  " + " ".join(f"{v:5d}" for v in row), file=sys.stderr)


envelope = Experiment(
    "leap-envelope: landing rate of leaps over distance and height change (chapter 4)",
    add_arguments,
    run,
    options=Options,
)
