"""``hopper experiment pitch-disturbance``: SHOVE recovering an attitude error (thesis section
3.3, Fig. 3.6).

Onboard estimation only: the robot hops in place under ``v_c = -x`` with x its own
dead-reckoned position. At 15.3 s, -5 degrees of pitch error are injected into the estimate.
With SHOVE the error is corrected within a few jumps (thesis: 10); with ``--no-shove`` it stays
and the robot runs away (thesis: into a wall). The estimate error is measured at each
touchdown from the truth; recovered means every touchdown from some jump on is within 1
degree. Keys: ``recovered, jumps_to_recover, max_excursion_m, fell``.
"""

from __future__ import annotations

import argparse
import math

from ._common import make_sim, run_policy, stack_options

__all__ = ["add_arguments", "run"]

ESTIMATION = "onboard"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-shove", action="store_true", help="gyro integration alone")
    p.add_argument("--duration", type=float, default=40.0, help="simulated seconds")


def run(args: argparse.Namespace) -> dict:
    shove = not args.no_shove
    sim = make_sim(
        controller="dfphc", seed=args.seed, shove=shove, **stack_options(args, ESTIMATION)
    )
    ctl = sim.controller
    t_inject = 15.3
    limit = 1.0

    def policy(s):
        return min(max(-ctl.x, -limit), limit), 3.0

    errors: list[tuple[int, float]] = []  # (hop, estimate - truth) at touchdowns after t0
    state = {"hops": ctl.hops, "max_x": 0.0, "fell": False}

    def watch(s):
        if s.t >= t_inject:
            state["max_x"] = max(state["max_x"], abs(s.truth().x))
        if ctl.hops != state["hops"]:
            state["hops"] = ctl.hops
            if s.t >= t_inject:
                errors.append((ctl.hops, ctl.pitch - s.truth().pitch))
        state["fell"] = state["fell"] or s.fallen

    run_policy(sim, policy, t_inject, on_step=watch)
    sim.inject_attitude_error(math.radians(-5.0))
    hop0 = ctl.hops
    while sim.t < args.duration and not sim.fallen:
        run_policy(sim, policy, 0.5, on_step=watch)
    # recovered: from some jump on, every touchdown has the estimate within 1 degree
    band = math.radians(1.0)
    jumps = None
    for i, (h, _) in enumerate(errors):
        if all(abs(e) < band for _, e in errors[i:]):
            jumps = h - hop0
            break
    return {
        "experiment": "pitch-disturbance",
        "seed": args.seed,
        "shove": shove,
        "recovered": jumps is not None,
        "jumps_to_recover": jumps,
        "max_excursion_m": state["max_x"],
        "fell": state["fell"],
        "final_error_deg": math.degrees(errors[-1][1]) if errors else None,
    }
