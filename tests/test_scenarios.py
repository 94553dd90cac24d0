"""Every scenario loads and the simulated robot hops on it; the fidelity figures of
``hopper experiment hop-in-place`` stay inside the thesis' ranges (section 1.4)."""

from __future__ import annotations

import json

import pytest

from sim2d import SCENARIOS, Simulation
from tests.helpers import hopper


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_robot_completes_ten_hops_on_every_scenario(name):
    sim = Simulation(scenario=name, seed=0)
    sim.run(hops=10, timeout_s=20.0)
    assert sim.hop_count >= 10, f"{name}: {sim.hop_count} hops, fallen={sim.fallen}"
    assert not sim.fallen


@pytest.mark.parametrize(("name", "x", "top"), [("step", 1.5, 0.43), ("chair-desk", 1.15, 0.71)])
def test_robot_hops_on_top_of_furniture(name, x, top):
    sim = Simulation(scenario=name, seed=0)
    sim.reset(x=x)
    sim.run(hops=10, timeout_s=20.0)
    assert not sim.fallen and sim.hop_count >= 10
    feet = [r.foot_z for r in sim.pop_hop_records()]
    assert all(abs(z - top) < 0.003 for z in feet)


def test_hop_in_place_fidelity_figures_match_the_thesis():
    result = hopper("experiment", "hop-in-place", "--json", timeout=240)
    assert result.returncode == 0, result.stderr
    fig = json.loads(result.stdout.splitlines()[-1])
    assert 60.0 <= fig["stance_ms"] <= 80.0  # thesis ~70 ms
    assert 10.0 <= fig["peak_accel_g"] <= 16.0  # thesis ~14 g
    assert abs(fig["takeoff_vz"] - 3.0) < 0.05
    assert fig["takeoff_vz_min"] <= 2.0 and fig["takeoff_vz_max"] >= 4.0  # thesis 1.9-4.4
    assert 0.8 <= fig["apex_max_m"] <= 1.2  # thesis: apex up to ~0.9 m, "a metre high"
    assert 0.0 < fig["pitch_settle_ms"] < 200.0


def test_duty_factor_at_the_thesis_apex():
    result = hopper("experiment", "hop-in-place", "--json", "--vz", "3.3", timeout=240)
    assert result.returncode == 0, result.stderr
    fig = json.loads(result.stdout.splitlines()[-1])
    assert abs(fig["apex_m"] - 0.55) < 0.03
    assert fig["duty_factor"] <= 0.10  # thesis 0.077
