"""``hopper experiment hop-in-place``: the simulated robot's fidelity figures.

Hops in place and measures, from the simulator's truth at full physics rate (2 kHz), the
figures the thesis gives for Salto-1P (section 1.4: ~70 ms stances, ~14 g stance
accelerations, duty factor 0.077; section 2.2-2.3: takeoff vz 1.9 to 4.4 m/s; section 3.2:
flight attitude control):

* ``stance_ms``, ``peak_accel_g``, ``duty_factor``, ``apex_m`` (CG rise from liftoff to apex),
  ``takeoff_vz`` (achieved), mean over steady hops at the commanded ``--vz``;
* ``takeoff_vz_min`` / ``takeoff_vz_max``: the steady takeoff vz reached when asked for
  1.0 m/s (the lowest hop whose flight still outlasts the 0.2 s touchdown lockout) and for
  8 m/s (far more than the leg motor's range allows), with the command limits widened;
  ``apex_max_m`` the CG rise of the highest hops;
* ``pitch_settle_ms``: after a 10 degree tilt applied just after liftoff, the time until the
  pitch error to the commanded touchdown angle stays within 1 degree.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys

__all__ = ["add_arguments", "measure_hopping", "measure_pitch_settle", "run"]

ESTIMATION = None
"""No onboard stack: the truth-fed reference controller (``--estimation`` does not apply)."""

_STEADY_AFTER = 8
"""Hops skipped while the thrust integral converges."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vz", type=float, default=3.0, help="commanded takeoff vz, m/s (default 3)")
    p.add_argument("--hops", type=int, default=12, help="steady hops to average (default 12)")


def measure_hopping(vz: float, hops: int, *, seed: int = 0, wide_limits: bool = False) -> dict:
    """Hop in place at commanded ``vz`` and average ``hops`` steady hops (figures in m, s, g)."""
    from sim2d import SimParams, Simulation  # here: `hopper --help` should not load pymunk

    params = SimParams()
    overrides = {"vz_min": 0.5, "vz_max": 8.0} if wide_limits else {}
    sim = Simulation(params, seed=seed, controller_params=params.controller_params(**overrides))
    sim.set_command(0.0, vz)
    sim.run(hops=_STEADY_AFTER + hops + 1, timeout_s=60.0)
    recs = [r for r in sim.pop_hop_records() if not math.isnan(r.stance_duration)]
    steady = recs[_STEADY_AFTER:]
    if sim.fallen or len(steady) < 2:
        return {"fallen": sim.fallen, "hops": len(recs)}
    periods = [b.t - a.t for a, b in zip(steady, steady[1:], strict=False)]
    stance = statistics.fmean(r.stance_duration for r in steady[1:])
    g = params.gravity
    return {
        "fallen": False,
        "hops": len(recs),
        "stance_ms": stance * 1e3,
        "peak_accel_g": statistics.fmean(r.peak_accel for r in steady) / g,
        "duty_factor": stance / statistics.fmean(periods),
        "apex_m": statistics.fmean(r.apex_z - r.liftoff_z for r in steady),
        "takeoff_vz": statistics.fmean(r.vz_liftoff for r in steady),
    }


def measure_pitch_settle(*, seed: int = 0, tilt_deg: float = 10.0, band_deg: float = 1.0) -> float:
    """Tilt the robot ``tilt_deg`` just after a liftoff; ms until |pitch - commanded| stays
    within ``band_deg`` (measured every physics step until the next touchdown)."""
    from sim2d import Simulation

    sim = Simulation(seed=seed)
    sim.set_command(0.0, 3.0)
    sim.run(hops=6)
    while sim.truth().in_stance is False:  # to the next stance ...
        sim.step(sim.params.dt)
    while sim.truth().in_stance:  # ... and its liftoff
        sim.step(sim.params.dt)
    sim.step(0.005)
    sim.tilt(math.radians(tilt_deg))
    t0 = sim.t
    band = math.radians(band_deg)
    last_out = t0
    while not sim.truth().in_stance and sim.t - t0 < 1.0:
        sim.step(sim.params.dt)
        tr = sim.truth()
        if abs(tr.pitch - sim.controller.td_angle_cmd) > band:
            last_out = sim.t
    return (last_out - t0) * 1e3


def run(args: argparse.Namespace) -> dict:
    seed = args.seed
    main = measure_hopping(args.vz, args.hops, seed=seed)
    print(f"hop-in-place vz={args.vz}: {main}", file=sys.stderr, flush=True)
    low = measure_hopping(1.0, 6, seed=seed, wide_limits=True)
    print(f"lowest takeoff: {low}", file=sys.stderr, flush=True)
    high = measure_hopping(8.0, 6, seed=seed, wide_limits=True)
    print(f"highest takeoff: {high}", file=sys.stderr, flush=True)
    settle = measure_pitch_settle(seed=seed)
    out = {"experiment": "hop-in-place", "seed": seed, "vz_cmd": args.vz}
    out |= {k: v for k, v in main.items() if k != "hops"}
    out["takeoff_vz_min"] = low.get("takeoff_vz", math.nan)
    out["takeoff_vz_max"] = high.get("takeoff_vz", math.nan)
    out["apex_max_m"] = high.get("apex_m", math.nan)
    out["pitch_settle_ms"] = settle
    return out
