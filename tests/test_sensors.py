"""The sensor models (sim2d._sensors): "ideal" as before, "realistic" with datasheet-class
imperfections drawn from the seed."""

from __future__ import annotations

import json
import math
import random

from sim2d import SensorParams, Sensors, SimParams
from sim2d._sensors import sensor_model, use_sensor_model
from tests.helpers import hopper

G = 9.81


def _sensors(params: SensorParams, seed: int = 0) -> Sensors:
    return Sensors(params, random.Random(seed), 25.0)


def test_ideal_is_the_simulators_default_and_draws_no_imperfections():
    # (``hopper sim`` and ``SimParams()``; the experiments default to realistic)
    assert sensor_model() == "ideal"
    assert SimParams().sensors == SensorParams()
    assert not SensorParams().imperfect
    s = _sensors(SensorParams())
    assert s.gyro_scale == 1.0 and s.misalignment == 0.0 and s.encoder_offsets == (0, 0, 0)
    # the ideal model's random sequence is that of a plain bias draw
    assert s.gyro_bias == random.Random(0).gauss(0.0, SensorParams().gyro_bias_std)


def test_realistic_draws_per_run_imperfections_from_the_seed():
    p = SensorParams.realistic()
    a, b, c = _sensors(p, 1), _sensors(p, 1), _sensors(p, 2)
    assert (a.gyro_scale, a.misalignment, a.encoder_offsets) == (
        b.gyro_scale,
        b.misalignment,
        b.encoder_offsets,
    )
    assert a.gyro_scale != c.gyro_scale and a.encoder_offsets != c.encoder_offsets
    for seed in range(50):
        s = _sensors(p, seed)
        assert abs(s.gyro_scale - 1.0) <= 0.03
        assert all(abs(k) <= 0.02 for k in s.accel_cross)
        assert all(abs(k) <= math.radians(0.1) / G for k in s.g_sensitivity)


def test_use_sensor_model_sets_what_new_simparams_get():
    use_sensor_model("realistic")
    try:
        assert SimParams().sensors == SensorParams.realistic()
    finally:
        use_sensor_model("ideal")
    assert SimParams().sensors == SensorParams()


def _gyro_series(params: SensorParams, forces: list[float], rate: float = 0.0) -> list[float]:
    s = _sensors(params, 3)
    out = []
    for i, fz in enumerate(forces):
        out.append(s.read(i * 1e-3, rate, 0.0, fz, 0.1, 2.5, 0.0).gyro_y)
    return out


def test_touchdown_impact_rings_the_gyro_and_can_saturate_it():
    quiet = SensorParams(gyro_noise=0.0, gyro_bias_std=0.0, accel_noise=0.0)
    ringing = SensorParams(
        gyro_noise=0.0,
        gyro_bias_std=0.0,
        accel_noise=0.0,
        ring_gyro_amplitude=math.radians(8000.0),
        ring_accel_amplitude=8.0 * G,
    )
    flight_then_stance = [0.0] * 20 + [14.0 * G] * 70 + [0.0] * 20
    assert max(map(abs, _gyro_series(quiet, flight_then_stance))) < 1e-3
    rung = _gyro_series(ringing, flight_then_stance)
    assert max(map(abs, rung[:20])) < 1e-3  # nothing before the impact
    assert max(map(abs, rung[20:40])) >= math.radians(1999.0)  # saturated at full scale
    assert max(map(abs, rung[-20:])) < 1e-3  # decayed within the stance


def test_accelerometer_saturates_at_16_g():
    s = _sensors(SensorParams(accel_noise=0.0))
    r = s.read(0.0, 0.0, 0.0, 25.0 * G, 0.0, 0.0, 0.0)
    assert 15.99 * G <= r.accel_z <= 16.0 * G


def test_g_sensitivity_and_scale_error_act_on_the_gyro():
    p = SensorParams(
        gyro_noise=0.0,
        gyro_bias_std=0.0,
        accel_noise=0.0,
        gyro_scale_tolerance=0.03,
        gyro_g_sensitivity=math.radians(0.1) / G,
    )
    s = _sensors(p, 5)
    at_rest = s.read(0.0, 0.0, 0.0, G, 0.0, 0.0, 0.0).gyro_y
    assert abs(at_rest) < 1e-3  # the at-rest calibration removed 1 g's share
    stance = s.read(1e-3, 0.0, 0.0, 14.0 * G, 0.0, 0.0, 0.0).gyro_y
    assert abs(stance - s.g_sensitivity[1] * 13.0 * G) < 2e-3
    spin = s.read(2e-3, 10.0, 0.0, G, 0.0, 0.0, 0.0).gyro_y
    assert abs(spin - 10.0 * s.gyro_scale) < 2e-3


def _last_json(*args: str) -> dict:
    res = hopper("experiment", *args, "--json")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.splitlines()[-1])


def test_every_experiment_says_which_sensors_estimation_and_estimator_ran():
    run = ("dead-reckoning", "--duration", "6")
    ours = _last_json(*run)  # the experiments' defaults
    assert (ours["sensors"], ours["estimation"], ours["estimator"]) == (
        "realistic",
        "onboard",
        "ours",
    )
    thesis = _last_json(*run, "--estimator", "thesis")
    assert thesis["estimator"] == "thesis"
    assert thesis["pitch_err_std_deg"] != ours["pitch_err_std_deg"]  # another estimator ran
    mocap = _last_json(*run, "--estimation", "mocap", "--sensors", "ideal")
    assert (mocap["estimation"], mocap["sensors"]) == ("mocap", "ideal")
    # leaps run on motion capture unless told (as in the thesis' chapter 4)
    assert _last_json("leap-precision", "--jumps", "1")["estimation"] == "mocap"


def test_estimation_asked_of_the_reference_controller_is_one_clear_error():
    res = hopper("experiment", "hop-in-place", "--estimation", "onboard", "--json")
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [
        "hopper experiment hop-in-place: error: --estimation onboard does not apply: this "
        "experiment runs the truth-fed reference controller, not the onboard stack"
    ]
