"""Chapter 4's algebra against the thesis' own numbers (Table 4.1, Fig. 4.4, eqs. 4.1-4.22)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from onboard.launch_landing import (
    balance_angle_limit,
    balance_velocity_limit,
    coupling_correction,
    jump_plan,
    launch_lean,
    launch_liftoff_time,
    leap_plan,
    leg_angle_after_apex,
    push_off_motor_angle,
    touchdown_angle,
)
from onboard.leaning import (
    LeaningGains,
    LeaningParams,
    balance_offset_step,
    feedforward_gains,
    leaning_control,
    leaning_states,
    pole_placement_gains,
    tail_torque,
    toppling_time_constant,
    wheel_velocity_gain,
)

P = LeaningParams()


def test_plant_constants_match_table_4_1():
    assert toppling_time_constant(P, P.r_min) == pytest.approx(0.10, abs=0.005)
    assert wheel_velocity_gain(P, P.r_min) == pytest.approx(-0.032, abs=0.001)


def test_pole_placement_gives_the_gains_salto_ran():
    # triple pole at -12 crouched: k0 = -1728, k1 = -432, k2 = -36 (salto_robot_facts.md)
    assert pole_placement_gains(-12, -12, -12) == (-36, -432, -1728)
    k_dd, k_d, k_m = pole_placement_gains(-9, -9, -9)
    assert (k_dd, k_d, k_m) == (-27, -243, -729)
    # the closed loop of eq. 4.4 has exactly those poles
    A = np.array([[k_dd, k_d, k_m], [1, 0, 0], [0, 1, 0]], dtype=float)
    assert np.allclose(np.sort(np.linalg.eigvals(A).real), [-9, -9, -9], atol=1e-3)
    a1, a2, a3 = feedforward_gains(-12, -12, -12)
    assert (a1, a2, a3) == pytest.approx((432 / -1728, -36 / -1728, 1 / -1728))


def test_leaning_controller_and_torque():
    t_t, g_w = toppling_time_constant(P, P.r_min), wheel_velocity_gain(P, P.r_min)
    states = leaning_states(0.05, 0.0, 0.0, t_t, g_w)
    assert states == (0.0, 0.05, 0.0)
    gains = LeaningGains(*pole_placement_gains(-12, -12, -12))
    # leaning forward at rest: the commanded theta'' pushes it back (k_d theta < 0)
    acc = leaning_control(states, gains)
    assert acc == pytest.approx(-432 * 0.05)
    # eq. 4.1 (tau on the wheel; the chassis feels -tau): upright and still needs none;
    # holding a forward lean takes exactly the gravity torque; tipping back spins the wheel
    # forward
    assert tail_torque(P, P.r_min, 0.0, 0.0) == pytest.approx(0.0)
    assert tail_torque(P, P.r_min, 0.1, 0.0) == pytest.approx(0.111 * 0.09 * 9.81 * math.sin(0.1))
    assert tail_torque(P, P.r_min, 0.0, -1.0) > 0.0


def test_balance_offset_observer_integrates_the_offset_that_m_reveals():
    gains = LeaningGains(*pole_placement_gains(-12, -12, -12))
    # an estimate 0.04 rad too far forward settles eq. 4.3 at M = -k_d e / k_m = -0.01 rad s
    # (k_d = -432, k_m = -1728); -(k_m / k_d) M / tau = 4 * 0.01 / 0.5 = 0.08 rad/s
    assert balance_offset_step(0.0, -0.01, gains, 0.001, 0.5, 0.1) == pytest.approx(8e-5)
    assert balance_offset_step(0.02, 0.0, gains, 0.001, 0.5, 0.1) == 0.02  # M = 0: holds
    assert balance_offset_step(0.0999, -1.0, gains, 0.001, 0.5, 0.1) == 0.1  # clamped
    # closing the loop on the settled M: the estimate converges on the true offset
    e, off = 0.04, 0.0
    for _ in range(5000):
        m = -gains.k_d * (e - off) / gains.k_m
        off = balance_offset_step(off, m, gains, 0.001, 0.5, 0.1)
    assert off == pytest.approx(e, abs=1e-4)


def test_standing_robot_learns_a_drifted_vertical_and_stops_its_wheel():
    """Section 4.2: a 3 degree error of the estimated vertical while standing. The leaning
    controller alone keeps the robot upright by spinning the wheel steadily (M != 0), which
    eats the torque it balances with; the balance offset observer learns the error, so the
    wheel stops and the attitude estimate is right again."""
    from sim2d.experiments.leaping import standing_sim

    for observer in (True, False):
        sim = standing_sim(1, offset_observer=observer)
        ctl = sim.controller
        sim.inject_attitude_error(math.radians(3.0))
        sim.step(3.0)
        tail0 = sim.truth().tail_angle
        sim.step(0.5)
        wheel_speed = abs(sim.truth().tail_angle - tail0) / 0.5
        assert abs(sim.truth().pitch) < 0.01 and ctl.standing
        if observer:
            assert ctl.balance_offset == pytest.approx(math.radians(3.0), abs=0.004)
            assert wheel_speed < 3.0
        else:
            assert ctl.balance_offset == 0.0 and wheel_speed > 30.0


def test_launch_trajectory_dwells_and_lifts_off_where_the_thesis_says():
    a, T = 30.0, 0.07
    theta, rate, acc = launch_lean(8.5 * T, a, T)
    assert theta == pytest.approx(9 * a * T * T / 8) == pytest.approx(0.165, abs=1e-3)
    assert rate == pytest.approx(0.0, abs=1e-12) and acc == 0.0
    assert launch_lean(12 * T, a, T)[0] == pytest.approx(theta)  # the dwell
    # M = integral of theta returns to 0 at 317 T / 36
    ts = np.linspace(0.0, 10 * T, 200001)
    m = np.cumsum([launch_lean(t, a, T)[0] for t in ts]) * (ts[1] - ts[0])
    crossing = ts[np.where((m[:-1] < 0) & (m[1:] >= 0))[0][0]]
    assert crossing == pytest.approx(launch_liftoff_time(T), abs=2e-4)


def test_jump_planner_push_off_and_coupling():
    v_xc, theta_c, a = jump_plan(0.0, 0.0, 0.351, 0.0, 3.38, 0.07)
    # hand-worked eq. 4.6: 0.351 g 3.38 / (2 0.234 g + 3.38^2 + 3.38 * 3.38)
    expect = 0.351 * 9.81 * 3.38 / (2 * 0.234 * 9.81 + 2 * 3.38**2)
    assert v_xc == pytest.approx(expect)
    assert theta_c == pytest.approx(math.atan(expect / 3.38))
    assert a == pytest.approx(8 * theta_c / (9 * 0.07**2))
    with pytest.raises(ValueError, match="cannot reach"):
        jump_plan(0.0, 0.0, 0.1, 1.0, 2.0, 0.07)
    assert push_off_motor_angle(3.38) == pytest.approx(17 * 3.38 + 18.5)
    assert leg_angle_after_apex(-4.0) == pytest.approx(65.0)
    # eq. 4.22: G_omega3 ~ -5e-4, so 60 rad of leg motor adds ~0.014 rad of lean forward
    assert coupling_correction(1.0, 60.0) == pytest.approx(0.0143, abs=5e-4)
    assert coupling_correction(-1.0, 60.0) == pytest.approx(-coupling_correction(1.0, 60.0))


def test_exact_leap_plan_lands_the_foot_where_eq_4_12_puts_it():
    """leap_plan against a flight worked by hand: liftoff r from the foot at the lean, a
    parabola, and touchdown with the leg at eq. 4.12's angle for the touchdown velocity."""
    g, vz, r_lo, r_td = 9.81, 2.2, 0.223, 0.2275
    v_xc, theta_c, a = leap_plan(
        0.1, 0.0, 0.4, 0.0, vz, 0.07, r_liftoff=r_lo, r_touchdown=lambda _: r_td
    )
    assert theta_c == pytest.approx(math.atan(v_xc / vz)) and a == pytest.approx(
        8 * theta_c / (9 * 0.07**2)
    )
    x_lo, z_lo = 0.1 + r_lo * math.sin(theta_c), r_lo * math.cos(theta_c)
    th_td = 0.0
    for _ in range(5):
        t_f = (vz + math.sqrt(vz * vz - 2 * g * (r_td * math.cos(th_td) - z_lo))) / g
        th_td = touchdown_angle(v_xc, vz - g * t_f)
    assert x_lo + v_xc * t_f - r_td * math.sin(th_td) == pytest.approx(0.4, abs=1e-5)
    # eq. 4.6 puts the landing foot r_max theta_c ahead of the CG; eq. 4.12 nearer, so the
    # exact plan asks for more speed than eq. 4.6 for the same 0.30 m
    assert v_xc > jump_plan(0.1, 0.0, 0.4, 0.0, vz, 0.07)[0] + 0.02
    with pytest.raises(ValueError, match="cannot reach"):
        leap_plan(0.0, 0.0, 0.1, 1.0, 2.0, 0.07, r_liftoff=r_lo, r_touchdown=lambda _: r_td)


def test_landing_flight_extends_the_leg_by_eq_4_20():
    """After apex of a landing flight the leg lengthens with the fall (eq. 4.20), to full
    extension for a fall faster than ~2.8 m/s; a hopping flight holds its 0.2275 m."""
    from sim2d.experiments.leaping import standing_sim

    sim = standing_sim(1)
    ctl = sim.controller
    ctl.start_leap(30.0, 0.07, ctl.leap_push(3.88))
    while sim.truth().in_stance:
        sim.step(0.0005)
    legs = []
    while not sim.truth().in_stance:
        legs.append((sim.truth().vz, sim.truth().leg_length))
        sim.step(0.0005)
    rising = [leg for vz, leg in legs if 0.5 < vz < 1.5]  # after liftoff's ringing
    assert max(rising) == pytest.approx(0.2275, abs=0.002)
    assert legs[-1][0] < -3.0 and legs[-1][1] > 0.232  # leg_max 0.234


def test_touchdown_angle_and_balance_limits():
    t_t = toppling_time_constant(P, P.r_min)
    assert touchdown_angle(0.5, -4.0, offset=0.0) == pytest.approx(-t_t * 0.5 / (0.09 + t_t * 4.0))
    assert touchdown_angle(0.0, -4.0) == pytest.approx(math.radians(-1.0))
    assert balance_angle_limit(-4.0) == pytest.approx(0.040, abs=0.002)  # thesis: +-0.040 rad
    assert balance_velocity_limit() == pytest.approx(0.20, abs=0.015)  # thesis: ~0.20 m/s


def test_land_mode_balances_a_hard_landing_and_fails_far_outside_the_limit():
    from sim2d.experiments.landing_limits import balances

    assert balances(-4.0)  # eq. 4.12's angle, then the leaning controller: stands
    assert balances(-4.0, angle_error=0.01) and balances(-4.0, velocity_error=0.05)
    assert not balances(-4.0, angle_error=0.08)  # twice eq. 4.13's limit
    assert not balances(-4.0, velocity_error=0.4)  # twice eq. 4.14's
