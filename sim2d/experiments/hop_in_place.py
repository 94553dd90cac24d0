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

``--model salto3d`` (issue 25's sagittal agreement): the planar robot and the 3D MuJoCo one
hop in place at the same command under the same controller, the onboard stack, on the same
sensor model and seed; their figures, relative differences against the 5 % goal and the
thesis' ranges. The run is ``sim3d.experiments``' (sim3d imports sim2d, not the other way),
registered in :data:`MODEL_RUNS` when the command line imports it.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ._options import ExperimentOptions

__all__ = [
    "AGREED",
    "AGREEMENT_GOAL",
    "MODELS",
    "MODEL_RUNS",
    "THESIS",
    "THESIS_RANGES",
    "add_arguments",
    "hop_figures",
    "measure_hopping",
    "measure_pitch_settle",
    "run",
]

ESTIMATION = None
"""No onboard stack: the truth-fed reference controller (``--estimation`` does not apply)."""

_STEADY_AFTER = 8
"""Hops skipped while the thrust integral converges."""


MODELS = ("planar", "salto3d")
"""``--model``: the planar pymunk robot (the default) or the 3D MuJoCo one beside it."""

THESIS = {"stance_ms": 70.0, "peak_accel_g": 14.0, "duty_factor": 0.077}
"""The thesis' figures (section 1.4: ~70 ms stances at nearly 14 g, duty factor 7.7 %)."""
THESIS_RANGES = {
    "stance_ms": (60.0, 80.0),
    "peak_accel_g": (10.0, 16.0),
    "duty_factor": (0.0, 0.10),
}
"""The ranges the planar robot's figures are held to (tests/test_scenarios.py)."""
AGREEMENT_GOAL = 0.05
"""Issue 25: stance time, peak acceleration and apex within 5 % between the two models."""
AGREED = ("stance_ms", "peak_accel_g", "apex_m")
"""The figures the agreement goal holds."""
MODEL_RUNS: dict[str, Callable[[Options], dict]] = {}
"""``--model NAME`` (other than planar) -> its run. A simulator above sim2d registers its own
(``sim3d.experiments``, which the command line imports): sim2d never imports it."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment hop-in-place``'s options."""

    vz: float = 3.0
    """Commanded takeoff vz, m/s."""
    hops: int = 12
    """Steady hops to average."""
    model: str = "planar"
    """The robot: planar, or salto3d (the 3D MuJoCo one beside the planar one)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vz", type=float, default=Options.vz, help="commanded takeoff vz, m/s (default 3)"
    )
    p.add_argument(
        "--hops", type=int, default=Options.hops, help="steady hops to average (default 12)"
    )
    p.add_argument(
        "--model",
        choices=MODELS,
        default=Options.model,
        help="planar (default) or salto3d: the 3D MuJoCo robot beside the planar one, both on "
        "the onboard stack, and their sagittal agreement",
    )


def hop_figures(
    sim: Any, hops: int, gravity: float, *, sample: Callable[[Any], None] | None = None
) -> dict:
    """Run SIM (its command set) for ``hops`` steady hops after the settling ones; the
    figures of its hop records (m, s, g). ``sample(sim)`` after every 10 ms, if given."""
    target = sim.hop_count + _STEADY_AFTER + hops + 1
    t_end = sim.t + 60.0
    if sample is None:
        sim.run(hops=_STEADY_AFTER + hops + 1, timeout_s=60.0)
    else:
        while sim.hop_count < target and sim.t < t_end and not sim.fallen:
            sim.step(0.01)
            sample(sim)
    recs = [r for r in sim.pop_hop_records() if not math.isnan(r.stance_duration)]
    steady = recs[_STEADY_AFTER:]
    if sim.fallen or len(steady) < 2:
        return {"fallen": sim.fallen, "hops": len(recs)}
    periods = [b.t - a.t for a, b in zip(steady, steady[1:], strict=False)]
    stance = statistics.fmean(r.stance_duration for r in steady[1:])
    return {
        "fallen": False,
        "hops": len(recs),
        "stance_ms": stance * 1e3,
        "peak_accel_g": statistics.fmean(r.peak_accel for r in steady) / gravity,
        "duty_factor": stance / statistics.fmean(periods),
        "apex_m": statistics.fmean(r.apex_z - r.liftoff_z for r in steady),
        "takeoff_vz": statistics.fmean(r.vz_liftoff for r in steady),
    }


def measure_hopping(vz: float, hops: int, *, seed: int = 0, wide_limits: bool = False) -> dict:
    """Hop in place at commanded ``vz`` and average ``hops`` steady hops (figures in m, s, g)."""
    from sim2d import SimParams, Simulation  # here: `hopper --help` should not load pymunk

    params = SimParams()
    overrides = {"vz_min": 0.5, "vz_max": 8.0} if wide_limits else {}
    sim = Simulation(params, seed=seed, controller_params=params.controller_params(**overrides))
    sim.set_command(0.0, vz)
    return hop_figures(sim, hops, params.gravity)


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


def run(options: Options) -> dict:
    seed = options.seed
    model = getattr(options, "model", "planar")
    if model != "planar":
        runner = MODEL_RUNS.get(model)
        if runner is None:
            from ._common import OptionError

            raise OptionError(
                f"--model {model}: its simulator's experiments are not loaded (the hopper command "
                "loads them; --seeds does not yet)"
            )
        return runner(options)
    main = measure_hopping(options.vz, options.hops, seed=seed)
    print(f"hop-in-place vz={options.vz}: {main}", file=sys.stderr, flush=True)
    low = measure_hopping(1.0, 6, seed=seed, wide_limits=True)
    print(f"lowest takeoff: {low}", file=sys.stderr, flush=True)
    high = measure_hopping(8.0, 6, seed=seed, wide_limits=True)
    print(f"highest takeoff: {high}", file=sys.stderr, flush=True)
    settle = measure_pitch_settle(seed=seed)
    out = {"experiment": "hop-in-place", "seed": seed, "vz_cmd": options.vz}
    out |= {k: v for k, v in main.items() if k != "hops"}
    out["takeoff_vz_min"] = low.get("takeoff_vz", math.nan)
    out["takeoff_vz_max"] = high.get("takeoff_vz", math.nan)
    out["apex_max_m"] = high.get("apex_m", math.nan)
    out["pitch_settle_ms"] = settle
    return out
