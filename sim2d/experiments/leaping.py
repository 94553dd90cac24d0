"""``hopper experiment leap-precision`` and ``leap-targets``: targeted leaps with balanced
landings (thesis section 4.4, Figs. 4.8-4.9).

The robot stands crouched on its point foot (the leaning controller), leans along the Fig. 4.4
trajectory, pushes off at ``317 T / 36`` and lands balanced (eq. 4.12, then the leaning
controller). As in the thesis, motion capture gives position and velocity (the planner's foot
position; the touchdown plan's velocity).

* leap-grid (Fig. 4.6): launch angles 0, +-0.110, +-0.165 rad x leg speeds 1.88, 2.88,
  3.88 m/s x 4 trials; errors at liftoff from the truth. Keys: ``trials, landed,
  launch_angle_err_std_rad, vx_err_std_mps, vz_err_std_mps`` (thesis: 57 of 60 landed, angle
  error std 0.023 rad).
* leap-precision: 10 leaps with the thesis' fixed parameters a = 30 rad/s^2, T = 0.07 s,
  r_c = 3.38 m/s. Keys: ``jumps, landed, distance_mean_m, distance_std_m`` (thesis: 0.351 m,
  0.016 m). ``--pitch-error-deg E`` puts an error of E degrees into the pitch estimate while
  the robot stands, 2 s before each leap (a drifted estimate of vertical), which the balance
  offset observer (section 4.2) removes; ``--no-offset-observer`` turns the observer off.
* leap-targets: from ``--start`` to each of ``--targets`` in turn, each leap planned by eqs.
  4.6-4.8 from where the foot really is. Keys: ``errors_m, landed`` (thesis: 0.008, 0.010,
  -0.020 m).
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import dataclass

from ._common import Experiment, make_controller, stack_options
from ._options import ExperimentOptions

__all__ = ["grid", "leap_and_land", "precision", "standing_sim", "targets"]


ESTIMATION = "mocap"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""


def standing_sim(
    seed: int,
    x: float = 0.0,
    *,
    line_foot: bool = False,
    estimation: str = ESTIMATION,
    estimator: str = "ours",
    **firmware,
):
    """A robot (onboard stack, mocap unless ESTIMATION says) standing crouched at foot
    position ~x; ``line_foot``: chapter 4's bar foot (``SimParams.with_line_foot``);
    ``firmware``: FirmwareParams fields to change (e.g. ``offset_observer=False``)."""
    from sim2d import SimParams, Simulation

    ctl = make_controller(estimation=estimation, estimator=estimator, **firmware)
    params = SimParams().with_line_foot() if line_foot else SimParams()
    sim = Simulation(params, seed=seed, controller=ctl)
    sim.reset(x=x)
    ctl.set_hopping(False)
    sim.step(3.0)  # the drop, a bounce or two, then standing
    return sim


def leap_and_land(sim, start) -> tuple[bool, float]:
    """Run one leap started by ``start(ctl)``; returns (landed balanced, foot x after)."""
    ctl = sim.controller
    if not start(ctl):
        return False, sim.truth().foot_x
    sim.step(2.5)  # launch ~0.6 s, flight ~0.7 s, landing and settling
    tr = sim.truth()
    landed = not tr.fallen and tr.in_stance and ctl._standing and abs(tr.pitch) < 0.1
    if landed:
        ctl.landing = False
    return landed, tr.foot_x


@dataclass(frozen=True, kw_only=True)
class PrecisionOptions(ExperimentOptions):
    """``hopper experiment leap-precision``'s options."""

    line_foot: bool = False
    """Chapter 4's bar foot (a pin) instead of the round toe."""
    jumps: int = 10
    """Leaps to make."""
    a: float = 30.0
    """Lean scale a, rad/s^2 (eq. 4.9)."""
    T: float = 0.07  # noqa: N815 - the thesis' symbol, as the flag names it
    """Lean time scale T, s (eq. 4.9)."""
    rc: float = 3.38
    """Liftoff leg speed, m/s."""
    pitch_error_deg: float = 0.0
    """Error put into the pitch estimate while standing, 2 s before each leap, deg."""
    no_offset_observer: bool = False
    """Without the balance offset observer."""


def add_precision_arguments(p: argparse.ArgumentParser) -> None:
    o = PrecisionOptions
    p.add_argument("--line-foot", action="store_true", help="chapter 4's bar foot (a pin)")
    p.add_argument("--jumps", type=int, default=o.jumps, help="leaps to make")
    p.add_argument("--a", type=float, default=o.a, help="lean scale a, rad/s^2")
    p.add_argument("--T", type=float, default=o.T, help="lean time scale T, s")
    p.add_argument("--rc", type=float, default=o.rc, help="liftoff leg speed, m/s")
    p.add_argument(
        "--pitch-error-deg",
        type=float,
        default=o.pitch_error_deg,
        help="error put into the pitch estimate while standing, 2 s before each leap, deg",
    )
    p.add_argument(
        "--no-offset-observer", action="store_true", help="without the balance offset observer"
    )


def run_precision(options: PrecisionOptions) -> dict:
    distances, landed = [], 0
    for i in range(options.jumps):
        sim = standing_sim(
            options.seed + i,
            line_foot=options.line_foot,
            offset_observer=not options.no_offset_observer,
            **stack_options(options, ESTIMATION),
        )
        if options.pitch_error_deg:
            sim.inject_attitude_error(math.radians(options.pitch_error_deg))
            sim.step(2.0)
        x0 = sim.truth().foot_x
        ok, x1 = leap_and_land(
            sim, lambda c: c.start_leap(options.a, options.T, c.leap_push(options.rc))
        )
        landed += ok
        distances.append(x1 - x0)
    return {
        "experiment": "leap-precision",
        "seed": options.seed,
        "pitch_error_deg": options.pitch_error_deg,
        "offset_observer": not options.no_offset_observer,
        "jumps": options.jumps,
        "landed": landed,
        "distance_mean_m": statistics.fmean(distances),
        "distance_std_m": statistics.pstdev(distances),
    }


@dataclass(frozen=True, kw_only=True)
class TargetsOptions(ExperimentOptions):
    """``hopper experiment leap-targets``'s options."""

    line_foot: bool = False
    """Chapter 4's bar foot (a pin) instead of the round toe."""
    start: float = -0.234
    """Start foot x, m."""
    targets: str = "0,0.10,0.40"
    """Target foot x list, m, separated by commas."""
    vz: float = 2.2
    """Liftoff vz of each leap, m/s."""


def add_targets_arguments(p: argparse.ArgumentParser) -> None:
    o = TargetsOptions
    p.add_argument("--line-foot", action="store_true", help="chapter 4's bar foot (a pin)")
    p.add_argument("--start", type=float, default=o.start, help="start foot x, m")
    p.add_argument("--targets", default=o.targets, help="target foot x list, m")
    p.add_argument("--vz", type=float, default=o.vz, help="liftoff vz of each leap, m/s")


def run_targets(options: TargetsOptions) -> dict:
    targets = [float(v) for v in options.targets.split(",") if v.strip()]
    sim = standing_sim(
        options.seed,
        x=options.start,
        line_foot=options.line_foot,
        **stack_options(options, ESTIMATION),
    )
    errors, landed = [], 0
    for xt in targets:
        ok, x1 = leap_and_land(sim, lambda c, xt=xt: c.leap_to(xt, 0.0, options.vz))
        errors.append(x1 - xt)
        landed += ok
        if not ok:
            break
    return {
        "experiment": "leap-targets",
        "seed": options.seed,
        "targets_m": targets,
        "errors_m": errors,
        "landed": landed,
    }


@dataclass(frozen=True, kw_only=True)
class GridOptions(ExperimentOptions):
    """``hopper experiment leap-grid``'s options."""

    line_foot: bool = False
    """Chapter 4's bar foot (a pin) instead of the round toe."""
    trials: int = 4
    """Trials per grid point."""
    T: float = 0.07  # noqa: N815 - the thesis' symbol, as the flag names it
    """Lean time scale T, s (eq. 4.9)."""
    coupling_correction: bool = False
    """Add eq. 4.21's adjusted lean to forward leaps (Salto-1P's correction)."""


def add_grid_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--line-foot", action="store_true", help="chapter 4's bar foot (a pin)")
    p.add_argument("--trials", type=int, default=GridOptions.trials, help="trials per grid point")
    p.add_argument("--T", type=float, default=GridOptions.T, help="lean time scale T, s")
    p.add_argument(
        "--coupling-correction",
        action="store_true",
        help="add eq. 4.21's adjusted lean to forward leaps (Salto-1P's correction)",
    )


def run_grid(options: GridOptions) -> dict:
    """Fig. 4.6: launch angles 0, +-0.110, +-0.165 rad x leg speeds 1.88, 2.88, 3.88 m/s."""
    angle_err, vx_err, vz_err, landed, trials = [], [], [], 0, 0
    for theta_c in (0.0, 0.110, -0.110, 0.165, -0.165):
        for r_c in (1.88, 2.88, 3.88):
            for k in range(options.trials):
                sim = standing_sim(
                    options.seed + 100 * trials + k,
                    line_foot=options.line_foot,
                    leap_coupling_correction=options.coupling_correction,
                    **stack_options(options, ESTIMATION),
                )
                ctl = sim.controller
                a = 8.0 * theta_c / (9.0 * options.T**2)
                trials += 1
                if not ctl.start_leap(a, options.T, ctl.leap_push(r_c)):
                    continue
                while sim.truth().in_stance and not sim.fallen:
                    sim.step(0.0005)
                tr = sim.truth()
                angle_err.append(tr.pitch - theta_c)
                vx_err.append(tr.vx - r_c * math.sin(theta_c))
                vz_err.append(tr.vz - r_c * math.cos(theta_c))
                ok, _ = leap_and_land(sim, lambda c: True)
                landed += ok
    return {
        "experiment": "leap-grid",
        "seed": options.seed,
        "coupling_correction": options.coupling_correction,
        "trials": trials,
        "landed": landed,
        "launch_angle_err_std_rad": statistics.pstdev(angle_err),
        "launch_angle_err_mean_rad": statistics.fmean(angle_err),
        "vx_err_std_mps": statistics.pstdev(vx_err),
        "vz_err_std_mps": statistics.pstdev(vz_err),
        "vx_err_mean_mps": statistics.fmean(vx_err),
        "vz_err_mean_mps": statistics.fmean(vz_err),
    }


precision = Experiment(
    "leap-precision: 10 leaps with fixed parameters (Fig. 4.8)",
    add_precision_arguments,
    run_precision,
    options=PrecisionOptions,
    estimation=ESTIMATION,
)
targets = Experiment(
    "leap-targets: leaps to marks on the floor (Fig. 4.9)",
    add_targets_arguments,
    run_targets,
    options=TargetsOptions,
    estimation=ESTIMATION,
)
grid = Experiment(
    "leap-grid: 5 launch angles x 3 leg speeds x 4 trials (Fig. 4.6)",
    add_grid_arguments,
    run_grid,
    options=GridOptions,
    estimation=ESTIMATION,
)
