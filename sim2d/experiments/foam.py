"""``hopper experiment foam``: onboard estimation on compliant ground (thesis section 3.3,
Fig. 3.8).

The robot hops with onboard estimation (SHOVE) on the ``foam`` scenario (170 N/m for small
deflections, damped) and, as the control run, on rigid ground, under ``v_c = -x`` from motion
capture (as in the thesis) and ``v_cz = 3 + 0.5 cos(t)``. The stance observer assumes a
fixed foot, so the sinking foam biases the liftoff velocity estimate (thesis: -0.33 m/s on
foam). Keys: ``stable, vlo_bias_mps_foam, vlo_bias_mps_rigid`` (mean estimated minus true
liftoff vz) and the horizontal ones.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import numpy as np

from ._common import make_sim, run_policy, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "run", "run_on"]

ESTIMATION = "onboard"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment foam``'s options."""

    duration: float = 60.0
    """Simulated seconds per run."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--duration", type=float, default=Options.duration, help="simulated seconds per run"
    )


def run_on(scenario: str, seed: int, duration: float, **stack) -> dict:
    """One run; returns liftoff estimate biases (m/s), excursion and fall. STACK:
    :func:`make_sim`'s ``estimation`` and ``estimator``."""
    sim = make_sim(controller="dfphc", seed=seed, scenario=scenario, **stack)

    def policy(s):
        return min(max(-s.truth().x, -1.0), 1.0), 3.0 + 0.5 * math.cos(s.t)

    excursion = [0.0]

    def watch(s):
        excursion[0] = max(excursion[0], abs(s.truth().x))

    while sim.t < duration and not sim.fallen:
        run_policy(sim, policy, 1.0, on_step=watch)
    recs = [r for r in sim.pop_hop_records() if r.vz_liftoff_est == r.vz_liftoff_est][2:]
    recs = [r for r in recs if not math.isnan(r.vz_liftoff)]
    dz = [r.vz_liftoff_est - r.vz_liftoff for r in recs]
    dx = [r.vx_liftoff_est - r.vx_liftoff for r in recs]
    return {
        "fell": sim.fallen,
        "hops": len(recs),
        "excursion_m": excursion[0],
        "vz_bias": float(np.mean(dz)) if dz else math.nan,
        "vx_bias": float(np.mean(dx)) if dx else math.nan,
        "vz_lo_mean": float(np.mean([r.vz_liftoff for r in recs])) if recs else math.nan,
    }


def run(options: Options) -> dict:
    stack = stack_options(options, ESTIMATION)
    foam = run_on("foam", options.seed, options.duration, **stack)
    print(f"foam: {foam}", file=sys.stderr, flush=True)
    rigid = run_on("flat", options.seed, options.duration, **stack)
    print(f"rigid: {rigid}", file=sys.stderr, flush=True)
    return {
        "experiment": "foam",
        "seed": options.seed,
        "stable": not foam["fell"] and foam["excursion_m"] < 0.5,
        "vlo_bias_mps_foam": foam["vz_bias"],
        "vlo_bias_mps_rigid": rigid["vz_bias"],
        "vx_bias_mps_foam": foam["vx_bias"],
        "vx_bias_mps_rigid": rigid["vx_bias"],
        "vz_lo_mean_foam": foam["vz_lo_mean"],
        "vz_lo_mean_rigid": rigid["vz_lo_mean"],
        "hops_foam": foam["hops"],
    }
