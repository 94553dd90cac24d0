"""``hopper experiment random-walk``: foot placement accuracy (thesis section 2.3, Table 2.1).

The robot follows a random walk of footholds on flat ground (95 by default): longitudinal
jumps up to +-1.3 m, takeoff vz changing by up to +-0.5 m/s per jump within 2.4-3.9 m/s, and
jumps kept inside what one stance can do (|v| <= 1.7 m/s and a change of at most 2.9 m/s per
stance, the thesis' largest). As in chapter 2, position and velocity come from motion capture
and the touchdown angle carries Gaussian errors (0.58 degrees std by default). The foot
placement error is the true foot position at touchdown minus its target.

With ``--controller raibert`` the Raibert gain K is first chosen by a sweep (the thesis tuned it
by hand): the K with the smallest error std on a separate 30-foothold walk. The error is sharp
in K (seed 0's sweep walk: 0.32 m at 0.010 s, 0.15 m at 0.015 s, 1.8 m and falls at 0.020 s),
so the sweep steps by 1 ms around the optimum; a 10 ms grid had left Raibert at 0.34 m on seed
0 (0.23 m at its best gain) and falling six times on seed 2.
Keys: ``controller, hops, falls, std_m, p95_m`` (thesis: DFPHC 0.097 / 0.3 m, Raibert 0.306 /
0.6 m).
"""

from __future__ import annotations

import argparse
import math
import random

import numpy as np

from ._common import follow_footholds, make_sim

__all__ = ["add_arguments", "random_walk_targets", "run", "walk_errors"]

RAIBERT_SWEEP = (0.0, 0.006, 0.008, 0.01, 0.011, 0.012, 0.013, 0.014, 0.015, 0.016, 0.017, 0.018)
RAIBERT_SWEEP += (0.02, 0.03, 0.04)
"""Raibert gains K tried, s (fine around the optimum, ~0.015 s on this robot)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", choices=["dfphc", "raibert"], default="dfphc")
    p.add_argument("--footholds", type=int, default=95, help="footholds (default 95)")
    p.add_argument(
        "--angle-noise-deg", type=float, default=0.58, help="touchdown angle error std, degrees"
    )


def random_walk_targets(n: int, seed: int, g: float = 9.81):
    """n footholds on z = 0 starting next to x = 0 (see the module docstring)."""
    from robot_link.onboard import Target

    rng = random.Random(seed)
    x, vz, v_prev = 0.0, 3.0, 0.0
    out = []
    while len(out) < n:
        vz_new = min(3.9, max(2.4, vz + rng.uniform(-0.5, 0.5)))
        dx = rng.uniform(-1.3, 1.3)
        v = dx / (2.0 * vz_new / g)
        if abs(v) > 1.7 or abs(v - v_prev) > 2.9:
            continue
        x, vz, v_prev = x + dx, vz_new, v
        out.append(Target(x, 0.0, vz))
    return out


def walk_errors(controller: str, n: int, seed: int, noise_deg: float, raibert_k=None):
    """Run one walk; returns (errors in m, falls, hops)."""
    sim = make_sim(
        controller=controller,
        mocap=True,
        seed=seed,
        attitude_noise_deg=noise_deg,
        raibert_k=raibert_k,
    )
    sim.run(hops=3)
    run = follow_footholds(sim, random_walk_targets(n, seed))
    errors = np.array([fx - tx for tx, _, fx, _ in run.touchdowns])
    return errors, run.falls, run.hops


def run(args: argparse.Namespace) -> dict:
    out = {"experiment": "random-walk", "controller": args.controller, "seed": args.seed}
    k = None
    if args.controller == "raibert":
        best = None
        for cand in RAIBERT_SWEEP:
            e, falls, _ = walk_errors("raibert", 30, args.seed + 7919, args.angle_noise_deg, cand)
            score = float(np.std(e)) + 0.5 * falls if len(e) else math.inf
            print(f"raibert K={cand:.3f} s: std {np.std(e):.3f} m, falls {falls}", flush=True)
            if best is None or score < best[0]:
                best = (score, cand)
        k = best[1]
        out["raibert_k"] = k
    errors, falls, hops = walk_errors(
        args.controller, args.footholds, args.seed, args.angle_noise_deg, k
    )
    out |= {
        "footholds": len(errors),
        "hops": hops,
        "falls": falls,
        "std_m": float(np.std(errors)),
        "p95_m": float(np.percentile(np.abs(errors), 95)),
        "mean_m": float(np.mean(errors)),
    }
    return out
