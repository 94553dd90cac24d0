"""The thesis' foot placement and leaping experiments (chapters 2 and 4), run from the command
line as a user would, judged on the simulator's truth (numbers: README's thesis-vs-ours
table); chapter 3's estimation experiments: tests/test_experiments_estimation.py."""

from __future__ import annotations

import math

import pytest

from tests.helpers import JOBS, experiment_json, per_seed


@pytest.fixture(scope="module")
def random_walks() -> dict[str, dict]:
    """``hopper experiment random-walk`` over seeds 0-9, DFPHC and Raibert: two sweeps of 10
    walks one at a time (~100 s on a quiet machine, 200 s beside the browser tests)."""
    return {
        "dfphc": experiment_json("random-walk", "--seeds", "0-9", "--jobs", JOBS),
        "raibert": experiment_json(
            "random-walk", "--controller", "raibert", "--seeds", "0-9", "--jobs", JOBS
        ),
    }


@pytest.mark.timeout(900)
def test_random_walk_dfphc_beats_raibert(random_walks):
    # seed 0's walks, as `hopper experiment random-walk [--controller raibert]` runs them
    dfphc = per_seed(random_walks["dfphc"], 0)
    raibert = per_seed(random_walks["raibert"], 0)
    assert dfphc["sensors"] == raibert["sensors"] == "realistic"
    assert dfphc["estimation"] == "mocap"  # chapter 2's setup
    assert dfphc["footholds"] == 95 and dfphc["falls"] == 0
    # the 0.58 degree touchdown-angle errors injected (as in the thesis) cost what their
    # sensitivity and the flight times make of them: 0.13-0.35 (m/s)/deg x 0.58 deg x 0.5-0.8 s
    assert 0.04 < dfphc["noise_floor_m"] < 0.16
    # as drawn, or in expectation over the draws: 95 draws agree to ~7 % (1 sigma)
    assert dfphc["noise_floor_sigma_m"] == pytest.approx(dfphc["noise_floor_m"], rel=0.25)
    # issue 17: what is left for the controller is within 3 cm (seed 0: 0.021 m of 0.104;
    # thesis: 0.097 m in all)
    assert dfphc["own_share_m"] == pytest.approx(
        math.sqrt(max(0.0, dfphc["std_m"] ** 2 - dfphc["noise_floor_m"] ** 2)), abs=1e-5
    )
    assert dfphc["std_m"] <= math.sqrt(dfphc["noise_floor_m"] ** 2 + 0.03**2)
    assert dfphc["own_share_met"] is True
    # the Raibert baseline is the best gain of a sweep that brackets its optimum
    from sim2d.experiments.random_walk import RAIBERT_SWEEP

    assert RAIBERT_SWEEP[0] < raibert["raibert_k"] < RAIBERT_SWEEP[-1]
    # on realistic sensors the sweep's best K (0.018 s on seed 0) falls once on the scored walk
    # (std 0.87 m): a fall costs the foothold it was aimed at
    assert raibert["falls"] <= 2 and raibert["footholds"] + raibert["falls"] == 95
    assert raibert["std_m"] >= 3.0 * dfphc["std_m"]  # thesis: 3.2 times
    assert raibert["p95_m"] >= 2.0 * dfphc["p95_m"]  # thesis: 0.6 and 0.3 m
    # and it follows v_tz worse (thesis: 0.29 and 0.20 m/s; no battery sag here)
    assert dfphc["vz_err_std_mps"] <= 0.05
    assert raibert["vz_err_std_mps"] >= 0.15


def test_the_sweeps_early_stop_never_drops_a_walk_that_could_still_win():
    # the Raibert sweep stops a walk once its bound passes the best score so far, so the
    # bound must never exceed the score the walk would end with, whatever comes next
    import numpy as np

    from sim2d.experiments.random_walk import SWEEP_FOOTHOLDS, sweep_score, sweep_score_bound

    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, SWEEP_FOOTHOLDS + 1))
        errors = rng.normal(rng.normal(0, 0.3), rng.uniform(0.01, 1.0), n)
        errors[rng.random(n) < 0.1] += rng.normal(0, 3.0)  # the odd wild foothold
        falls = int(rng.integers(0, 3))
        final = sweep_score(errors, falls)
        for k in range(n + 1):
            assert sweep_score_bound(errors[:k], min(falls, k)) <= final + 1e-12
    # and it is tight enough to stop: a walk three times as wide as a 0.3 m best stops
    # within 12 of its 30 footholds
    wide = rng.normal(0, 0.9, SWEEP_FOOTHOLDS)
    assert sweep_score_bound(wide[:12], 0) > 0.3


@pytest.mark.timeout(900)
def test_random_walk_own_share_on_every_seed(random_walks):
    # issue 17's criterion on each of seeds 0-9 (docs/experiments.md, "Random walk"): the
    # DFPHC's own share within 3 cm of the injected noise's cost (largest 0.027 m, seed 5),
    # and the Raibert baseline's median std at least 3 times the DFPHC's (4.4 times)
    dfphc = random_walks["dfphc"]
    assert dfphc["sensors"] == "realistic" and dfphc["estimation"] == "mocap"
    assert dfphc["summary"]["own_share_met"] == {"true": 10, "of": 10}
    for walk in dfphc["per_seed"]:
        assert walk["falls"] == 0, walk["seed"]
        assert walk["std_m"] <= math.sqrt(walk["noise_floor_m"] ** 2 + 0.03**2), walk["seed"]
    raibert = random_walks["raibert"]
    assert raibert["summary"]["std_m"]["median"] >= 3.0 * dfphc["summary"]["std_m"]["median"]


def test_moving_platform_foam_and_step_teleop():
    board = experiment_json("moving-platform")
    assert board["captures"] >= 5 and not board["fell"]
    foam = experiment_json("foam")
    assert foam["stable"]
    # the sinking foot makes the estimate read low on foam compared with rigid ground
    assert foam["vlo_bias_mps_foam"] < foam["vlo_bias_mps_rigid"] - 0.05
    # the operator's script is open loop in time: where the run-up starts, and so whether the
    # jump clears the step's edge, varies from seed to seed. 4 of 10 seeds made it before this
    # issue's estimator changes; 7 with them on the cubic DFPHC fit; 5 with them on the
    # degree-5 fit (seeds 1-4, 7), which the random walk's criterion needs. The thesis' operator
    # watched the robot; a script that aims its run-up by position is not built (docs).
    steps = experiment_json("step-teleop", "--seeds", "0-9", "--jobs", JOBS)
    assert steps["summary"]["success"]["true"] >= 5
    assert all(r["touchdowns_on_top"] >= 3 for r in steps["per_seed"] if r["success"])


def test_leaps_land_balanced_and_on_target():
    grid = experiment_json("leap-grid")
    assert grid["trials"] == 60 and grid["landed"] >= 57  # thesis: 57 of 60
    assert grid["launch_angle_err_std_rad"] <= 0.023
    precision = experiment_json("leap-precision")
    assert precision["landed"] == precision["jumps"] == 10
    assert precision["distance_std_m"] <= 0.016
    assert 0.3 < precision["distance_mean_m"] < 0.6
    # the planner's aim (eqs. 4.6-4.8) on ideal sensors: on realistic ones the foot position
    # it plans from carries the encoders' zero offsets (first leap 2.6 cm long on seed 0)
    targets = experiment_json("leap-targets", "--sensors", "ideal")
    assert targets["landed"] == 3
    assert all(abs(e) <= 0.015 for e in targets["errors_m"])  # the aim; bar 0.02


def test_a_drifted_vertical_is_learned_before_the_leap():
    """3 degrees of error in the pitch estimate while standing: with the balance offset
    observer (section 4.2) the leaps are as long as without the error; without it they fall.
    Ideal sensors: each leap is a seed of its own, and the realistic model's per-seed IMU
    misalignment and encoder offsets spread the leaps by ~1 cm, more than the mm asked here."""
    args = ("leap-precision", "--sensors", "ideal", "--jumps", "3", "--pitch-error-deg", "3")
    ok = experiment_json(*args)
    assert ok["landed"] == 3 and ok["distance_std_m"] < 0.005
    plain = experiment_json("leap-precision", "--sensors", "ideal", "--jumps", "3")
    assert abs(ok["distance_mean_m"] - plain["distance_mean_m"]) < 0.01
    assert experiment_json(*args, "--no-offset-observer")["landed"] == 0


def test_landing_limits_match_eqs_4_13_and_4_14_within_30_percent():
    # the equations' limits, on ideal sensors: on realistic ones the landing shock rings the
    # gyro just as balancing starts, and that error uses up ~40 % of the window (0.023 rad
    # and 0.11 m/s on seed 0), as it would on the robot
    res = experiment_json("landing-limits", "--sensors", "ideal")
    assert res["angle_limit_rad"] >= 0.7 * res["predicted_angle_limit_rad"]
    assert res["angle_limit_rad"] <= 1.3 * res["predicted_angle_limit_rad"]
    assert res["velocity_limit_mps"] >= 0.7 * res["predicted_velocity_limit_mps"]
    assert res["velocity_limit_mps"] <= 1.3 * res["predicted_velocity_limit_mps"]
