"""``hopper experiment step-teleop``: an operator's joystick run onto a 0.43 m step and back
(thesis section 3.3, Fig. 3.9).

Onboard estimation only, velocity commands as a joystick gives them (the section 3.3 limits
apply): hop in place, advance onto the ``step`` scenario's 0.43 m step, hop about on top,
come back down. Success: no fall, at least three touchdowns on the step's top and the run
ends on the ground. Keys: ``success, hops`` (and the touchdowns on top).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from ._common import make_sim, run_policy, stack_options
from ._options import ExperimentOptions

__all__ = ["SCRIPT", "add_arguments", "run"]

ESTIMATION = "onboard"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""

SCRIPT = (
    # (seconds, vx m/s, takeoff vz m/s): the operator's stick positions
    (3.0, 0.0, 3.0),  # hop in place
    (1.6, 0.7, 4.0),  # run up and jump onto the step (edge 0.6 m ahead)
    (3.0, 0.0, 3.0),  # hop in place on top
    (2.0, 0.4, 3.0),  # forward on top
    (2.0, -0.4, 3.0),  # and back
    (3.0, -0.8, 3.0),  # back off the edge, down to the floor
    (3.0, 0.0, 3.0),  # hop in place on the floor
)


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment step-teleop`` has only the shared options."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def run(options: Options) -> dict:
    sim = make_sim(
        controller="dfphc", seed=options.seed, scenario="step", **stack_options(options, ESTIMATION)
    )
    sim.run(hops=2)
    sim.pop_hop_records()
    for seconds, vx, vz in SCRIPT:
        run_policy(sim, lambda s, vx=vx, vz=vz: (vx, vz), seconds)
        if sim.fallen:
            break
    recs = sim.pop_hop_records()
    on_top = sum(1 for r in recs if abs(r.foot_z - 0.43) < 0.01)
    last_on_ground = bool(recs) and abs(recs[-1].foot_z) < 0.01
    return {
        "experiment": "step-teleop",
        "seed": options.seed,
        "success": not sim.fallen and on_top >= 3 and last_on_ground,
        "hops": len(recs),
        "touchdowns_on_top": on_top,
        "fell": sim.fallen,
    }
