"""``hopper experiment pitch-disturbance``: SHOVE recovering an attitude error (thesis section
3.3, Fig. 3.6).

Onboard estimation only: the robot hops in place under ``v_c = -x`` with x its own
dead-reckoned position. At 15.3 s, -5 degrees of pitch error are injected into the estimate.
With SHOVE the error is corrected within a few jumps (thesis: 10); with ``--no-shove`` it stays
and the robot runs away (thesis: into a wall). The estimate error is measured at each
touchdown tick (the estimate there minus the truth, before the landing shock rings the gyro).
``jumps_to_recover``: jumps from the injection to the first touchdown within 1 degree;
``recovered``: there is one, and the error's mean from there on is within 0.5 degree (the
offset is gone; what is left is the estimator's noise, ``error_after_std_deg``, which on
realistic sensors alone takes single touchdowns past 1 degree now and then). Keys:
``recovered, jumps_to_recover, max_excursion_m, fell, error_after_mean_deg,
error_after_std_deg``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from ._common import make_sim, run_policy, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "recovery", "run"]

ESTIMATION = "onboard"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment pitch-disturbance``'s options."""

    no_shove: bool = False
    """Gyro integration alone (no SHOVE)."""
    duration: float = 40.0
    """Simulated seconds."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-shove", action="store_true", help="gyro integration alone")
    p.add_argument("--duration", type=float, default=Options.duration, help="simulated seconds")


def run(options: Options) -> dict:
    shove = not options.no_shove
    sim = make_sim(
        controller="dfphc", seed=options.seed, shove=shove, **stack_options(options, ESTIMATION)
    )
    ctl = sim.controller
    t_inject = 15.3
    limit = 1.0

    def policy(s):
        return min(max(-ctl.x, -limit), limit), 3.0

    errors: list[tuple[int, float]] = []  # (hop, estimate - truth) at touchdowns after t0
    state = {"max_x": 0.0, "fell": False}

    def watch(s):
        if s.t >= t_inject:
            state["max_x"] = max(state["max_x"], abs(s.truth().x))
        for r in s.pop_hop_records():  # at the touchdown tick, before the shock rings
            if r.t >= t_inject:
                errors.append((r.hop, r.td_angle_est - r.td_angle))
        state["fell"] = state["fell"] or s.fallen

    run_policy(sim, policy, t_inject, on_step=watch)
    sim.inject_attitude_error(math.radians(-5.0))
    hop0 = ctl.hops
    while sim.t < options.duration and not sim.fallen:
        run_policy(sim, policy, 0.5, on_step=watch)
    jumps, after = recovery(errors, hop0, band=math.radians(1.0))
    offset = float(np.mean(after)) if after else math.nan
    return {
        "experiment": "pitch-disturbance",
        "seed": options.seed,
        "shove": shove,
        "recovered": jumps is not None and abs(offset) < math.radians(0.5),
        "jumps_to_recover": jumps,
        "max_excursion_m": state["max_x"],
        "fell": state["fell"],
        "final_error_deg": math.degrees(errors[-1][1]) if errors else None,
        "error_after_mean_deg": math.degrees(offset),
        "error_after_std_deg": math.degrees(float(np.std(after))) if after else math.nan,
    }


def recovery(errors: list[tuple[int, float]], hop0: int, *, band: float):
    """(jumps, errors after): the jumps after hop HOP0 until the first touchdown whose
    estimate error (rad) is within BAND (None if none is), and the errors from there on."""
    for i, (hop, e) in enumerate(errors):
        if abs(e) < band:
            return hop - hop0, [x for _, x in errors[i:]]
    return None, []
