"""Leaps keep their promises: the measured envelope, used by the robot side (it refuses a leap
beyond it, whoever sends it) and by real leaps drawn inside it (real pymunk)."""

from __future__ import annotations

import json
import random
import time

import pytest
import zenoh

from onboard import FirmwareParams
from onboard import _leap_envelope_table as table
from onboard.leap_envelope import LeapLimits, choose_leap, landing_rate, refusal
from robot_link import Foothold, FootholdPlan, ModeCommand, ModeRequest, Topics, encode
from sim2d.experiments.leap_envelope import leap_once
from tests.fixtures import mode_ack, wait_until_matched
from tests.helpers import hopper

MEASURED_SEEDS = range(table.TRIALS)
"""The seeds the committed table was measured on (``--seeds 0-N``): the test draws others."""


def _reachable_targets(n: int, rng: random.Random) -> list[tuple[float, float]]:
    """``n`` (distance, height change) pairs drawn uniformly over the measured grid, kept
    when the envelope says the robot makes them."""
    out: list[tuple[float, float]] = []
    while len(out) < n:
        dx = rng.uniform(table.DISTANCES_M[0], table.DISTANCES_M[-1])
        dz = rng.uniform(table.HEIGHTS_M[0], table.HEIGHTS_M[-1])
        if not refusal((0.0, 0.0), (dx, dz)):
            out.append((dx, dz))
    return out


def test_twenty_random_reachable_leaps_land_balanced_and_keep_hopping():
    """A leap drawn as reachable lands balanced: >= 19 of 20 random ones inside the envelope
    (targets from a seeded generator, simulator seeds the table was not measured on)."""
    rng = random.Random(20261218)
    targets = _reachable_targets(20, rng)
    assert any(dz > 0.15 for _, dz in targets) and any(dz < -0.15 for _, dz in targets)
    seeds = [1000 + i for i in range(20)]
    assert not set(seeds) & set(MEASURED_SEEDS)
    results = [leap_once(dx, dz, seed) for (dx, dz), seed in zip(targets, seeds, strict=True)]
    missed = [(t, r) for t, r in zip(targets, results, strict=True) if not r["landed"]]
    assert len(missed) <= 1, missed
    errors = [abs(r["foot_error_m"]) for r in results if r["landed"]]
    print(f"{20 - len(missed)} of 20 landed, |foot error| max {max(errors):.3f} m")


def test_a_far_leap_takes_off_faster_instead_of_leaning_past_what_the_launch_can_follow():
    """The 0.54 m leap the robot used to fall from (vz 3 m/s: a 0.24 rad lean, beyond
    theta_max 0.218 rad) takes off at a higher vz with a lean in the thesis' tested range."""
    fw = FirmwareParams()
    near = choose_leap(fw, (0.0, 0.0), (0.3, 0.0))
    far = choose_leap(fw, (0.0, 0.0), (0.54, 0.0))
    assert far.vz > near.vz and abs(far.theta_c) <= LeapLimits().lean_max
    assert far.flight.foot_x == pytest.approx(0.54, abs=1e-3)
    with pytest.raises(ValueError, match="too far for a leap"):
        choose_leap(fw, (0.0, 0.0), (1.2, 0.0))
    with pytest.raises(ValueError, match="too high for a leap"):
        choose_leap(fw, (0.0, 0.0), (0.3, 1.2))


def test_the_experiment_shows_the_far_leap_that_fell_at_the_foothold_vz_now_lands():
    """``hopper experiment leap-envelope`` on two cells, as a user runs it: the 0.54 m leap
    at the foothold's 3 m/s (the robot side before the envelope) falls; at the vz the robot
    now chooses it lands, near the target, and keeps hopping."""

    def run(*extra: str) -> dict:
        args = ("experiment", "leap-envelope", "--distances", "0.3,0.54", "--heights", "0")
        result = hopper(*args, *extra, "--json", timeout=300)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout.splitlines()[-1])

    before, after = run("--vz", "3.0"), run()
    assert before["landed"] == [1, 0] and after["landed"] == [1, 1]
    assert after["vz_mps"][1] > 3.0 and abs(after["foot_error_m"][1]) < 0.1


def test_the_envelope_refuses_with_a_reason_and_outside_the_grid():
    assert refusal((0.0, 0.0), (0.3, 0.0)) == ""
    assert landing_rate(0.3, 0.0) >= 0.95
    assert "beyond the leap envelope" in refusal((0.0, 0.0), (0.3, -0.9))  # below the grid
    assert "not a number" in refusal((0.0, 0.0), (float("nan"), 0.0))


def test_the_robot_side_refuses_a_leap_beyond_the_envelope_whoever_sends_it(
    node_and_station,
    pilot,
):
    """A script (not a station) that holds the lease asks for a 0.95 m leap from standing:
    the Ack refuses it and says why, and the robot keeps standing."""
    node, station = node_and_station
    topics = Topics("salto")
    acks = station.declare_subscriber(topics.ack, zenoh.handlers.RingChannel(64))
    mode_pub = station.declare_publisher(topics.cmd_mode)
    plan_pub = station.declare_publisher(topics.cmd_footholds)
    wait_until_matched(mode_pub, plan_pub)

    def mode(seq: int, request: ModeRequest):
        mode_pub.put(encode(pilot.sign(ModeCommand(seq=seq, t_sent=time.time(), mode=request))))
        return mode_ack(acks)

    assert mode(1, ModeRequest.STAND).accepted
    far = pilot.sign(FootholdPlan(seq=1, t_sent=time.time(), footholds=(Foothold(x=0.95),)))
    plan_pub.put(encode(far))
    deadline = time.monotonic() + 10
    while not node.sim.controller.standing:
        assert time.monotonic() < deadline, "did not stand"
        time.sleep(0.05)
    ack = mode(2, ModeRequest.LEAP)
    assert not ack.accepted and ack.mode.name == "STAND", ack
    assert ack.reason.startswith("leap refused: ") and "too far for a leap" in ack.reason
    time.sleep(1.0)
    assert node.sim.controller.standing and not node.sim.truth().fallen
