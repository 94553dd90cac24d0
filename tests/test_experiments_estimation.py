"""The thesis' chapter 3 estimation experiments (pitch disturbance, dead reckoning, the
chair-desk climb on onboard estimation), run from the command line as a user would, judged on
the simulator's truth (numbers: docs/experiments.md). A file of their own so that they run on
one pytest-xdist worker while the random walks run on the other."""

from __future__ import annotations

import pytest

from tests.helpers import JOBS, experiment_json, per_seed


@pytest.mark.parametrize("shove", [True, False])
def test_pitch_disturbance_needs_shove(shove):
    if shove:  # our estimator on realistic sensors; thesis: 10 jumps, < 2 m
        # issue 17, over seeds 0-9: the median recovery within 6 jumps and under 1 m of
        # excursion (3 jumps and 0.90 m measured; docs/experiments.md)
        seeds = experiment_json("pitch-disturbance", "--seeds", "0-9", "--jobs", JOBS)
        assert seeds["sensors"] == "realistic" and seeds["estimation"] == "onboard"
        assert seeds["estimator"] == "ours"
        for res in seeds["per_seed"]:
            assert res["recovered"] and res["jumps_to_recover"] <= 6, res["seed"]
            assert res["max_excursion_m"] < 2.0 and not res["fell"], res["seed"]
            assert abs(res["error_after_mean_deg"]) < 0.5, res["seed"]  # the 5 degrees are gone
        summary = seeds["summary"]
        assert summary["jumps_to_recover"]["median"] <= 6
        assert summary["max_excursion_m"]["median"] < 1.0
    else:  # gyro integration alone: the robot runs away (thesis: into a wall), and only the
        # realistic gyro's own drift moves the error, a random walk (each landing shock leaves
        # ~0.4 degree) that brings it back within 1 degree tens of jumps later on some seeds
        # and has kept it there on one in ten (seed 1 before the initial attitude was aligned
        # with the leg; seed 0 with the alignment and before the shock median; none now):
        # judged over seeds 0-9
        seeds = experiment_json("pitch-disturbance", "--no-shove", "--seeds", "0-9", "--jobs", JOBS)
        assert seeds["summary"]["recovered"]["true"] <= 1
        for res in seeds["per_seed"]:
            assert res["jumps_to_recover"] is None or res["jumps_to_recover"] > 10
        assert seeds["summary"]["max_excursion_m"]["median"] > 2.0


@pytest.mark.timeout(900)
def test_dead_reckoning_200_s_onboard():
    # issue 17 over seeds 0-9, realistic sensors, onboard estimation only: ours within its
    # bars (0.57 degrees and 0.46 m measured), and the thesis' estimator where the sensor
    # model was calibrated, on Fig. 3.7's 1.1 degrees +- 30 % and 0.5-2 m (0.88 and 1.13 m)
    seeds = ("--seeds", "0-9", "--jobs", JOBS)
    ours = experiment_json("dead-reckoning", *seeds)
    thesis = experiment_json("dead-reckoning", "--estimator", "thesis", *seeds)
    for run in (ours, thesis):
        assert run["sensors"] == "realistic" and run["estimation"] == "onboard"
        for res in run["per_seed"]:
            assert res["duration_s"] >= 199.9 and not res["fell"], res["seed"]
            assert res["hops"] > 250, res["seed"]
    assert per_seed(ours, 0)["drift_m"] < 1.0
    assert ours["summary"]["pitch_err_std_deg"]["median"] <= 0.8
    assert ours["summary"]["drift_m"]["median"] <= 1.0
    assert thesis["estimator"] == "thesis"
    assert 0.77 <= thesis["summary"]["pitch_err_std_deg"]["median"] <= 1.43
    assert 0.5 <= thesis["summary"]["drift_m"]["median"] <= 2.0


def test_chair_desk_succeeds_on_most_seeds():
    seeds = experiment_json("chair-desk", "--seeds", "0-9", "--jobs", JOBS)
    assert seeds["sensors"] == "realistic" and seeds["estimation"] == "mocap"
    assert seeds["summary"]["success"]["true"] >= 9  # of 10


def test_chair_desk_onboard_estimation_only():
    # the estimation logic: on ideal sensors the onboard estimate climbs (10 of 10 seeds; 0 of
    # 10 while the planner measured the foothold's height against a drifting dead-reckoned one)
    seeds = ("--seeds", "0-9", "--jobs", JOBS)
    ideal = experiment_json("chair-desk", "--sensors", "ideal", "--estimation", "onboard", *seeds)
    assert ideal["estimation"] == "onboard" and ideal["summary"]["success"]["true"] >= 9
    # realistic sensors: issue 17 asks >= 7 of 10 (9 of 10 measured: all but seed 2; 0 of 10
    # before the foothold height, the leg-aligned initial attitude, the shock median and the
    # scheduled SHOVE gains, docs/experiments.md "Why the onboard climb failed")
    onboard = experiment_json("chair-desk", "--estimation", "onboard", *seeds)
    assert onboard["sensors"] == "realistic"
    assert onboard["summary"]["success"]["true"] >= 7
