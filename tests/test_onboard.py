"""The onboard algorithms against hand-worked numbers from the thesis' equations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from onboard import (
    Brain,
    BrainParams,
    FirmwareParams,
    OnboardController,
    Phase,
    ShoveParams,
    Target,
    flight_time,
    horizontal_speed_limit,
    load_default_model,
    pitch_correction,
    planned_takeoff_velocity,
)
from onboard.attitude import attitude_from_accelerometer, euler_zxy_rates
from onboard.brain import interpolate
from onboard.dfphc import DfphcModel, push_monomials, theta_monomials
from onboard.leg_model import LegParams, crank_angle
from onboard.observer import ObserverParams, StanceObserver, cg_velocity_from_leg
from onboard.shove import roll_correction

G = 9.81


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def test_zxy_euler_rates_match_the_rotation_matrices():
    phi, theta, psi = 0.2, 0.3, -0.4
    w = np.array([0.5, -1.2, 0.7])  # body rates, rad/s

    def R(ph, th, ps):  # ZXY: R = Rz(psi) Rx(phi) Ry(theta)
        return _rot("z", ps) @ _rot("x", ph) @ _rot("y", th)

    dphi, dtheta, dpsi = euler_zxy_rates(phi, theta, *w)
    h = 1e-6
    dR = (R(phi + dphi * h, theta + dtheta * h, psi + dpsi * h) - R(phi, theta, psi)) / h
    skew = R(phi, theta, psi).T @ dR  # = [w]x
    assert skew[2, 1] == pytest.approx(w[0], abs=1e-5)
    assert skew[0, 2] == pytest.approx(w[1], abs=1e-5)
    assert skew[1, 0] == pytest.approx(w[2], abs=1e-5)
    assert euler_zxy_rates(0.0, 0.0, 0.1, 0.2, 0.3) == pytest.approx((0.1, 0.2, 0.3))


def test_initial_attitude_from_gravity():
    roll, pitch = attitude_from_accelerometer(-G * math.sin(0.1), 0.0, G * math.cos(0.1))
    assert (roll, pitch) == pytest.approx((0.0, 0.1))
    with pytest.raises(ValueError, match="no gravity"):
        attitude_from_accelerometer(0.0, 0.0, 0.0)


def test_velocity_planner_flight_time_and_takeoff_velocity():
    # section 2.2: t_f = v_tz/g + sqrt(v_tz^2 - 2 g (p_tz - p_lz))/g
    assert flight_time(3.0, 0.0, 0.0) == pytest.approx(2 * 3.0 / G)
    assert flight_time(4.0, 0.43, 0.0) == pytest.approx((4.0 + math.sqrt(16 - 2 * G * 0.43)) / G)
    vx, vz = planned_takeoff_velocity((0.0, 0.0), (0.6, 0.0), 3.0)
    assert (vx, vz) == pytest.approx((0.6 / (6.0 / G), 3.0))
    with pytest.raises(ValueError, match="cannot reach"):
        flight_time(2.0, 0.43, 0.0)


def test_shove_corrector_is_the_thesis_formula_with_its_clamps():
    p = ShoveParams()
    # theta_s = K_x v_ex - K_e (theta_TD - theta_c); K_x = 1.5 deg/(m/s), K_e = 0.5
    got = pitch_correction(p, 0.3, 0.1, math.radians(0.4), math.radians(0.2))
    assert math.degrees(got) == pytest.approx(1.5 * 0.2 - 0.5 * 0.2)
    # |v_e| clamped to 0.5 m/s, the correction to 0.92 degrees
    assert math.degrees(pitch_correction(p, 2.0, 0.0, 0.0, 0.0)) == pytest.approx(0.75)
    assert math.degrees(pitch_correction(p, 0.5, 0.0, -0.2, 0.0)) == pytest.approx(0.92)
    assert math.degrees(roll_correction(p, 0.2, 0.0, 0.0, 0.0)) == pytest.approx(-0.2)


def test_joystick_speed_limit_tightens_at_low_vz():
    p = BrainParams()
    assert horizontal_speed_limit(p, 1.9) == pytest.approx(0.95)
    assert horizontal_speed_limit(p, 4.0) == pytest.approx(1.5)
    brain = Brain(p)
    assert brain.set_velocity(1.4, 2.0) == (1.0, 2.0, True)
    with pytest.raises(ValueError, match="finite"):
        brain.set_velocity(math.nan, 3.0)


def test_stance_observer_integrates_the_leg_model():
    leg = LegParams()
    obs = StanceObserver(ObserverParams(leg=leg))
    obs.start(crank_angle(leg, leg.leg_max), 1.0)  # extending at 1 m/s, no encoder error
    obs.update(crank_angle(leg, leg.leg_max), 1.0, 0.0, 0.001)
    # F = MA (1 - K_f) f_spring(1 rad) - c l_dot = 30 * 0.8 * 0.4133 - 0.5 = 9.419 N
    accel = (30 * 0.8 * (0.384 + 0.0293) - 0.5) / 0.106 - G
    assert obs.leg_rate == pytest.approx(1.0 + accel * 0.001, rel=1e-3)
    # v_LO = l_dot b_z + l omega b_x
    assert cg_velocity_from_leg(0.2, 2.0, 0.0, 0.0) == pytest.approx((0.0, 2.0))
    assert cg_velocity_from_leg(0.2, 0.0, 0.0, 1.0) == pytest.approx((0.2, 0.0))


def test_dfphc_polynomials_have_the_thesis_symmetries_and_linear_terms():
    # the thesis' degree 3: 16 and 19 monomials in the planar subset; the committed fit is
    # of degree 5 (60 and 66)
    assert len(theta_monomials()) == 16 and len(push_monomials()) == 19
    assert len(theta_monomials(5)) == 60 and len(push_monomials(5)) == 66
    m = load_default_model()
    assert m.degree == 5
    for args in [(0.5, -3.0, 1.0, 3.5), (-1.2, -2.4, 0.3, 2.8)]:
        a, c, b, d = args
        # f_theta odd in (v_ix, v_tx); f_push even
        assert m.touchdown_pitch(-a, c, -b, d) == pytest.approx(-m.touchdown_pitch(a, c, b, d))
        assert m.push_angle(-a, c, -b, d) == pytest.approx(m.push_angle(a, c, b, d))
    lin = dict(zip(theta_monomials(m.degree), m.theta, strict=True))
    # eq. 2.1: f_theta = -0.2071 v_ix + 0.078 v_tx + ...
    assert lin[(1, 0, 0, 0)] == pytest.approx(-0.2071, rel=0.1)
    assert lin[(0, 0, 1, 0)] == pytest.approx(0.078, rel=0.15)
    assert m.touchdown_pitch(0.0, -3.3, 0.0, 3.3) == pytest.approx(0.0, abs=1e-12)


def test_dfphc_is_deadbeat_in_the_simulated_stance():
    from sim2d._stance import StanceRunner

    m = load_default_model()
    runner = StanceRunner()
    for vi, vt in [((0.0, -3.3), (0.0, 3.3)), ((1.0, -3.0), (0.5, 3.0)), ((0.0, -3.0), (1.0, 3.5))]:
        o = runner.run(*vi, m.touchdown_pitch(*vi, *vt), m.push_angle(*vi, *vt))
        assert o.valid
        assert o.vx == pytest.approx(vt[0], abs=0.1)
        assert o.vz == pytest.approx(vt[1], abs=0.15)


def test_dfphc_wheel_terms_have_the_symmetry_and_are_fitted():
    m = load_default_model()
    assert any(m.theta_wheel) and any(m.spin) and any(m.spin_wheel)
    for a, c, b, d, w in [(0.5, -3.0, 1.0, 3.5, 20.0), (-1.2, -2.4, 0.3, 2.8, -35.0)]:
        # mirrored motion: the wheel turns the other way, the angle and next wheel speed flip
        th, spin = m.touchdown_pitch(a, c, b, d, w), m.next_wheel_speed(a, c, b, d, w)
        assert m.touchdown_pitch(-a, c, -b, d, -w) == pytest.approx(-th)
        assert m.next_wheel_speed(-a, c, -b, d, -w) == pytest.approx(-spin)
    # a model without wheel coefficients is the thesis' controller (older coefficient files)
    bare = DfphcModel(theta=m.theta, push=m.push, degree=m.degree)
    assert bare.touchdown_pitch(0.5, -3.0, 1.0, 3.5, 40.0) == (
        pytest.approx(m.touchdown_pitch(0.5, -3.0, 1.0, 3.5))
    )


def test_dfphc_accounts_for_the_tail_wheel_in_the_firmware_timed_stance():
    from sim2d.fit_dfphc import FirmwareStanceRunner

    m = load_default_model()
    runner = FirmwareStanceRunner()
    for vi, vt, w in [((0.5, -3.3), (0.5, 3.3), 30.0), ((1.0, -3.0), (-0.5, 3.0), -25.0)]:
        q = m.push_angle(*vi, *vt)
        vox, voz, w_next, ok = runner.run(*vi, m.touchdown_pitch(*vi, *vt, w), q, w)
        assert ok
        assert vox == pytest.approx(vt[0], abs=0.025)
        assert voz == pytest.approx(vt[1], abs=0.05)
        # ignoring the wheel misses by 0.06-0.07 m/s (0.04 m of foot placement per hop)
        vox0, *_ = runner.run(*vi, m.touchdown_pitch(*vi, *vt), q, w)
        assert abs(vox0 - vt[0]) > 0.05
        # the wheel speed the next touchdown will see (the body held still in flight)
        assert m.next_wheel_speed(*vi, vox, voz, w) == pytest.approx(w_next, abs=1.5)


def test_foothold_sequencing_targets_the_flight_after_the_stance():
    brain = Brain()
    a, b = Target(0.5, 0.0), Target(1.0, 0.0)
    brain.set_footholds([a, b])
    assert brain.takeoff_velocity(0.0, 0.0, 0.0, 0.0, 0.0)[0] > 0.0  # aims at a
    assert brain.on_touchdown() is None  # that flight came from velocity mode
    assert brain.launched_toward == a  # this stance launches toward a
    assert brain.on_touchdown() == a  # landed (near) a
    assert brain.on_touchdown() == b
    # the queue is empty: hold the last foothold (hop in place on it)
    assert brain.on_touchdown() == b
    assert brain.takeoff_velocity(1.0, 0.0, 1.0, 0.0, 0.0)[0] == pytest.approx(0.0, abs=0.02)
    brain.set_footholds([])
    assert not brain.following_footholds


def test_lookup_tables_interpolate_linearly_and_hold_their_ends():
    table = ((1.0, 10.0), (2.0, 30.0), (4.0, 34.0))
    assert interpolate(table, 1.5) == pytest.approx(20.0)  # 10 + 20 * 0.5
    assert interpolate(table, 3.0) == pytest.approx(32.0)  # 30 + 4 * 0.5
    assert interpolate(table, 2.0) == pytest.approx(30.0)
    assert interpolate(table, 0.2) == 10.0 and interpolate(table, 9.0) == 34.0
    with pytest.raises(ValueError, match="strictly increasing"):
        interpolate(((1.0, 0.0), (1.0, 1.0)), 1.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        Brain(BrainParams(controller="raibert", raibert_push_table=((20.0, 3.0), (10.0, 2.0))))


def test_raibert_thrust_and_neutral_point_come_from_the_tables():
    # section 2.3: push (our leg length l) looked up from v_tz alone; Ts likewise
    p = BrainParams(
        controller="raibert",
        raibert_k=0.02,
        raibert_push_table=((10.0, 2.0), (20.0, 3.0), (30.0, 4.0)),  # (push rad, vz m/s)
        raibert_stance_table=((2.0, 0.06), (4.0, 0.08)),  # (vz m/s, Ts s)
    )
    brain = Brain(p)
    assert brain.raibert_push(3.5) == pytest.approx(25.0)
    assert brain.raibert_stance_time(3.5) == pytest.approx(0.075)
    # x_f = v Ts/2 + K (v - v_tx) = 1.0 * 0.075 / 2 + 0.02 * (1.0 - 0.5) = 0.0475 m
    th = brain.touchdown_pitch(1.0, -3.0, (0.5, 3.5))
    assert th == pytest.approx(-math.asin(0.0475 / 0.2275))
    # the push ignores the touchdown velocity, and no liftoff error feeds back into it
    assert brain.push_angle(0.0, -2.0) == brain.push_angle(1.5, -4.4) == pytest.approx(25.0)
    brain.on_liftoff((0.0, 2.0), 0.0, first=True)
    brain.on_liftoff((0.0, 2.0), 0.0)  # 1.5 m/s short of the planned 3.5
    assert brain.push_angle(0.0, -3.0) == pytest.approx(25.0)
    # the committed tables: six measured pairs spanning the brain's vz range
    d = BrainParams()
    assert len(d.raibert_push_table) == len(d.raibert_stance_table) == 6
    assert [v for _, v in d.raibert_push_table] == [v for v, _ in d.raibert_stance_table]
    assert d.raibert_push_table[0][1] <= d.vz_min + 0.05
    assert d.raibert_push_table[-1][1] >= d.vz_max - 0.05
    assert all(0.05 < ts < 0.1 for _, ts in d.raibert_stance_table)


def test_raibert_tables_are_what_fit_raibert_measures():
    import json

    from tests.helpers import hopper

    res = hopper("fit-raibert", "--json", timeout=120)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout.splitlines()[-1])
    d = BrainParams()
    assert [tuple(r) for r in got["push_table"]] == list(d.raibert_push_table)
    assert [tuple(r) for r in got["stance_table"]] == list(d.raibert_stance_table)
    assert all(r["steady"] and r["vz_std"] < 0.03 for r in got["runs"])


@pytest.mark.parametrize("mocap", [True, False])
def test_raibert_stack_follows_a_velocity_command(mocap):
    """What ``hopper sim --controller raibert`` runs: the table's push holds the commanded vz;
    the measured Ts (longer than the neutral point wants) and K leave vx short with motion
    capture (0.38 m/s of 0.5) and ahead with onboard estimation (0.59)."""
    from sim2d import Simulation

    ctl = OnboardController(FirmwareParams(mocap=mocap), BrainParams(controller="raibert"))
    sim = Simulation(seed=0, controller=ctl)
    sim.set_command(0.5, 3.0)
    sim.run(hops=30)
    assert not sim.fallen
    rec = sim.pop_hop_records()[-10:]
    assert np.mean([r.vz_liftoff for r in rec]) == pytest.approx(3.0, abs=0.05)
    assert 0.3 < np.mean([r.vx_liftoff for r in rec]) < 0.7


@pytest.mark.parametrize("controller", ["dfphc", "raibert"])
def test_planner_places_the_target_foot_by_the_stance_after_it(controller):
    # reversing after the target puts that foot further ahead of the CG (the leg reaches
    # forward to stop): the CG needs to travel less, ~0.05 m over a 0.68 s flight and stance
    vx = []
    for x2 in (2.0, 1.0, 0.0):
        brain = Brain(BrainParams(controller=controller))
        brain.set_footholds([Target(1.0, 0.0, 3.0), Target(x2, 0.0, 3.0)])
        vx.append(brain.takeoff_velocity(0.0, 0.0, 0.0, 0.0, 0.0)[0])
    assert vx[0] > vx[1] > vx[2]
    assert 0.04 < vx[0] - vx[2] < 0.15


class _Reading:
    def __init__(self, t, gyro_y=0.0):
        self.t = t
        self.gyro_y = gyro_y
        self.accel_x, self.accel_z = 0.0, G
        self.crank_angle = crank_angle(LegParams(), 0.2275)
        self.motor_angle = 25.0 * self.crank_angle
        self.spring_twist = 0.0
        self.tail_angle = 0.0


def test_firmware_integrates_the_gyro_and_cuts_power_beyond_60_degrees():
    ctl = OnboardController()
    ctl.initialize_attitude(-G * math.sin(0.05), G * math.cos(0.05))
    assert ctl.pitch == pytest.approx(0.05)
    t = 0.0
    for _ in range(100):  # 0.1 s at 2 rad/s
        t += 0.001
        out = ctl.step(_Reading(t, 2.0))
    assert ctl.pitch == pytest.approx(0.05 + 0.2, abs=0.003)
    assert not out.leg_limp and ctl.phase is Phase.FLIGHT
    for _ in range(400):
        t += 0.001
        out = ctl.step(_Reading(t, 2.0))
    assert ctl.phase is Phase.FALLEN and out.leg_limp and out.tail_torque == 0.0


def test_onboard_stack_stands_balanced_then_hops_again():
    from sim2d import Simulation

    ctl = OnboardController()  # onboard estimation: gyro, encoders, no truth
    sim = Simulation(seed=0, controller=ctl)
    sim.run(hops=4)
    ctl.set_hopping(False)
    sim.step(3.0)
    hops = ctl.hops
    samples = []
    for _ in range(30):  # 30 s standing on the point foot, balanced by the leaning controller
        sim.step(1.0)
        samples.append(sim.truth())
    assert ctl.hops == hops
    assert all(s.in_stance and not s.fallen for s in samples)
    assert max(abs(s.pitch) for s in samples[5:]) < math.radians(2.0)
    wheel = sim.robot.chassis.angular_velocity - sim.robot.wheel.angular_velocity
    assert abs(wheel) < 100.0  # the wheel's speed is regulated, short of its 120 rad/s
    ctl.set_hopping(True)
    sim.run(hops=4)
    assert not sim.fallen and ctl.hops == hops + 4


def test_foot_height_from_the_foothold_landed_on():
    """Onboard estimation in foothold mode: a touchdown on the foothold's surface gives the
    foot its height; one beside it (on the desk beyond the seat) keeps dead reckoning."""
    from types import SimpleNamespace

    from onboard import BrainParams, FirmwareParams, OnboardController, Target

    seat = Target(0.585, 0.42, 2.6)
    for drift, anchored in ((0.05, True), (0.29, False)):
        ctl = OnboardController(FirmwareParams(), BrainParams())
        ctl.set_footholds([seat, seat])
        ctl.brain.on_touchdown()  # the stance that launched toward the seat
        leg = 0.2
        ctl.x, ctl.z = 0.6, seat.z + drift + leg  # dead-reckoned: the foot `drift` above it
        r = SimpleNamespace(t=1.0, crank_angle=0.5, spring_twist=0.1)
        ctl._touchdown(r, leg, 0.0, 1.0)
        if anchored:
            assert ctl.foot[1] == seat.z and abs(ctl.z - (seat.z + leg)) < 1e-12
        else:
            assert abs(ctl.foot[1] - (seat.z + drift)) < 1e-12
