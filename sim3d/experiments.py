"""``hopper experiment hop-in-place --model salto3d``: the 3D robot beside the planar one.

Issue 25's first "done when": the planar robot (``sim2d``) and the 3D one (this package) hop in
place at the same command under the same controller, the planar onboard stack (firmware and
brain, onboard estimation, ``--estimator``; on the 3D robot inside the 3D firmware, which
holds roll and yaw on the thrusters from its own gyro attitude), on the same sensor model and
seed. Printed: both models' stance time, peak
acceleration, duty factor, apex (the CG's rise from liftoff) and takeoff vz, their relative
differences (3D / planar - 1) against the 5 % goal, the 3D robot's largest roll and yaw, and
the thesis' values and ranges (section 1.4). The experiment's entry and options are the
planar one's (``sim2d.experiments.hop_in_place``); importing this module registers the 3D run
there.
"""

from __future__ import annotations

import math
import sys

from sim2d import Simulation
from sim2d.experiments import DEFAULT_ESTIMATOR, OptionError, make_controller
from sim2d.experiments.hop_in_place import (
    AGREED,
    AGREEMENT_GOAL,
    MODEL_RUNS,
    THESIS,
    THESIS_RANGES,
    hop_figures,
)
from sim2d.experiments.hop_in_place import Options as HopInPlaceOptions

from ._control import SagittalController3d
from ._mujoco import MujocoMissing, require_mujoco
from ._params import Sim3dParams
from ._simulation import Simulation3d

__all__ = ["measure_agreement", "run_hop_in_place"]


def measure_agreement(
    vz: float, hops: int, *, seed: int = 0, estimator: str = DEFAULT_ESTIMATOR
) -> dict:
    """The planar and the 3D robot hopping in place at commanded ``vz`` (m/s) on the onboard
    stack (onboard estimation, ESTIMATOR), the same seed and the current sensor model: both
    models' figures, their relative differences (3D / planar - 1) and the thesis' ranges.
    Raises OptionError (one line: what to install) without MuJoCo."""
    try:
        require_mujoco()
    except MujocoMissing as e:
        raise OptionError(str(e)) from e

    def stack():
        return make_controller(estimation="onboard", estimator=estimator, seed=seed)

    planar = Simulation(seed=seed, controller=stack())
    planar.set_command(0.0, vz)
    flat = hop_figures(planar, hops, planar.params.gravity)
    print(f"planar: {flat}", file=sys.stderr, flush=True)
    p3 = Sim3dParams()
    sim3 = Simulation3d(p3, seed=seed, controller=SagittalController3d(stack()))
    sim3.set_command(0.0, vz)
    worst = {"roll": 0.0, "yaw": 0.0}

    def sample(sim) -> None:
        tr = sim.truth()
        worst["roll"] = max(worst["roll"], abs(tr.roll))
        worst["yaw"] = max(worst["yaw"], abs(tr.yaw))

    solid = hop_figures(sim3, hops, p3.planar.gravity, sample=sample)
    solid["roll_max_deg"] = math.degrees(worst["roll"])
    solid["yaw_max_deg"] = math.degrees(worst["yaw"])
    print(f"salto3d: {solid}", file=sys.stderr, flush=True)
    keys = ("stance_ms", "peak_accel_g", "duty_factor", "apex_m", "takeoff_vz")
    ok = not flat["fallen"] and not solid["fallen"] and "stance_ms" in flat and "stance_ms" in solid
    rel = {k: solid[k] / flat[k] - 1.0 for k in keys} if ok else {}

    def ranges(fig: dict) -> dict:
        return {k: lo <= fig.get(k, math.nan) <= hi for k, (lo, hi) in THESIS_RANGES.items()}

    return {
        "controller": "onboard",
        "estimation": "onboard",
        "estimator": estimator,
        "planar": flat,
        "salto3d": solid,
        "relative_difference": rel,
        "agreement_goal": AGREEMENT_GOAL,
        "agreement": ok and all(abs(rel[k]) <= AGREEMENT_GOAL for k in AGREED),
        "thesis": dict(THESIS),
        "thesis_ranges": {k: list(v) for k, v in THESIS_RANGES.items()},
        "in_thesis_ranges": {"planar": ranges(flat), "salto3d": ranges(solid)},
    }


def run_hop_in_place(options: HopInPlaceOptions) -> dict:
    """``hop-in-place --model salto3d``: :func:`measure_agreement` at OPTIONS' command."""
    out = {
        "experiment": "hop-in-place",
        "model": "salto3d",
        "seed": options.seed,
        "vz_cmd": options.vz,
    }
    estimator = options.estimator or DEFAULT_ESTIMATOR
    return out | measure_agreement(options.vz, options.hops, seed=options.seed, estimator=estimator)


MODEL_RUNS["salto3d"] = run_hop_in_place
