"""``hopper experiment moving-platform``: hopping onto a moving board (thesis section 2.3,
Fig. 2.10).

The ``moving-platform`` scenario's board (0.40 m long, swaying 0.15 m sideways and 0.05 m up
and down with a 4 s period) stands in for the thesis' hand-carried board. The robot alternates
between the ground at x = 0 and the board's centre. As in the thesis the ground station
(here: the experiment loop, with motion capture) keeps retargeting: the board target is moved,
every 10 ms, to where the board's centre will be when the robot lands on it, so the
controller's quick replanning follows it. A capture is a touchdown on the board. Keys:
``success, hops, captures`` (success: no fall and every board attempt captured).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from ._common import make_sim, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "run"]

ESTIMATION = "mocap"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment moving-platform``'s options."""

    attempts: int = 6
    """Jumps onto the board."""
    angle_noise_deg: float = 0.58
    """Touchdown angle error std, degrees."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--attempts", type=int, default=Options.attempts, help="jumps onto the board")
    p.add_argument(
        "--angle-noise-deg",
        type=float,
        default=Options.angle_noise_deg,
        help="touchdown angle error std, degrees",
    )


def run(options: Options) -> dict:
    from onboard import Target
    from sim2d import SCENARIOS, platform_offset

    board = next(p for p in SCENARIOS["moving-platform"].pieces if p.kind == "platform")
    cx0 = 0.5 * (board.x_min + board.x_max)
    half = 0.5 * (board.x_max - board.x_min)
    sim = make_sim(
        controller="dfphc",
        seed=options.seed,
        **stack_options(options, ESTIMATION),
        scenario="moving-platform",
        attitude_noise_deg=options.angle_noise_deg,
    )
    ctl = sim.controller
    sim.run(hops=3)
    vz = 2.6  # lower hops are more precise (section 2.3)
    g = 9.81
    t_flight = (vz + (vz * vz - 2 * g * board.z_top) ** 0.5) / g  # ground -> board

    def board_target(t_land: float) -> Target:
        dx, dz = platform_offset(board, t_land)
        return Target(cx0 + dx, board.z_top + dz, vz)

    plan = []
    for _ in range(options.attempts):
        plan += [board_target(0.0), Target(0.0, 0.0, vz)]
    ctl.set_footholds(plan)
    sim.pop_hop_records()
    captures = attempts = hops = 0
    while attempts < options.attempts and not sim.fallen and sim.t < 120.0:
        q = ctl.brain.queue
        if q and q[0].z > 0.0:
            # the board target is flown to after the coming stance: it lands ~stance + flight
            # after the coming touchdown, itself ~(time left in this flight) away
            t_td = sim.t + max(
                0.0, (ctl.vz + (ctl.vz**2 + 2 * g * max(ctl.z - 0.23, 0)) ** 0.5) / g
            )
            q[0] = board_target(t_td + 0.07 + t_flight)
        sim.step(0.01)
        for r in sim.pop_hop_records():
            hops += 1
            if r.target_z == r.target_z and r.target_z > 0.0:  # a board attempt (not NaN)
                attempts += 1
                dx, dz = platform_offset(board, r.t)
                on_board = (
                    abs(r.foot_x - (cx0 + dx)) <= half and abs(r.foot_z - (board.z_top + dz)) < 0.02
                )
                captures += int(on_board)
    return {
        "experiment": "moving-platform",
        "seed": options.seed,
        "success": not sim.fallen and captures == attempts == options.attempts,
        "hops": hops,
        "attempts": attempts,
        "captures": captures,
        "fell": sim.fallen,
    }
