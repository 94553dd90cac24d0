"""Safety invariant 8: the radio watchdog's landing ends standing from any phase of the hop.

``hopper emulate``'s robot (firmware + SetpointBrain) in-process with real pymunk physics,
as ``hopper experiment watchdog-landing`` runs it: its setpoints stop at a seeded time, so
the 3 s watchdog expires at a different phase of the hop for each seed. Seeds 0, 2 and 86
expired late in a descent (phase ~0.82-0.85) where, before the landing was latched until
the next liftoff, eq. 4.20's leg jumped out mid-air and its motor's reaction tripped a
touchdown with the toe still off the ground (the unplug test's occasional fall).
"""

from __future__ import annotations

import math

import pytest

from sim2d._sensors import sensor_model
from sim2d.experiments.watchdog_landing import run_one

SEEDS = {
    7: "ascent, just after liftoff",
    30: "ascent",
    76: "ascent",
    5: "near the apex",
    92: "descent",
    68: "descent",
    0: "late descent: faked a touchdown in the air before the fix",
    2: "late descent: faked a touchdown in the air before the fix",
    86: "late descent: faked a touchdown in the air before the fix",
    52: "just before touchdown",
    66: "stance",
}


@pytest.mark.parametrize("seed", sorted(SEEDS))
def test_the_watchdog_landing_ends_standing_whatever_the_phase(seed):
    assert sensor_model() == "ideal"  # hopper emulate's sensors
    r = run_one(seed)
    assert r["hopping_at_expiry"], r
    assert r["touchdowns_in_air"] == 0, r  # no touchdown while the toe is off the ground
    assert not r["fallen"], r
    assert r["ended_standing"], r
    # at most one more hop and a landing flight: well inside the unplug test's 10 s
    assert math.isfinite(r["time_to_stand_s"]) and r["time_to_stand_s"] < 2.0, r
