"""``hopper experiment random-walk``: foot placement accuracy (thesis section 2.3, Table 2.1).

The robot follows a random walk of footholds on flat ground (95 by default): longitudinal
jumps up to +-1.3 m, takeoff vz changing by up to +-0.5 m/s per jump within 2.4-3.9 m/s, and
jumps kept inside what one stance can do (|v| <= 1.7 m/s and a change of at most 2.9 m/s per
stance, the thesis' largest). As in chapter 2, position and velocity come from motion capture
and the touchdown angle carries Gaussian errors (0.58 degrees std by default). The foot
placement error is the true foot position at touchdown minus its target.

With ``--controller raibert`` (the thesis' baseline: foot offset ``v Ts/2 + K (v - v_tz)``, the
push-off and Ts looked up from v_tz in the tables ``hopper fit-raibert`` measures) the Raibert
gain K is first chosen by a sweep (the thesis tuned it by hand): the K with the smallest error
std (plus 0.5 m per fall) on a separate 30-foothold walk. The error is sharp in K (seed 0's
sweep walk: 0.43 m at 0.008 s, 0.34 m at 0.011 s, 0.64 m at 0.015 s, a fall at 0.016 s), so
the sweep steps by 1 ms around the optimum. The best K differs from walk to walk, and one
picked on the sweep's walk can fall on the scored one (seed 2: K = 0.017 s, two falls).
Keys: ``controller, hops, falls, std_m, p95_m`` (thesis: DFPHC 0.097 / 0.3 m, Raibert 0.306 /
0.6 m) and ``vz_err_std_mps``, the std of ``v_oz - v_tz`` (thesis: DFPHC 0.20, Raibert 0.29
m/s). ``noise_floor_m``: the foot error the injected touchdown-angle errors alone cause, as
drawn (:func:`noise_floor`); ``noise_floor_sigma_m`` the same in expectation over the draws;
``own_share_m = sqrt(std_m^2 - noise_floor_m^2)``, the controller's own share, and
``own_share_met``, issue 17's criterion ``std_m <= sqrt(noise_floor_m^2 + 0.03^2)``.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from dataclasses import dataclass

import numpy as np

from ._common import follow_footholds, foot_errors_x, make_sim, stack_options
from ._options import ExperimentOptions

__all__ = [
    "add_arguments",
    "floor_check",
    "noise_costs",
    "noise_floor",
    "raibert_sweep",
    "random_walk_targets",
    "run",
    "sweep_score",
    "sweep_score_bound",
    "walk_errors_vz",
    "walk_run",
]

ESTIMATION = "mocap"
"""Where the state comes from unless ``--estimation`` says (as the thesis ran it)."""

RAIBERT_SWEEP = (0.0, 0.004, 0.006, 0.007, 0.008, 0.009, 0.01, 0.011, 0.012, 0.013, 0.014)
RAIBERT_SWEEP += (0.015, 0.016, 0.017, 0.018, 0.02, 0.03, 0.04)
"""Raibert gains K tried, s (1 ms steps around the optimum, 0.009-0.013 s on this robot)."""
RAIBERT_SWEEP_FIRST = 0.017
"""The gain the sweep tries first (then its neighbours in the table, outward), s: the middle
of the optimum's range, so that the walks of gains far from it can stop early."""
OWN_SHARE_MAX_M = 0.03
"""Issue 17: the DFPHC's own share of the foot error, ``sqrt(std_m^2 - noise_floor_m^2)``, m."""
SWEEP_FOOTHOLDS = 30
"""Footholds of the sweep's walk (seed + 7919)."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment random-walk``'s options."""

    controller: str = "dfphc"
    """Velocity controller: dfphc (thesis ch. 2) or raibert (the baseline)."""
    footholds: int = 95
    """Footholds."""
    angle_noise_deg: float = 0.58
    """Touchdown angle error std, degrees."""
    check_floor: bool = False
    """Run the walk again with the same draws zeroed and check noise_floor_m (key floor_check)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controller",
        choices=["dfphc", "raibert"],
        default=Options.controller,
        help="velocity controller: deadbeat (thesis ch. 2) or the Raibert baseline",
    )
    p.add_argument(
        "--footholds", type=int, default=Options.footholds, help="footholds (default 95)"
    )
    p.add_argument(
        "--angle-noise-deg",
        type=float,
        default=Options.angle_noise_deg,
        help="touchdown angle error std, degrees",
    )
    p.add_argument(
        "--check-floor",
        action="store_true",
        help="run the walk again with the same draws zeroed and check noise_floor_m against "
        "the difference (key floor_check)",
    )


def random_walk_targets(n: int, seed: int, g: float = 9.81):
    """n footholds on z = 0 starting next to x = 0 (see the module docstring)."""
    from onboard import Target

    rng = random.Random(seed)
    x, vz, v_prev = 0.0, 3.0, 0.0
    out = []
    while len(out) < n:
        # a random vertical velocity change, always kept (section 2.3: "changed by up to
        # 0.5 m/s higher or lower on each jump") ...
        vz = min(3.9, max(2.4, vz + rng.uniform(-0.5, 0.5)))
        while True:  # ... and the jump redrawn only while one stance could not make it
            dx = rng.uniform(-1.3, 1.3)
            v = dx / (2.0 * vz / g)
            if abs(v) <= 1.7 and abs(v - v_prev) <= 2.9:
                break
        x, v_prev = x + dx, v
        out.append(Target(x, 0.0, vz))
    return out


def takeoff_sensitivity(v_i: tuple[float, float], v_o: tuple[float, float], model=None) -> float:
    """``d v_ox / d theta`` (m/s per rad) of a stance from touchdown velocity ``v_i`` to
    takeoff velocity ``v_o`` (m/s), from the DFPHC fit: the inverse of ``d f_theta / d v_tx``
    (section 2.3, "Foot Placement Sensitivity to Touchdown Leg Angle", Fig. 2.7A). MODEL: a
    ``DfphcModel`` (default: the committed fit)."""
    from onboard import load_default_model

    model = model if model is not None else load_default_model()
    h = 0.01
    # the fit holds its inputs at its range's edge: difference inside it (the Raibert
    # baseline's walks go faster)
    v_tx = min(max(v_o[0], -model.vx_max + h), model.vx_max - h)
    up = model.touchdown_pitch(v_i[0], v_i[1], v_tx + h, v_o[1])
    down = model.touchdown_pitch(v_i[0], v_i[1], v_tx - h, v_o[1])
    return 2.0 * h / (up - down)


def noise_terms(records) -> list[tuple[float, float]]:
    """Per judged foothold, (the foot error per radian of touchdown-angle error, m/rad; the
    injected error, rad): see :func:`noise_costs`."""
    from onboard import load_default_model

    model = load_default_model()
    out = []
    for prev, rec in zip(records, records[1:], strict=False):
        if math.isnan(rec.target_x) or math.isnan(prev.vx_liftoff) or math.isnan(rec.vx_liftoff):
            continue  # not aimed, or a start or reset: no known stance velocities
        s = takeoff_sensitivity(
            (prev.vx_liftoff, -prev.vz_liftoff), (rec.vx_liftoff, rec.vz_liftoff), model
        )
        flight = rec.t - prev.t - rec.stance_duration
        # the velocity error builds up through the stance with the leg force, so the CG
        # leaves it ~ dv Ts / 2 off too: the planner's t_f + Ts / 2 (Brain.takeoff_velocity)
        out.append((s * (flight + 0.5 * rec.stance_duration), prev.td_angle_injected))
    return out


def noise_costs(records) -> list[float]:
    """Per judged foothold, the foot error (m) the injected touchdown-angle error alone causes:
    the error put into the motion-capture attitude in the flight before the stance that
    launched toward the foothold (``td_angle_injected``; the tail holds the estimate at the
    command, so the true angle is off by minus it) times that stance's sensitivity
    (:func:`takeoff_sensitivity` at its true touchdown and takeoff velocities) times the
    time over which the velocity error moves the CG: the flight to the foothold (thesis
    section 2.3: the foot placement error is the takeoff velocity error times the flight
    time) plus half the stance (the error grows through the stance with the leg force; the
    planner's ``t_f + Ts / 2``, :meth:`onboard.Brain.takeoff_velocity`).
    Footholds without known stance velocities (the first after a start or reset) are left out.

    Checked in the closed loop (``--check-floor``, :func:`floor_check`; docs/experiments.md,
    "Random walk"): the difference of the two walks' foot errors, regressed on these costs,
    has slope 1.022 +- 0.005 on seeds 10-17 (1.008 with the cubic fit's sensitivity; 1.076
    with the flight time alone)."""
    return [-k * err for k, err in noise_terms(records)]


def noise_floor(records) -> float:
    """The foot error (m, RMS over the walk's judged footholds) the injected touchdown-angle
    errors alone cause (:func:`noise_costs`), the errors as drawn. NaN without a foothold
    to judge."""
    costs = noise_costs(records)
    return math.sqrt(sum(c * c for c in costs) / len(costs)) if costs else math.nan


def noise_floor_sigma(records, noise_deg: float) -> float:
    """:func:`noise_floor` in expectation over the draws: ``sigma`` (``noise_deg``) times the
    RMS over the walk's judged footholds of their cost per radian (m). The drawn errors' own
    spread moves :func:`noise_floor` around it by ~7 % (95 draws)."""
    terms = noise_terms(records)
    if not terms:
        return math.nan
    return math.radians(noise_deg) * math.sqrt(sum(k * k for k, _ in terms) / len(terms))


class _ZeroDraws:
    """A random generator whose Gaussian draws are taken and thrown away (zero returned):
    the controller's stream of draws stays the same, its injected errors are gone."""

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng

    def gauss(self, mu: float = 0.0, sigma: float = 1.0) -> float:
        self._rng.gauss(mu, sigma)
        return mu


def floor_check(run_a, run_b) -> dict:
    """The noise floor checked in the closed loop: RUN_A a walk with its injected errors and
    RUN_B the same walk with the same draws zeroed (:class:`_ZeroDraws`); at each foothold both
    judged, ``e_A - e_B`` is what the injected errors cost there. Returns the slope of that
    difference regressed on :func:`noise_costs` (1 when the floor is right) with its standard
    error, the RMS of the difference (m; it also holds the two walks' own errors drifting
    apart) and the footholds compared."""
    err_b = {tx: fx - tx for tx, _, fx, _ in run_b.touchdowns}
    diff, cost = [], []
    recs = run_a.records
    costs = iter(noise_costs(recs))
    for prev, rec in zip(recs, recs[1:], strict=False):
        if math.isnan(rec.target_x) or math.isnan(prev.vx_liftoff) or math.isnan(rec.vx_liftoff):
            continue  # the same footholds noise_costs judges, in its order
        c = next(costs)
        if rec.target_x in err_b:
            diff.append((rec.foot_x - rec.target_x) - err_b[rec.target_x])
            cost.append(c)
    d, c = np.asarray(diff), np.asarray(cost)
    if len(d) < 2 or not np.any(c):
        return {"slope": math.nan, "slope_se": math.nan, "paired_rms_m": math.nan, "n": len(d)}
    slope = float(c @ d / (c @ c))
    resid = d - slope * c
    return {
        "slope": slope,
        "slope_se": float(math.sqrt(resid.var() / (c @ c))),
        "paired_rms_m": float(math.sqrt(np.mean(d * d))),
        "n": len(d),
    }


def walk_run(
    controller: str,
    n: int,
    seed: int,
    noise_deg: float,
    raibert_k=None,
    *,
    zeroed=False,
    give_up=None,
    **stack,
):
    """Run one walk; returns its :class:`FootholdRun`. ZEROED: the injected errors' draws are
    taken but zeroed (:class:`_ZeroDraws`); GIVE_UP: :func:`follow_footholds`'."""
    sim = make_sim(
        controller=controller,
        seed=seed,
        attitude_noise_deg=noise_deg,
        raibert_k=raibert_k,
        **{"estimation": ESTIMATION, **stack},
    )
    if zeroed:
        sim.controller._rng = _ZeroDraws(sim.controller._rng)
    sim.run(hops=3)
    return follow_footholds(sim, random_walk_targets(n, seed), give_up=give_up)


def walk_errors_vz(controller: str, n: int, seed: int, noise_deg: float, raibert_k=None, **stack):
    """Run one walk; returns (foot errors in m, falls, hops, takeoff vz errors ``v_oz - v_tz``
    in m/s: the true takeoff vz of each flight toward a foothold minus that foothold's vz, NaN
    after a reset, and the walk's :class:`FootholdRun`)."""
    run = walk_run(controller, n, seed, noise_deg, raibert_k, **stack)
    targets = random_walk_targets(n, seed)
    errors = np.array(foot_errors_x(run.touchdowns))
    vz_of = {t.x: t.vz for t in targets}  # flat ground: v_tz is the foothold's vz
    vz_err = np.array(
        [vz - vz_of[tx] for (tx, _, _, _), vz in zip(run.touchdowns, run.vz_liftoff, strict=True)]
    )
    return errors, run.falls, run.hops, vz_err, run


def sweep_score(errors, falls: int) -> float:
    """A sweep walk's score: its foot error std (m) plus 0.5 m per fall (inf with no
    touchdown)."""
    return float(np.std(errors)) + 0.5 * falls if len(errors) else math.inf


def sweep_score_bound(errors, falls: int, n: int = SWEEP_FOOTHOLDS) -> float:
    """A lower bound on the final :func:`sweep_score` of a walk of at most ``n`` touchdowns
    that has ERRORS and FALLS so far: the squared deviations of a subset from its own mean
    sum to no more than the whole set's from the whole mean, so the final std is at least
    ``sqrt(sum((e - mean(e))^2) / n)``; and falls only add."""
    if not len(errors):
        return 0.5 * falls
    e = np.asarray(errors)
    return math.sqrt(float(np.sum((e - e.mean()) ** 2)) / n) + 0.5 * falls


def raibert_sweep(seed: int, noise_deg: float, **stack) -> float:
    """The Raibert gain K (s) of :data:`RAIBERT_SWEEP` with the smallest
    :func:`sweep_score` on the sweep's walk (seed + 7919), the first in the table's order
    on a tie. The candidates run from the middle of the table out, and a walk stops as soon
    as :func:`sweep_score_bound` shows it cannot beat the best so far: the same K as
    running every walk whole (a whole seed-0 run: 6.7 s instead of 9.5)."""
    mid = RAIBERT_SWEEP.index(RAIBERT_SWEEP_FIRST)
    order = sorted(range(len(RAIBERT_SWEEP)), key=lambda i: (abs(i - mid), i))
    best_score, best_i = math.inf, None

    def cannot_win(touchdowns, falls) -> bool:
        return sweep_score_bound(foot_errors_x(touchdowns), falls) > best_score

    for i in order:
        cand = RAIBERT_SWEEP[i]
        walk = walk_run(
            "raibert", SWEEP_FOOTHOLDS, seed + 7919, noise_deg, cand, give_up=cannot_win, **stack
        )
        errors = np.array(foot_errors_x(walk.touchdowns))
        if walk.gave_up:
            print(
                f"raibert K={cand:.3f} s: stopped after {len(errors)} footholds and "
                f"{walk.falls} falls, cannot beat K={RAIBERT_SWEEP[best_i]:.3f} s",
                file=sys.stderr,
                flush=True,
            )
            continue
        score = sweep_score(errors, walk.falls)
        print(
            f"raibert K={cand:.3f} s: std {np.std(errors):.3f} m, falls {walk.falls}",
            file=sys.stderr,
            flush=True,
        )
        if score < best_score or (score == best_score and i < best_i):
            best_score, best_i = score, i
    return RAIBERT_SWEEP[best_i]


def run(options: Options) -> dict:
    out = {"experiment": "random-walk", "controller": options.controller, "seed": options.seed}
    k = None
    stack = stack_options(options, ESTIMATION)
    if options.controller == "raibert":
        k = raibert_sweep(options.seed, options.angle_noise_deg, **stack)
        out["raibert_k"] = k
    errors, falls, hops, vz_err, walk = walk_errors_vz(
        options.controller, options.footholds, options.seed, options.angle_noise_deg, k, **stack
    )
    records = walk.records
    floor = noise_floor(records)
    std = float(np.std(errors))
    out |= {
        "footholds": len(errors),
        "hops": hops,
        "falls": falls,
        "std_m": std,
        "p95_m": float(np.percentile(np.abs(errors), 95)),
        "mean_m": float(np.mean(errors)),
        "vz_err_std_mps": float(np.nanstd(vz_err)),
        "noise_floor_m": floor,
        "noise_floor_sigma_m": noise_floor_sigma(records, options.angle_noise_deg),
        "own_share_m": math.sqrt(max(0.0, std**2 - floor**2)),
        # issue 17's criterion: the controller's own share within 3 cm
        "own_share_met": bool(std <= math.sqrt(floor**2 + OWN_SHARE_MAX_M**2)),
    }
    if getattr(options, "check_floor", False):
        zeroed = walk_run(
            options.controller,
            options.footholds,
            options.seed,
            options.angle_noise_deg,
            k,
            zeroed=True,
            **stack,
        )
        out["floor_check"] = floor_check(walk, zeroed)
    return out
