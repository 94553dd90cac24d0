"""``hopper experiment dead-reckoning``: long-term onboard estimation (thesis section 3.3,
Fig. 3.7).

Onboard estimation only, no external input: the robot follows a scripted back-and-forth path on
a 2 m line (hop in place 4 s at x = 0, 0.5 m/s forward for 4 s, 0.5 m/s back for 4 s; the
planar version of the thesis' 2 m x 1 m rectangle) under the policy
``v_c = x_c - x + v_r`` with x its own dead-reckoned position, at a commanded takeoff vz of
2.5 m/s, for 200 s. Keys: ``hops, fell, pitch_err_std_deg, drift_m`` (drift: the largest gap
between the dead-reckoned and the true position; thesis: < 2 m over 200 s, pitch error std
1.1 degrees).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from ._common import make_sim, run_policy, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "path_point", "run"]

ESTIMATION = "onboard"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment dead-reckoning``'s options."""

    duration: float = 200.0
    """Simulated seconds."""
    vz: float = 2.5
    """Commanded takeoff vz, m/s."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=float, default=Options.duration, help="simulated seconds")
    p.add_argument("--vz", type=float, default=Options.vz, help="commanded takeoff vz, m/s")


def path_point(t: float) -> tuple[float, float]:
    """Desired position x_c (m) and path velocity v_r (m/s) at time t (s)."""
    phase = t % 12.0
    if phase < 4.0:
        return 0.0, 0.0
    if phase < 8.0:
        return 0.5 * (phase - 4.0), 0.5
    return 2.0 - 0.5 * (phase - 8.0), -0.5


def run(options: Options) -> dict:
    sim = make_sim(controller="dfphc", seed=options.seed, **stack_options(options, ESTIMATION))
    ctl = sim.controller

    def policy(s):
        xc, vr = path_point(s.t)
        return min(max(xc - ctl.x + vr, -1.0), 1.0), options.vz

    pitch_err: list[float] = []
    drift = [0.0]
    hops = [ctl.hops]

    def watch(s):
        if ctl.hops != hops[0]:
            hops[0] = ctl.hops
            pitch_err.append(ctl.pitch - s.truth().pitch)
        drift[0] = max(drift[0], abs(ctl.x - s.truth().x))

    while sim.t < options.duration and not sim.fallen:
        run_policy(sim, policy, 1.0, on_step=watch)
    return {
        "experiment": "dead-reckoning",
        "seed": options.seed,
        "duration_s": sim.t,
        "hops": ctl.hops,
        "fell": sim.fallen,
        "pitch_err_std_deg": float(np.degrees(np.std(pitch_err))) if pitch_err else math.nan,
        "drift_m": drift[0],
        "final_x_true_m": sim.truth().x,
    }
