"""The 3D Salto-1P on MuJoCo (``sim3d``): the model as built, hopping in place with roll and
yaw held (on the robot's own sensors since the 3D onboard stack: tests/test_onboard3d.py), and
its sagittal agreement with the planar model (issue 25's first "done when")."""

from __future__ import annotations

import math
import statistics
import subprocess
import sys

import pytest

from sim2d import SimParams, Simulation
from sim2d._sensors import use_sensor_model
from sim2d.experiments import hop_in_place
from sim2d.experiments._common import make_controller
from sim3d import (
    GRAM_FORCE,
    SagittalController3d,
    Sim3dParams,
    Simulation3d,
    ThrusterPd,
    ThrusterPdParams,
    build_model,
    euler_zxy,
)
from sim3d._simulation import _quaternion_zxy, _rotation
from sim3d.experiments import measure_agreement


def test_the_model_as_built_has_the_robots_mass_inertia_and_thrusters():
    import mujoco

    m = build_model()
    planar = SimParams()
    mass = {m.body(i).name: m.body_mass[i] for i in range(m.nbody)}
    assert mass["chassis"] == pytest.approx(0.100)
    assert mass["chassis"] + mass["wheel"] + mass["foot"] == pytest.approx(planar.total_mass)
    assert list(m.body("chassis").inertia) == pytest.approx([9.3e-5, 1.2e-4, 5.5e-5])
    assert m.body("wheel").inertia[1] == pytest.approx(3.3e-5)  # I_2, about body y
    assert list(m.body_pos[m.body("wheel").id]) == [0.0, 0.0, 0.0]  # the tail at the CG
    assert m.opt.timestep == 0.0005  # 2 kHz
    assert list(m.opt.gravity) == [0.0, 0.0, -9.81]
    assert list(m.jnt_range[m.joint("leg").id]) == pytest.approx([0.090, 0.234])  # r_min, r_max
    assert list(m.jnt_axis[m.joint("tail").id]) == [0.0, 1.0, 0.0]
    # two thrusters along body +y, 8 cm above the CG, 4 cm ahead and behind, -5..+7 gf
    for name, x in (("thruster_front", 0.04), ("thruster_back", -0.04)):
        a = m.actuator(name)
        assert list(a.ctrlrange) == pytest.approx([-5 * GRAM_FORCE, 7 * GRAM_FORCE])
        assert list(a.gear) == [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        assert list(m.site(name).pos) == pytest.approx([x, 0.0, 0.08])
    # the front thruster at full force: +y force, roll torque -h F, yaw torque +d F
    d = mujoco.MjData(m)
    d.qpos[2] = 1.0
    d.ctrl[:] = (7 * GRAM_FORCE, 0.0)
    mujoco.mj_forward(m, d)
    f = 7 * GRAM_FORCE
    assert list(d.qfrc_actuator[:6]) == pytest.approx([0, f, 0, -0.08 * f, 0, 0.04 * f])
    # asked for more than the limit, MuJoCo gives the limit
    d.ctrl[:] = (1.0, -1.0)
    mujoco.mj_forward(m, d)
    assert d.actuator_force[0] == pytest.approx(7 * GRAM_FORCE)
    assert d.actuator_force[1] == pytest.approx(-5 * GRAM_FORCE)


def test_zxy_euler_angles_round_trip():
    for yaw, roll, pitch in ((0.3, -0.2, 0.5), (-2.0, 0.4, -0.1), (0.0, 0.0, 0.0)):
        got = euler_zxy(_rotation(*_quaternion_zxy(yaw, roll, pitch)))
        assert got == pytest.approx((yaw, roll, pitch), abs=1e-12)


def test_the_thruster_pd_rolls_on_the_sum_and_yaws_on_the_difference():
    pd = ThrusterPd()
    front, back = pd.forces(math.radians(2.0), 0.0, 0.0, 0.0)
    assert front == pytest.approx(back) and front > 0.0  # rolled +x: push +y above the CG
    front, back = pd.forces(0.0, 0.0, math.radians(2.0), 0.0)
    assert front == pytest.approx(-back) and front < 0.0  # yawed +z: the front pushes -y
    front, back = pd.forces(math.radians(90.0), 0.0, 0.0, 0.0)  # saturated
    assert front == back == pytest.approx(7 * GRAM_FORCE)


def test_the_robot_hops_in_place_for_ten_seconds_with_roll_and_yaw_held():
    """On its own (ideal) sensors: the roll and yaw loops run on the gyro attitude, so they
    are held as well as the estimate holds them (measured: 0.18 and 0.20 degrees at most;
    0.01 when the loops read the truth, before the 3D onboard stack); tests/test_onboard3d.py
    has the realistic sensors."""
    sim = Simulation3d(seed=0)
    worst_roll = worst_yaw = 0.0
    while sim.t < 10.0:
        sim.step(0.01)
        tr = sim.truth()
        worst_roll, worst_yaw = max(worst_roll, abs(tr.roll)), max(worst_yaw, abs(tr.yaw))
    assert not sim.fallen
    assert sim.hop_count >= 14  # ~0.66 s a hop at vz 3 m/s
    assert math.degrees(worst_roll) < 0.5 and math.degrees(worst_yaw) < 0.5
    assert math.hypot(tr.x, tr.y) < 0.3  # in place


def test_a_roll_and_yaw_disturbance_is_recovered_and_without_the_thrusters_it_falls():
    sim = Simulation3d(seed=0)
    sim.reset(roll=math.radians(5.0), yaw=math.radians(10.0))
    sim.step(2.0)
    sim.push(dvy=0.2)  # and a lateral shove mid-run
    late_roll = late_turn = 0.0
    while sim.t < 10.0 and not sim.fallen:
        sim.step(0.01)
        if sim.t > 5.0:
            tr = sim.truth()
            late_roll = max(late_roll, abs(tr.roll))
            late_turn = max(late_turn, abs(tr.yaw - math.radians(10.0)))
    assert not sim.fallen
    # on the robot's own sensors (measured 1.35 and 0.21 degrees; the truth-fed loops of the
    # first slice: under 1.0 and 0.5 from yaw 0): the heading is held where the robot was put
    # down, since its initial yaw estimate is zero whatever the truth (section 3.2)
    assert math.degrees(late_roll) < 2.0 and math.degrees(late_turn) < 0.5
    off = SagittalController3d(thrusters=ThrusterPd(ThrusterPdParams(0.0, 0.0, 0.0, 0.0)))
    limp = Simulation3d(seed=0, controller=off)
    limp.reset(roll=math.radians(5.0), yaw=math.radians(10.0))
    limp.run(seconds=3.0)
    assert limp.fallen


REPORTING_SEEDS = range(1000, 1020)
"""The seeds issue 25 keeps for reported figures (never used to choose a parameter;
docs/experiments.md), all of them: the goal is checked on every one (seed 1010 misses it on
the 3D onboard stack: KNOWN_MISSES). Seeds 0-15 were used to set the lateral placement, the
stance bookkeeping and the roll estimator's gain; the gap's cause is the planar model's 2 kHz
step (test_the_planar_model_at_8_khz_agrees_with_the_3d_one)."""


@pytest.fixture(scope="module")
def agreements() -> dict[int, dict]:
    """``hopper experiment hop-in-place --model salto3d --seed S`` for each reporting seed (the
    realistic sensors, our estimator), as its run computes it (~1.5 s a seed)."""
    use_sensor_model("realistic")
    try:
        return {seed: measure_agreement(3.0, 12, seed=seed) for seed in REPORTING_SEEDS}
    finally:
        use_sensor_model("ideal")


def test_both_models_hop_in_the_thesis_ranges(agreements):
    runs = agreements.values()
    assert not any(run[model]["fallen"] for run in runs for model in ("planar", "salto3d"))
    # roll on the gyro attitude (realistic sensors): largest roll of the 12 hops, median 3.2
    # degrees, 9.1 at most (seed 1014); 0.01 when the roll loop read the truth
    assert statistics.median(run["salto3d"]["roll_max_deg"] for run in runs) < 5.0
    assert all(run["salto3d"]["roll_max_deg"] < 10.0 for run in runs)
    for model in ("planar", "salto3d"):

        def median(key: str, model: str = model) -> float:
            return statistics.median(run[model][key] for run in runs)

        assert 60.0 <= median("stance_ms") <= 80.0  # thesis ~70 ms (section 1.4)
        assert 10.0 <= median("peak_accel_g") <= 16.0  # thesis ~14 g
        assert abs(median("takeoff_vz") - 3.0) < 0.15
    # thesis 7.7 %: neither model is there (planar 0.1004, 3D 0.099: docs/experiments.md, a
    # finding); the 3D one is held to 0.10, which the planar one misses
    assert statistics.median(run["salto3d"]["duty_factor"] for run in runs) <= 0.10


def _misses(agreements: dict[int, dict]) -> dict[int, dict]:
    """The seeds whose stance, peak acceleration or apex is off by more than the 5 % goal."""
    return {
        seed: {key: round(run["relative_difference"][key], 4) for key in hop_in_place.AGREED}
        for seed, run in agreements.items()
        if not run["agreement"]
        or any(
            abs(run["relative_difference"][key]) > hop_in_place.AGREEMENT_GOAL
            for key in hop_in_place.AGREED
        )
    }


KNOWN_MISSES = {1010}
"""The reporting seeds on which the goal is not met (a finding: docs/experiments.md)."""


def test_no_reporting_seed_but_the_known_one_misses_the_five_percent_goal(agreements):
    """The goal's expected failure below hides nothing more: every other seed meets it."""
    assert set(_misses(agreements)) <= KNOWN_MISSES, _misses(agreements)


@pytest.mark.xfail(
    strict=True,
    reason="not met on 1 of 20 seeds since the 3D robot flies on its own sensors: seed 1010's "
    "apex -5.40 %, stance -4.82 % (docs/experiments.md, 'The 3D model against the planar one')",
)
def test_stance_time_peak_acceleration_and_apex_agree_within_five_percent(agreements):
    """The goal as issue 25 sets it, not widened: 5 %, on every reporting seed. Measured with
    the truth-fed roll and yaw loops: apex -2.6 to -4.9 %, stance -2.1 to -4.5 %; on the 3D
    onboard stack (roll and yaw on the gyro attitude, 3-axis sensors) the apex moves -0.17
    points on the mean (0.44 std a seed) and seed 1010 misses: -5.40 % (was -4.52)."""
    assert _misses(agreements) == {}


def _figures(sim) -> dict:
    sim.set_command(0.0, 3.0)
    return hop_in_place.hop_figures(sim, 12, 9.81)


def test_the_planar_model_at_8_khz_agrees_with_the_3d_one():
    """The cause of the 2 kHz gap: with a step 4x finer (the firmware still at 1 kHz) the
    planar model's figures move onto the 3D model's, which itself barely moves with the step."""
    fine = SimParams(dt=0.000125, control_every=8)
    planar = _figures(Simulation(fine, seed=0, controller=make_controller(seed=0)))
    solid = _figures(Simulation3d(seed=0, controller=SagittalController3d(make_controller(seed=0))))
    for key in ("stance_ms", "peak_accel_g", "apex_m", "takeoff_vz"):
        assert solid[key] == pytest.approx(planar[key], rel=0.015), key


def test_without_mujoco_salto3d_says_what_to_install_in_one_line():
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "from hopper.cli import main\n"
        "sys.exit(main(['experiment', 'hop-in-place', '--model', 'salto3d', '--json']))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install" in lines[0] and "sim3d" in lines[0], res.stderr
    assert res.stdout == ""


def test_sim3d_params_reuse_the_planar_robot():
    p = Sim3dParams()
    assert p.planar == SimParams()
    assert p.total_mass == SimParams().total_mass
    assert p.thruster_force_max == pytest.approx(0.0686, abs=1e-4)  # 7 gram-force


def test_the_same_seed_gives_the_same_trajectory():
    runs = []
    for _ in range(2):
        sim = Simulation3d(seed=3)
        sim.reset(roll=math.radians(2.0))
        sim.step(1.5)
        runs.append((sim.truth(), sim.pop_hop_records()))
    assert runs[0] == runs[1]


def test_e_stop_turns_the_thrusters_off_and_the_leg_limp():
    sim = Simulation3d(seed=0)
    sim.reset(roll=math.radians(3.0))  # the thrusters work against it
    sim.step(0.3)
    assert abs(sim.truth().thrust_front) > 0.0
    sim.set_estop(True)
    sim.step(0.01)
    tr = sim.truth()
    assert tr.thrust_front == tr.thrust_back == 0.0
    assert sim._limp and sim._ut_cmd == 0.0
