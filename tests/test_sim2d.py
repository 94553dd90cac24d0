"""Closed-loop tests of the first-version planar simulator and Raibert controller."""

from __future__ import annotations

import math

import pytest

from onboard import Phase, RaibertController, RaibertParams
from sim2d import SimParams, Simulation, terrain_geometry

G = 9.81


def _run(sim: Simulation, seconds: float, sample_dt: float = 0.01):
    """Step ``seconds`` and return the truth samples taken every ``sample_dt``."""
    out = []
    for _ in range(int(round(seconds / sample_dt))):
        sim.step(sample_dt)
        out.append(sim.truth())
    return out


def test_hops_in_place_twenty_hops():
    sim = Simulation(SimParams(), scenario="flat", seed=0)
    sim.set_command(0.0, 3.0)
    samples = _run(sim, 15.0)
    recs = sim.pop_hop_records()
    assert sim.hop_count >= 20
    assert len(recs) == sim.hop_count
    assert [r.hop for r in recs] == list(range(1, len(recs) + 1))
    assert not any(s.fallen for s in samples)
    # no position feedback: the velocity loop alone keeps the drift to a few mm per hop
    assert max(abs(s.x) for s in samples) < 0.3
    steady = recs[3:]
    for r in steady:
        assert 0.050 <= r.stance_duration <= 0.090
        assert abs(r.vz_liftoff - 3.0) < 0.1
        assert abs(r.vx_liftoff) < 0.05
        # ~14 g stance accelerations (thesis section 1.4)
        assert 10.0 * G <= r.peak_accel <= 17.0 * G
        # ballistic apex above a takeoff at full extension (CG ~0.24 m): 0.46 m at 3 m/s
        assert 0.62 < r.apex_z < 0.76
    # the flight after each stance is ~2 vz / g long
    periods = [b.t - a.t for a, b in zip(steady, steady[1:], strict=False)]
    assert all(0.62 < p < 0.75 for p in periods)


@pytest.mark.parametrize("vx", [0.5, -0.5])
def test_follows_commanded_vx(vx):
    sim = Simulation(seed=0)
    sim.set_command(0.0, 3.0)
    sim.step(2.0)  # hopping in place first
    sim.pop_hop_records()
    x0 = sim.truth().x
    sim.set_command(vx, 3.0)
    samples = _run(sim, 5.0)
    recs = sim.pop_hop_records()
    assert not any(s.fallen for s in samples)
    dx = sim.truth().x - x0
    assert dx * math.copysign(1.0, vx) >= 1.5
    last = [r.vx_liftoff for r in recs[-3:]]
    assert abs(sum(last) / len(last) - vx) < 0.15
    # foot placed ahead of the CG when moving forward <=> negative touchdown pitch
    assert all(math.copysign(1.0, -r.td_angle) == math.copysign(1.0, vx) for r in recs[-3:])


def test_commanded_vz_changes_apex():
    apex = {}
    for vz in (2.5, 3.5):
        sim = Simulation(seed=0)
        sim.set_command(0.0, vz)
        sim.step(6.0)
        recs = sim.pop_hop_records()[-3:]
        apex[vz] = sum(r.apex_z for r in recs) / len(recs)
        assert all(abs(r.vz_liftoff - vz) < 0.1 for r in recs)
        # ballistic: apex - liftoff CG height ~ vz^2 / 2g, liftoff CG ~0.24 m
        assert abs(apex[vz] - 0.24 - vz * vz / (2 * G)) < 0.05
    assert apex[3.5] > apex[2.5] + 0.25


def test_same_seed_identical_trajectory():
    a = _run(Simulation(seed=7), 3.0)
    b = _run(Simulation(seed=7), 3.0)
    assert a == b
    c = _run(Simulation(seed=8), 3.0)
    assert c != a  # sensor noise depends on the seed


def test_command_clamping_and_nan():
    sim = Simulation(seed=0)
    assert sim.set_command(0.3, 3.0) == (0.3, 3.0, False)
    vx, vz, clamped = sim.set_command(10.0, 3.0)
    assert (vx, vz, clamped) == (1.5, 3.0, True)
    assert sim.set_command(-0.2, 1.0) == (-0.2, 1.9, True)
    assert sim.set_command(0.0, 9.0) == (0.0, 4.4, True)
    sim.set_command(0.4, 2.8)
    with pytest.raises(ValueError, match="finite"):
        sim.set_command(float("nan"), 3.0)
    with pytest.raises(ValueError, match="finite"):
        sim.set_command(0.0, float("inf"))
    assert sim.command == (0.4, 2.8)


def test_estop_stops_hopping():
    sim = Simulation(seed=0)
    sim.step(3.0)
    assert sim.hop_count >= 4
    sim.set_estop(True)
    sim.step(1.0)
    hops = sim.hop_count
    samples = _run(sim, 2.0)
    assert sim.hop_count == hops
    assert max(s.z for s in samples) < 0.3  # no flight phases any more
    assert sim.estimate().phase in (Phase.IDLE, Phase.FALLEN)
    # limp leg, no attitude control: the robot collapses and tips over
    assert samples[-1].fallen
    # clear the e-stop and put it back up: it hops again
    sim.set_estop(False)
    sim.reset(x=1.0)
    tr = sim.truth()
    assert not tr.fallen and tr.pitch == 0.0 and abs(tr.x - 1.0) < 1e-3
    samples = _run(sim, 4.0)
    assert sim.hop_count >= 5
    assert not any(s.fallen for s in samples)


def test_stop_hopping_stands():
    sim = Simulation(seed=0)
    sim.set_command(0.5, 3.0)
    sim.step(4.0)
    sim.set_hopping(False)
    sim.step(3.0)
    hops = sim.hop_count
    samples = _run(sim, 2.0)
    assert sim.hop_count == hops
    assert all(s.in_stance and not s.fallen for s in samples)
    assert abs(samples[-1].vz) < 0.01 and abs(samples[-1].pitch) < 0.05
    assert 0.14 < samples[-1].leg_length < 0.2
    sim.set_hopping(True)
    sim.step(3.0)
    assert sim.hop_count >= hops + 3
    assert not sim.truth().fallen


def test_truth_and_estimate_fields():
    sim = Simulation(seed=0)
    tr = sim.truth()
    assert tr.t == 0.0 and not tr.in_stance and not tr.fallen
    assert abs(tr.z - (0.2275 + 0.005 + 0.15) + 0.005 * 0.2275 / 0.111) < 1e-3
    assert abs(tr.foot_z - 0.15) < 1e-9
    sim.step(0.1)
    assert sim.t == pytest.approx(0.1)
    est = sim.estimate()
    assert est.phase is Phase.FLIGHT and est.hops == 0
    # pitch sign: a positive pitch puts the foot behind the CG
    sim.robot.chassis.angle = -0.1  # pymunk angle is about -y
    tr = sim.truth()
    assert tr.pitch == pytest.approx(0.1)
    assert sim.robot.chassis.local_to_world((0.0, -0.2)).x < sim.robot.chassis.position.x


def test_terrain_geometry():
    assert terrain_geometry("flat") == [{"kind": "ground", "z": 0.0}]
    with pytest.raises(ValueError, match="unknown scenario"):
        Simulation(scenario="moon")


def test_controller_touchdown_angle_signs():
    ctl = RaibertController(RaibertParams())
    ctl.set_command(0.0, 3.0)
    assert ctl.touchdown_angle(0.0, 0.0) == 0.0
    assert ctl.touchdown_angle(0.5, 0.5) < 0.0  # moving forward: foot ahead
    assert ctl.touchdown_angle(0.5, 1.0) > ctl.touchdown_angle(0.5, 0.5)  # accelerate
    assert ctl.touchdown_angle(50.0, 0.0) == -0.35  # clamped
    # push-off feedforward: a higher takeoff speed needs a larger push-off motor angle
    assert ctl.push_motor_angle(-3.0, 3.5) > ctl.push_motor_angle(-3.0, 2.5)


def test_a_slippery_floor_reports_the_toe_slipping_in_stance():
    """HopRecord.slip (the HopEvent's slip, the timeline's slip mark) is the toe's travel
    between first and last contact: about a millimetre of rolling on a floor of friction 1,
    several on one of friction 0.1, at the same vx."""
    slips = {}
    for mu in (1.0, 0.1):
        sim = Simulation(SimParams(ground_friction=mu), scenario="flat", seed=0)
        sim.set_command(0.8, 3.0)
        sim.step(5.0)
        recs = sim.pop_hop_records()[3:]  # once the speed is reached
        assert len(recs) >= 4 and not sim.truth().fallen
        slips[mu] = [r.slip for r in recs]
    assert max(slips[1.0]) < 0.002, slips
    assert min(slips[0.1]) > 0.003, slips
