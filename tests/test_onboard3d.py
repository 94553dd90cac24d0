"""The 3D robot on its own sensors (issue 25, "The 3D onboard stack", first part): 3-axis sensors
with the planar error model, the ZXY attitude from the gyros, roll and yaw on the thrusters
from the estimates, SHOVE in roll, and the e-stop beyond 60 degrees.

Bounds are what was measured (seeds as named, realistic sensors, our estimator) with the
margin a user would notice, never widened to pass; docs/experiments.md has the figures."""

from __future__ import annotations

import math
import random
import statistics
from dataclasses import replace

import pytest

from onboard.attitude import RollYaw, roll_yaw_tick
from onboard.firmware3d import OnboardController3d
from onboard.phase import Phase
from sim2d import SensorParams, Sensors
from sim2d._sensors import use_sensor_model
from sim2d.experiments._common import make_controller
from sim3d import SagittalController3d, SensorReading3d, Sensors3d, Simulation3d
from sim3d.onboard_figures import hop_in_place, roll_error_recovery

G = 9.81


@pytest.fixture
def realistic():
    use_sensor_model("realistic")
    try:
        yield
    finally:
        use_sensor_model("ideal")


def _stack(seed: int, **onboard) -> SagittalController3d:
    ctl = SagittalController3d(make_controller(estimation="onboard", seed=seed))
    if onboard:
        ctl.onboard.params = replace(ctl.onboard.params, **onboard)
    return ctl


# --- the 3-axis sensors ---------------------------------------------------------------------
def _pair(params: SensorParams, seed: int) -> tuple[Sensors, Sensors3d]:
    planar = Sensors(params, random.Random(seed), 25.0)
    solid = Sensors3d(params, random.Random(seed), 25.0, random.Random(f"{seed}:lateral"))
    return planar, solid


@pytest.mark.parametrize(
    "params",
    [SensorParams(), replace(SensorParams.realistic(), imu_misalignment_std=0.0)],
    ids=["ideal", "realistic-aligned"],
)
def test_in_the_sagittal_plane_the_3_axis_sensors_read_as_the_planar_ones(params):
    """The same seed, motion in the x-z plane: the sagittal channels are the planar robot's,
    draw for draw (impacts, ringing and bias walk included); the x and z misalignment is the
    only thing that mixes the lateral axes into them, so it is off here."""
    planar, solid = _pair(params, 7)
    rng = random.Random(1)
    for i in range(3000):
        fz = 14.0 * G if (i // 300) % 3 == 0 else rng.uniform(-2.0, 12.0)
        w, fx = rng.uniform(-5.0, 5.0), rng.uniform(-20.0, 20.0)
        enc = (rng.uniform(0.0, 3.0), rng.uniform(0.0, 60.0), rng.uniform(-9.0, 9.0))
        a = planar.read(i * 1e-3, w, fx, fz, *enc)
        b = solid.read3(i * 1e-3, (0.0, w, 0.0), (fx, 0.0, fz), *enc)
        assert (a.gyro_y, a.accel_x, a.accel_z) == (b.gyro_y, b.accel_x, b.accel_z)
        assert (a.crank_angle, a.motor_angle, a.tail_angle, a.spring_twist) == (
            b.crank_angle,
            b.motor_angle,
            b.tail_angle,
            b.spring_twist,
        )


def test_the_roll_and_yaw_gyros_have_the_planar_error_model_and_cross_axis_is_real():
    quiet = dict(gyro_noise=0.0, gyro_bias_std=0.0, accel_noise=0.0)
    # the roll and yaw gyros: the datasheet's white noise, a per-run bias of its std
    p = SensorParams(gyro_bias_std=0.0)
    s = Sensors3d(p, random.Random(0), 25.0, random.Random(1))
    rest = []
    for i in range(4000):
        r = s.read3(i * 1e-3, (0, 0, 0), (0, 0, G), 0, 0, 0)  # one reused reading
        rest.append((r.gyro_x, r.gyro_z))
    for k in (0, 1):
        assert statistics.pstdev(w[k] for w in rest) == pytest.approx(p.gyro_noise, rel=0.05)
    # cross axis (+-2 %) and scale (+-3 %): a roll rate shows on the pitch and yaw gyros
    cross = SensorParams(**quiet, gyro_scale_tolerance=0.03, gyro_cross_axis_tolerance=0.02)
    s = Sensors3d(cross, random.Random(0), 25.0, random.Random(1))
    r = s.read3(0.0, (10.0, 0.0, 0.0), (0.0, 0.0, G), 0, 0, 0)
    _, _, yx, _, zx, _ = s.gyro_cross
    assert r.gyro_y == pytest.approx(10.0 * yx, abs=2e-3) and abs(r.gyro_y) > 1e-3
    assert r.gyro_z == pytest.approx(10.0 * zx, abs=2e-3)
    assert r.gyro_x == pytest.approx(10.0 * s.gyro_scale_xz[0], abs=2e-3)
    # saturation at +-2000 deg/s and 16 g on the new axes too
    r = s.read3(0.0, (100.0, 0.0, -100.0), (0.0, 30.0 * G, G), 0, 0, 0)
    assert math.degrees(r.gyro_x) == pytest.approx(2000.0, abs=0.1)
    assert math.degrees(r.gyro_z) == pytest.approx(-2000.0, abs=0.1)
    assert r.accel_y == pytest.approx(16.0 * G, rel=1e-3)
    # the landing impact rings the roll and yaw gyros as it rings the pitch gyro
    ring = SensorParams(**quiet, ring_gyro_amplitude=math.radians(800.0))
    s = Sensors3d(ring, random.Random(0), 25.0, random.Random(1))
    rung = []
    for i in range(60):
        r = s.read3(i * 1e-3, (0, 0, 0), (0, 0, 14 * G if i >= 20 else 0.0), 0, 0, 0)
        rung.append(abs(r.gyro_x))
    assert max(rung[20:35]) > math.radians(200.0)  # drawn in [0.5, 1] x 800 deg/s
    assert max(rung[:20]) < 1e-3


# --- the attitude ---------------------------------------------------------------------------
def test_the_zxy_attitude_at_zero_roll_is_the_planar_pitch_integration():
    state, rates = RollYaw(), []
    for i in range(10):
        state, dphi, dtheta, dpsi = roll_yaw_tick(state, 0.3, 0.0, 0.1 * i, 0.0, 2, 1e-3)
        rates.append(dtheta)
        assert dphi == 0.0 and dpsi == 0.0
    assert rates == [0.1 * i for i in range(10)]  # theta_dot = w_y: the planar robot's gyro
    # 500 Hz: roll moves every second tick, by the two ticks' summed rate
    state = RollYaw()
    state, *_ = roll_yaw_tick(state, 0.0, 1.0, 0.0, 0.0, 2, 1e-3)
    assert state.roll == 0.0
    state, *_ = roll_yaw_tick(state, 0.0, 1.0, 0.0, 0.0, 2, 1e-3)
    assert state.roll == pytest.approx(2e-3)


def test_the_initial_roll_and_pitch_come_from_the_accelerometer_at_rest():
    sim = Simulation3d(seed=0)
    sim.reset(roll=math.radians(4.0), yaw=math.radians(20.0))
    ob = sim.controller.onboard
    assert math.degrees(ob.roll) == pytest.approx(4.0, abs=0.1)  # ideal sensors
    assert math.degrees(ob.pitch) == pytest.approx(0.0, abs=0.1)
    assert ob.yaw == 0.0  # set arbitrarily to zero (section 3.2)


HOP_SEEDS = (1000, 1001, 1002)


@pytest.fixture(scope="module")
def hopping() -> dict[int, dict]:
    """20 s hopping in place on the robot's own sensors (realistic), per seed: the estimate's
    error against truth and what the body did (``sim3d.onboard_figures.hop_in_place``)."""
    use_sensor_model("realistic")
    try:
        return {seed: hop_in_place(seed) for seed in HOP_SEEDS}
    finally:
        use_sensor_model("ideal")


def test_the_attitude_estimate_tracks_the_truth_while_hopping(hopping):
    """Measured (seeds 1000-1002): roll error std 0.41, 0.20, 0.43 degrees, pitch 0.28, 0.23,
    0.28 (the thesis' 200 s run: 0.91 roll, 1.10 pitch, section 3.3)."""
    for seed, run in hopping.items():
        assert run["roll_err_std_deg"] < 0.6, (seed, run)
        assert run["pitch_err_std_deg"] < 0.5, (seed, run)


def test_the_robot_hops_in_place_20_s_on_its_own_sensors_with_roll_and_yaw_held(hopping):
    """Measured (seeds 1000-1002): 30-31 hops, largest roll 3.2, 1.8, 3.1 degrees, largest
    yaw 2.3, 0.6, 1.4 degrees, 0.37, 0.17, 0.64 m from the start (dead reckoning's drift)."""
    for seed, run in hopping.items():
        assert not run["fallen"] and run["t"] >= 20.0, (seed, run)
        assert run["hops"] >= 29, (seed, run)
        assert run["roll_max_deg"] < 6.0 and run["yaw_max_deg"] < 3.0, (seed, run)
        assert run["drift_m"] < 1.5, (seed, run)


def test_shove_recovers_a_5_degree_roll_error_and_without_it_the_robot_falls(realistic):
    """The roll form of Fig. 3.6: 5 degrees added to the roll estimate at 3 s. Measured (seeds
    1000-1019): within 1 degree of the truth after 5-9 hops, never fallen; without SHOVE's
    roll corrector every one fell, 2.7-17.6 s later (seed 1000: 3.2 s; the thesis' pitch run:
    10 jumps, and a crash without the corrector)."""
    for seed in (1000, 1001):
        run = roll_error_recovery(seed, 5.0, 10.0)
        assert not run["fallen"], (seed, run)
        assert run["recovered_hops"] is not None and run["recovered_hops"] <= 10, (seed, run)
        assert run["late_err_deg"] < 1.5, (seed, run)
    assert roll_error_recovery(1000, 5.0, 10.0, shove=False)["fallen"]


def test_a_tilted_and_turned_start_and_a_lateral_push_are_recovered(realistic):
    sim = Simulation3d(seed=1003, controller=_stack(1003))
    sim.reset(roll=math.radians(5.0), yaw=math.radians(10.0))
    sim.step(2.0)
    sim.push(dvy=0.2)
    late_roll = late_turn = 0.0
    while sim.t < 12.0 and not sim.fallen:
        sim.step(0.01)
        if sim.t > 7.0:
            tr = sim.truth()
            late_roll = max(late_roll, abs(tr.roll))
            late_turn = max(late_turn, abs(tr.yaw - math.radians(10.0)))
    assert not sim.fallen
    # the roll comes back; the heading is held where it started: the initial yaw estimate is
    # zero whatever the truth (section 3.2), nothing observes yaw
    assert math.degrees(late_roll) < 6.0 and math.degrees(late_turn) < 3.0


# --- the e-stop -----------------------------------------------------------------------------
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_beyond_60_degrees_of_estimated_roll_or_pitch_the_firmware_e_stops(axis):
    ctl = OnboardController3d()
    sag = ctl.sagittal
    for angle, fallen in ((55.0, False), (61.0, True)):
        ctl.reset()
        if axis == "roll":
            ctl.set_roll_error(math.radians(angle))
        else:
            sag.pitch = math.radians(angle)
        out = ctl.step(SensorReading3d(t=0.0, accel_z=0.0))
        assert (sag.phase == Phase.FALLEN) == fallen, (axis, angle)
        assert out.leg_limp == fallen
        if fallen:
            assert out.thrust_front == out.thrust_back == out.tail_torque == 0.0


def test_a_robot_tipped_past_60_degrees_of_roll_falls_limp_in_the_simulation():
    sim = Simulation3d(seed=0)
    sim.reset(roll=math.radians(65.0))  # its accelerometer says so at rest
    sim.step(0.05)
    tr = sim.truth()
    assert sim.controller.phase == Phase.FALLEN
    assert tr.thrust_front == tr.thrust_back == 0.0 and sim._limp and sim._ut_cmd == 0.0
