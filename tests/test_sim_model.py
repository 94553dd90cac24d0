"""The simulated robot's physics and sensors: energy, friction, determinism, the leg, the
sensors and the scripting API, in real pymunk."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from onboard.leg_model import (
    LegLookup,
    LegParams,
    crank_angle,
    leg_length_from_crank,
    mechanical_advantage,
    spring_energy,
    spring_torque,
    spring_twist_for_energy,
)
from sim2d import SensorParams, Sensors, SimParams, Simulation


# --- energy ------------------------------------------------------------------------------
def test_passive_drop_gains_no_energy_in_flight_and_loses_it_on_landing():
    sim = Simulation(seed=0)
    sim.set_estop(True)  # limp leg, no tail torque: a passive body
    e0 = sim.mechanical_energy()
    flight = []
    while not sim.truth().in_stance:
        sim.step(0.001)
        flight.append(sim.mechanical_energy())
    assert len(flight) > 100  # ~0.17 s of free fall
    assert max(flight) <= e0 * 1.005  # integration error only, no gain
    sim.step(0.5)
    assert sim.mechanical_energy() < 0.5 * e0  # the landings dissipated most of it


# --- friction cone -----------------------------------------------------------------------
def _foot_slide_in_first_stance(mu: float, attitude_error: float) -> float:
    sim = Simulation(replace(SimParams(), ground_friction=mu), seed=0)
    sim.run(hops=3)
    while sim.truth().in_stance:
        sim.step(0.0005)
    # the controller now believes it is tilted: it lands with a large true touchdown angle
    sim.inject_attitude_error(attitude_error)
    while not sim.truth().in_stance:
        sim.step(0.0005)
    x0 = sim.truth().foot_x
    slide = 0.0
    while sim.truth().in_stance:
        sim.step(0.0005)
        slide = max(slide, abs(sim.truth().foot_x - x0))
    return slide


def test_foot_slips_when_the_force_leaves_the_friction_cone():
    # ~0.3 rad touchdown angle: the leg force starts tan(0.3) = 0.31 off vertical and tilts
    # further as the body vaults over the foot. The toe (5 mm radius) rolls a few mm.
    assert _foot_slide_in_first_stance(1.0, 0.3) < 0.004  # inside the cone: it sticks
    assert _foot_slide_in_first_stance(0.15, 0.3) > 0.05  # outside: it slides
    assert _foot_slide_in_first_stance(0.15, 0.0) < 0.001  # vertical force: no slide


# --- determinism -------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["flat", "moving-platform"])
def test_same_scenario_and_seed_give_the_same_trajectory_bit_for_bit(scenario):
    def trajectory(seed: int) -> list[tuple]:
        sim = Simulation(scenario=scenario, seed=seed)
        sim.set_command(0.3, 3.2)
        out = []
        for _ in range(300):
            sim.step(0.01)
            t = sim.truth()
            out.append((t.x, t.z, t.pitch, t.leg_length, t.motor_angle, sim.estimate().pitch))
        return out

    a = trajectory(5)
    assert a == trajectory(5)
    assert a != trajectory(6)


# --- leg model -----------------------------------------------------------------------------
def test_leg_mechanical_advantage_is_low_crouched_and_high_extended():
    p = LegParams()
    assert mechanical_advantage(p, p.leg_min) == pytest.approx(7.0)
    assert mechanical_advantage(p, p.leg_max) == pytest.approx(30.0)
    lengths = np.linspace(p.leg_min, p.leg_max, 50)
    ma = [mechanical_advantage(p, length) for length in lengths]
    assert all(b > a for a, b in zip(ma, ma[1:], strict=False))
    # crank angle is the integral of MA: compare with a numerical integral
    numeric = np.trapezoid(ma, lengths)
    assert crank_angle(p, p.leg_max) == pytest.approx(numeric, rel=1e-3)


def test_leg_spring_is_the_quadratic_model_and_inverts():
    p = LegParams()
    assert spring_torque(p, 1.0) == pytest.approx(0.384 + 0.0293)
    assert spring_torque(p, -1.0) == pytest.approx(-(0.384 + 0.0293))
    assert spring_energy(p, 2.0) == pytest.approx(0.5 * 0.384 * 4 + 0.0293 * 8 / 3)
    assert spring_twist_for_energy(p, spring_energy(p, 1.7)) == pytest.approx(1.7)
    table = LegLookup(p)
    rng = random.Random(1)
    for _ in range(200):
        length = rng.uniform(p.leg_min, p.leg_max)
        theta = crank_angle(p, length)
        assert leg_length_from_crank(p, theta) == pytest.approx(length, abs=1e-9)
        assert table.leg_length(theta) == pytest.approx(length, abs=1e-6)


def test_leg_motor_follows_its_command_within_its_speed_limit():
    sim = Simulation(seed=0)
    log = sim.start_log(rate_hz=2000)
    sim.run(hops=4)
    tr = log.truth()
    q = tr["motor_angle"]
    rate = np.diff(q) / np.diff(tr["t"])
    assert np.max(np.abs(rate)) <= sim.params.leg_motor_free_speed * 1.001
    assert np.max(q) > 70.0  # pushed off well past the 48 rad touchdown angle
    assert np.max(q) <= sim.controller.params.motor_angle_max + 0.5


# --- sensors -------------------------------------------------------------------------------
def test_gyro_saturates_and_quantises_and_encoders_have_14_bits():
    s = Sensors(
        SensorParams(gyro_noise=0.0, gyro_bias_std=0.0, accel_noise=0.0), random.Random(0), 25.0
    )
    r = s.read(0.0, 100.0, 0.0, 500.0, 1.0, 60.0, 0.0)
    full = math.radians(2000.0)
    lsb = 2 * full / 65536
    assert r.gyro_y == pytest.approx(full - lsb)  # saturated at +2000 deg/s
    assert r.accel_z == pytest.approx(16 * 9.81 - 2 * 16 * 9.81 / 65536)  # +-16 g
    r = s.read(0.0, 0.5003, 0.0, 9.81, 1.0, 60.0, 0.0)
    assert abs(r.gyro_y - 0.5003) <= lsb / 2
    assert (r.gyro_y / lsb) == pytest.approx(round(r.gyro_y / lsb))
    enc = 2 * math.pi / 16384
    assert abs(r.crank_angle - 1.0) <= enc / 2
    assert (r.crank_angle / enc) == pytest.approx(round(r.crank_angle / enc))
    assert r.spring_twist == pytest.approx(r.motor_angle / 25.0 - r.crank_angle)


def test_gyro_noise_and_bias_come_from_the_seed():
    def samples(seed: int) -> list[float]:
        s = Sensors(SensorParams(), random.Random(seed), 25.0)
        return [s.read(0.0, 0.0, 0.0, 9.81, 1.0, 50.0, 0.0).gyro_y for _ in range(2000)]

    a = samples(3)
    assert a == samples(3)
    assert a != samples(4)
    p = SensorParams()
    assert np.std(a) == pytest.approx(p.gyro_noise, rel=0.15)
    assert abs(np.mean(a)) < 5 * p.gyro_bias_std  # a constant bias of the right size


def test_accelerometer_reads_about_14_g_along_the_leg_in_stance():
    sim = Simulation(seed=0)
    sim.run(hops=6)
    peak = 0.0
    for _ in range(2000):
        sim.step(0.0005)
        peak = max(peak, sim.sensors.reading.accel_z)
    assert 10 * 9.81 < peak < 17 * 9.81


# --- scripting API -------------------------------------------------------------------------
def test_run_for_hops_and_logs_as_numpy_arrays():
    sim = Simulation(seed=0)
    log = sim.start_log(rate_hz=500)
    sim.run(hops=5)
    assert sim.hop_count == 5
    tr = log.truth()
    est = log.estimate()
    n = len(log)
    assert n == len(tr["t"]) == len(est["pitch"]) and n > 500
    assert np.allclose(np.diff(tr["t"]), 0.002)
    assert tr["in_stance"].dtype == bool and tr["in_stance"].any()
    assert set(np.unique(est["phase"])) <= {"flight", "stance"}
    # the estimate is the truth plus small noise (no injected error)
    assert np.max(np.abs(est["pitch"] - tr["pitch"])) < math.radians(0.5)
    with pytest.raises(ValueError, match="exactly one"):
        sim.run(2.0, hops=1)


def test_push_moves_the_robot_and_the_controller_recovers():
    sim = Simulation(seed=0)
    sim.run(hops=4)
    x0 = sim.truth().x
    sim.push(dvx=0.6)
    assert sim.truth().vx == pytest.approx(0.6, abs=0.05)
    sim.run(hops=8)
    assert not sim.fallen
    assert sim.truth().x - x0 > 0.1
    assert abs(sim.truth().vx) < 0.2  # back to hopping in place
    with pytest.raises(ValueError, match="finite"):
        sim.push(dvx=math.nan)


def test_an_attitude_estimate_error_drives_the_robot_away():
    sim = Simulation(seed=0)
    sim.run(hops=4)
    x0 = sim.truth().x
    sim.inject_attitude_error(math.radians(3.0))
    sim.step(0.002)  # the controller sees it from its next tick
    est, tr = sim.estimate(), sim.truth()
    assert est.pitch - tr.pitch == pytest.approx(math.radians(3.0), abs=math.radians(0.3))
    sim.run(hops=6)
    # believing it leans back, it really leans forward at touchdown and accelerates backward
    assert not sim.fallen
    assert sim.truth().x - x0 < -0.2


def test_readme_scripting_example_runs():
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    code = re.search(r"### Scripting API\n\n```python\n(.*?)```", readme, re.S).group(1)
    namespace: dict = {}
    exec(code, namespace)  # the documented API, verbatim
    assert len(namespace["truth"]["t"]) == len(namespace["est"]["pitch"]) > 1000
    assert namespace["hops"]


def test_line_foot_option_pins_instead_of_rolling():
    def contact_travel(params: SimParams) -> float:
        sim = Simulation(params, seed=0)
        sim.set_command(0.8, 3.0)
        sim.run(hops=6)
        while sim.truth().in_stance:
            sim.step(0.0005)
        while not sim.truth().in_stance:
            sim.step(0.0005)
        x0 = sim.truth().foot_x
        travel = 0.0
        while sim.truth().in_stance:
            sim.step(0.0005)
            travel = max(travel, abs(sim.truth().foot_x - x0))
        return travel

    ball = contact_travel(SimParams())
    line = contact_travel(SimParams().with_line_foot())
    # the toe centre follows the contact as it rolls: ~r x (rotation in stance, ~0.2 rad)
    assert ball > 0.0005 and line < 0.3 * ball
