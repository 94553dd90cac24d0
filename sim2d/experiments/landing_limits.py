"""``hopper experiment landing-limits``: how far off a touchdown may be and still end balanced
(thesis section 4.2, eqs. 4.13-4.14).

The robot, in land mode (eq. 4.12's touchdown angle, then the leaning controller), is dropped
onto flat ground at ``v_z = -4 m/s``. Two sweeps, each a bisection on the largest error it
still balances from (standing upright 2 s later, both signs, the smaller taken): a touchdown
angle error added to eq. 4.12's angle, and a horizontal velocity error (the robot moves at
``e_v`` while the angle is planned for 0). Keys: ``angle_limit_rad, velocity_limit_mps,
predicted_angle_limit_rad, predicted_velocity_limit_mps`` (thesis: +-0.040 rad, 0.20 m/s).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from ._common import make_controller, stack_options
from ._options import ExperimentOptions

__all__ = ["add_arguments", "balances", "run"]

ESTIMATION = "mocap"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment landing-limits``'s options."""

    vz: float = -4.0
    """Touchdown vertical velocity, m/s."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vz", type=float, default=Options.vz, help="touchdown vertical velocity, m/s")


def balances(
    vz: float,
    *,
    angle_error: float = 0.0,
    velocity_error: float = 0.0,
    seed: int = 0,
    estimation: str = ESTIMATION,
    estimator: str = "ours",
    **firmware,
) -> bool:
    """One drop: True if the robot stands upright 2 s after touching down."""
    from onboard.launch_landing import touchdown_angle
    from sim2d import Simulation

    ctl = make_controller(estimation=estimation, estimator=estimator, **firmware)
    fw = ctl.fw
    sim = Simulation(seed=seed, controller=ctl)
    ctl.set_landing(True)
    # planned for vx = 0 (its belief)
    pitch = touchdown_angle(0.0, vz, offset=fw.land_pitch_offset) + angle_error
    sim.place(0.0, 0.002, pitch=pitch, vx=velocity_error, vz=vz)
    tr = sim.truth()
    ctl.assume_flight(tr.x, tr.z, 0.0, vz, pitch)
    sim.step(2.0)
    tr = sim.truth()
    return not tr.fallen and tr.in_stance and abs(tr.pitch) < 0.3


def _limit(ok, hi: float, steps: int = 12) -> float:
    """Largest x in [0, hi] with ok(x), by bisection (ok(0) is assumed)."""
    lo = 0.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def run(options: Options) -> dict:
    from onboard.launch_landing import balance_angle_limit, balance_velocity_limit

    vz, seed = options.vz, options.seed
    stack = stack_options(options, ESTIMATION)
    angle = min(
        _limit(lambda e: balances(vz, angle_error=e, seed=seed, **stack), 0.2),
        _limit(lambda e: balances(vz, angle_error=-e, seed=seed, **stack), 0.2),
    )
    print(f"angle limit {angle:.4f} rad", file=sys.stderr, flush=True)
    velocity = min(
        _limit(lambda e: balances(vz, velocity_error=e, seed=seed, **stack), 1.0),
        _limit(lambda e: balances(vz, velocity_error=-e, seed=seed, **stack), 1.0),
    )
    return {
        "experiment": "landing-limits",
        "seed": seed,
        "vz": vz,
        "angle_limit_rad": angle,
        "velocity_limit_mps": velocity,
        "predicted_angle_limit_rad": balance_angle_limit(vz),
        "predicted_velocity_limit_mps": balance_velocity_limit(),
    }
