"""``hopper experiment chair-desk``: up onto a chair and a desk and back down (thesis section
2.3, Figs. 2.8-2.9).

The ``chair-desk`` scenario: a chair seat 0.44 m high at the front and 0.40 m at the back,
0.37 m deep, then a desk 0.71 m high and 0.70 m deep. As in chapter 2 the state comes from
motion capture and the touchdown angle carries 0.58 degree errors. The footholds: two hops on
the ground, the seat (takeoff vz 3.5 m/s; the thesis used 3.9), the desk, back to the seat, down
to the ground, after three hops in place (``--warmup-vz``). Success: no fall and every
touchdown on the surface it aimed at (foot height within 2 cm of the target's). Keys:
``success, footholds, max_error_m``.

With ``--estimation onboard`` the robot climbs on its own estimate: the touchdowns on the
footholds give it its height (``FirmwareParams.foothold_height_gate``), nothing gives it
its horizontal position (docs/experiments.md, "Why the onboard climb failed").
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from ._common import follow_footholds, foot_errors_x, make_sim, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "chair_desk_targets", "run"]

ESTIMATION = "mocap"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""
WARMUP_VZ = 2.0
"""Takeoff vz of the three hops in place before the course, m/s. The thesis' robot stands up
on its toe and balances before its first hop, which zeroes its attitude estimate (section 3.2,
"Initial Attitude Estimate"); dropped onto its toe, this one starts from the accelerometer's
tilt, up to 2-3 degrees off on realistic sensors until the second stance aligns it with the
leg (``FirmwareParams.align_stance``). Low hops keep what those first flights drift short (at
3 m/s the robot drifted into the seat's front on some seeds); the thesis' dead-reckoning run
hopped at 2.5 m/s (section 3.3)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment chair-desk``'s options."""

    angle_noise_deg: float = 0.58
    """Touchdown angle error std, degrees."""
    warmup_vz: float = WARMUP_VZ
    """Takeoff vz of the three hops in place before the course, m/s."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--angle-noise-deg",
        type=float,
        default=Options.angle_noise_deg,
        help="touchdown angle error std, degrees",
    )
    p.add_argument(
        "--warmup-vz",
        type=float,
        default=Options.warmup_vz,
        help="takeoff vz of the three hops in place before the course, m/s",
    )


def chair_desk_targets():
    """The foothold list (x, z of the surface there, takeoff vz toward it)."""
    from onboard import Target

    seat_x = 0.585
    seat_z = 0.44 - 0.04 * (seat_x - 0.40) / 0.37  # the sloped seat's height there
    return [
        Target(0.0, 0.0, 3.0),
        Target(0.0, 0.0, 3.0),
        Target(seat_x, seat_z, 3.5),
        Target(seat_x, seat_z, 2.6),
        Target(1.15, 0.71, 3.2),
        Target(1.15, 0.71, 2.6),
        Target(seat_x, seat_z, 2.6),
        Target(seat_x, seat_z, 2.6),
        Target(-0.2, 0.0, 2.6),
        Target(-0.2, 0.0, 2.6),
    ]


def run(options: Options) -> dict:
    sim = make_sim(
        controller="dfphc",
        seed=options.seed,
        **stack_options(options, ESTIMATION),
        scenario="chair-desk",
        attitude_noise_deg=options.angle_noise_deg,
    )
    sim.set_command(0.0, options.warmup_vz)
    sim.run(hops=3)
    targets = chair_desk_targets()
    result = follow_footholds(sim, targets)
    errors = foot_errors_x(result.touchdowns)
    on_surface = [abs(fz - tz) < 0.02 for _, tz, _, fz in result.touchdowns]
    success = result.falls == 0 and len(result.touchdowns) == len(targets) and all(on_surface)
    return {
        "experiment": "chair-desk",
        "seed": options.seed,
        "success": success,
        "footholds": len(result.touchdowns),
        "falls": result.falls,
        "max_error_m": max((abs(e) for e in errors), default=None),
        "errors_m": [round(e, 3) for e in errors],
    }
