"""The brain's command rules (docs/architecture.md, "Safety rules"), with the times passed in.
The commands here come from the lease holder (the lease itself: tests/test_lease.py)."""

from __future__ import annotations

import itertools

from robot_link import LeaseAction, LeaseRequest, Mode, ModeCommand, ModeRequest, VelocityCommand
from robot_link.lease_auth import sign
from robot_link.robot_side.lease import LeaseParams, PilotLease
from robot_link.robot_side.supervisor import SafetyParams, Supervisor

T0 = 1_700_000_000.0


def piloted(params: SafetyParams | None = None) -> tuple[Supervisor, type, type]:
    """A supervisor whose lease one client holds (and never lapses here), with the velocity
    and mode command builders that sign with its grant."""
    sup = Supervisor(params or SafetyParams(), lease=PilotLease(LeaseParams(lapse_s=1e9)))
    req = LeaseRequest(t_sent=T0, action=LeaseAction.ACQUIRE, client="pilot", name="pilot")
    d = sup.on_lease(req, T0, T0, 0.0)
    counter = itertools.count(1)

    def signed(cls):
        def build(**fields):
            return sign(cls(**fields), d.key, lease=d.token, auth_seq=next(counter))

        return build

    return sup, signed(VelocityCommand), signed(ModeCommand)


def test_fresh_command_is_followed_then_hop_in_place_after_timeout():
    sup, VelocityCommand, _ = piloted()
    assert sup.on_velocity(VelocityCommand(t_sent=T0, vx=0.5, vz=3.2), T0 + 0.01, T0 + 0.01)
    sp = sup.setpoint(T0 + 0.1)
    assert (sp.vx, sp.vz, sp.fresh) == (0.5, 3.2, True)
    later = sup.setpoint(T0 + 0.01 + 0.31)
    assert (later.vx, later.vz, later.fresh) == (0.0, 3.0, False)


def test_stale_and_out_of_order_commands_are_dropped():
    sup, VelocityCommand, _ = piloted()
    assert not sup.on_velocity(VelocityCommand(t_sent=T0, vx=1.0), T0 + 0.5, T0 + 0.5)
    assert sup.on_velocity(VelocityCommand(t_sent=T0 + 1.0, vx=0.2), T0 + 1.01, T0 + 1.01)
    assert not sup.on_velocity(VelocityCommand(t_sent=T0 + 0.9, vx=0.9), T0 + 1.02, T0 + 1.02)
    assert sup.dropped_stale == 2
    assert sup.setpoint(T0 + 1.05).vx == 0.2


def test_out_of_range_is_clamped_and_reported():
    sup, VelocityCommand, _ = piloted(SafetyParams(vx_max=1.5, vz_min=1.9, vz_max=4.4))
    sup.on_velocity(VelocityCommand(t_sent=T0, vx=9.0, vz=0.5), T0, T0)
    sp = sup.setpoint(T0)
    assert (sp.vx, sp.vz, sp.clamped) == (1.5, 1.9, True)
    assert sup.setpoint(T0 + 0.4).clamped is False  # expired: hop in place is within limits
    sup.on_velocity(VelocityCommand(t_sent=T0 + 0.5, vx=-0.3, vz=3.0), T0 + 0.5, T0 + 0.5)
    assert sup.setpoint(T0 + 0.5).clamped is False


def test_estop_latches_until_cleared():
    sup, _, ModeCommand = piloted()
    assert sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP)).mode is Mode.ESTOP
    refused = sup.on_mode(ModeCommand(mode=ModeRequest.HOP))
    assert not refused.accepted and "clear it first" in refused.reason
    assert sup.estop
    cleared = sup.on_mode(ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=sup.estop_epoch))
    assert cleared.accepted and not sup.estop and cleared.mode is Mode.IDLE
    assert sup.on_mode(ModeCommand(mode=ModeRequest.HOP)).mode is Mode.HOP


def test_a_clear_naming_an_older_latch_never_undoes_a_later_estop():
    """Invariant 1: clear (its answer lost) -> E-stop -> the clear again (a retry, a delayed
    duplicate): the second E-stop stays latched; only a clear naming it unlatches."""
    sup, _, ModeCommand = piloted()
    assert sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP)).accepted
    first = sup.estop_epoch
    clear = ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=first)
    assert sup.on_mode(clear).accepted and not sup.estop
    assert sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP)).accepted
    assert sup.estop_epoch == first + 1
    replayed = sup.on_mode(clear)  # the same bytes again: a replay, refused as one
    assert not replayed.accepted and replayed.unauthorized and sup.estop
    # the same clear sent again (a retry, newly signed): it names the old latch
    late = sup.on_mode(ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=first))
    assert not late.accepted and sup.estop and sup.mode is Mode.ESTOP
    assert f"epoch {first}" in late.reason and sup.refused_clears == 1
    # an E-stop while latched starts a new epoch too: a clear sent before it is stale
    stale = ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=sup.estop_epoch)
    assert sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP)).accepted
    assert not sup.on_mode(stale).accepted and sup.estop
    named = ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=sup.estop_epoch)
    assert sup.on_mode(named).accepted and not sup.estop


def test_command_age_is_judged_against_the_holder_s_clock_offset():
    """Invariant 6: a holder whose clock is 5 s behind drives normally (its offset is
    measured from its own lease requests); a command claiming to come from the future is
    dropped and counted; the hold timeout runs on the monotonic clock passed in."""
    sup = Supervisor(lease=PilotLease(LeaseParams(lapse_s=1e9)))
    behind = 5.0
    req = LeaseRequest(t_sent=T0 - behind, action=LeaseAction.ACQUIRE, client="p", name="p")
    d = sup.on_lease(req, 100.0, T0, 0.0)
    assert sup.lease.clock_offset == behind
    fresh = sign(
        VelocityCommand(t_sent=T0 + 1.0 - behind - 0.01, vx=0.4), d.key, lease=d.token, auth_seq=1
    )
    assert sup.on_velocity(fresh, 101.0, T0 + 1.0)
    stale = sign(
        VelocityCommand(t_sent=T0 + 2.0 - behind - 0.4, vx=0.5), d.key, lease=d.token, auth_seq=2
    )
    assert not sup.on_velocity(stale, 102.0, T0 + 2.0) and sup.dropped_stale == 1
    future = sign(
        VelocityCommand(t_sent=T0 + 3.0 - behind + 0.2, vx=0.6), d.key, lease=d.token, auth_seq=3
    )
    assert not sup.on_velocity(future, 103.0, T0 + 3.0) and sup.dropped_future == 1
    assert sup.setpoint(101.2).vx == 0.4 and not sup.setpoint(101.31).fresh


def test_modes_that_need_footholds_are_refused_without_a_plan():
    sup, _, ModeCommand = piloted()
    for req in (ModeRequest.LEAP, ModeRequest.FOOTHOLDS):
        decision = sup.on_mode(ModeCommand(mode=req))
        assert not decision.accepted and "no foothold plan" in decision.reason
        assert sup.mode is Mode.HOP
    assert sup.on_mode(ModeCommand(mode=ModeRequest.LEAP), footholds=1).mode is Mode.LEAP
    assert sup.on_mode(ModeCommand(mode=ModeRequest.LAND)).mode is Mode.LAND


def test_the_robot_s_clock_ignores_wall_clock_steps(monkeypatch):
    """Invariant 6: the robot side's Unix time of a receive is its monotonic time anchored at
    the start, so a step of the wall clock (NTP, a user) changes no command age."""
    import time

    from robot_link.robot_side.lease_desk import RobotClock

    clock = RobotClock()
    before = clock.unix()
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 3600.0)  # the wall clock jumps 1 h
    after = clock.unix()
    assert 0.0 <= after - before < 0.5
