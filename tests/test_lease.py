"""The robot side's pilot lease (robot_link/robot_side/lease.py and the supervisor's use of it),
pure code with the times passed in. Clients here sign as robot_link.lease_link.LeaseClient
does, with the key of their grant (docs/safety.md, invariant 2)."""

from __future__ import annotations

import dataclasses
import itertools

from robot_link import (
    FootholdPlan,
    LeaseAction,
    LeaseChange,
    LeaseRequest,
    Mode,
    ModeCommand,
    ModeRequest,
    VelocityCommand,
)
from robot_link.lease_auth import sign
from robot_link.robot_side.lease import LeaseDecision, LeaseParams, PilotLease
from robot_link.robot_side.supervisor import Supervisor

T0 = 1_700_000_000.0
ACQUIRE, TAKE, RELEASE, HEARTBEAT = (
    LeaseAction.ACQUIRE,
    LeaseAction.TAKE,
    LeaseAction.RELEASE,
    LeaseAction.HEARTBEAT,
)


_GRANTS: dict[tuple[int, str], tuple[int, bytes]] = {}
"""(id of the lease, client) -> (token, key) of that client's newest grant."""
_SEQ = itertools.count(1)


def signer(lease: object, client: str):
    """Sign a message as ``client``'s LeaseClient would, with its newest grant."""
    token, key = _GRANTS.get((id(lease), client), (0, b"\0" * 16))
    return lambda msg: sign(msg, key, lease=token, auth_seq=next(_SEQ))


def ask(lease: PilotLease, action: LeaseAction, client: str, t: float = T0) -> LeaseDecision:
    """One request of ``client`` (heartbeats and releases signed with its grant's key)."""
    req = LeaseRequest(t_sent=t, action=action, client=client, name=f"name of {client}")
    if action in (HEARTBEAT, RELEASE):
        req = signer(lease, client)(req)
    d = lease.request(req, now=t, now_unix=t, now_robot=t - T0)
    if d.key:
        _GRANTS[(id(lease), client)] = (d.token, d.key)
    return d


def test_acquire_is_granted_while_free_and_refused_while_held():
    lease = PilotLease(LeaseParams(lapse_s=100.0), first_token=41)
    a = ask(lease, ACQUIRE, "a")
    assert a.accepted and a.changed and a.token == 41
    assert lease.holder.client == "a" and lease.holder.name == "name of a"
    assert lease.change is LeaseChange.GRANTED and lease.since_unix == T0
    b = ask(lease, ACQUIRE, "b", T0 + 5)
    assert not b.accepted and not b.changed and b.token == 0
    assert b.reason == "piloted by name of a for 5 s"
    assert lease.holder.client == "a"
    # a repeat (its reply lost, or someone using a's public id): a new grant, announced, the
    # old key void
    again = ask(lease, ACQUIRE, "a", T0 + 0.5)
    assert again.accepted and again.changed and again.token == 42 and again.key != a.key


def test_lease_first_come_explicit_takeover_and_release():
    """What the station's own lease did (tests/test_gamepad.py before the lease moved to the
    robot side), with the robot's lease."""
    lease, changes = PilotLease(LeaseParams(lapse_s=100.0)), []

    def note(decision):
        if decision.changed:
            changes.append(lease.holder.client if lease.holder else None)
        return decision

    assert note(ask(lease, ACQUIRE, "1")).accepted and not note(ask(lease, ACQUIRE, "2")).accepted
    assert lease.holder.client == "1"
    assert note(ask(lease, TAKE, "2")).accepted and lease.previous_name == "name of 1"
    assert not note(ask(lease, RELEASE, "1")).accepted  # not the holder: nothing happens
    assert note(ask(lease, RELEASE, "2")).accepted and lease.holder is None
    assert changes == ["1", "2", None]


def test_take_moves_the_lease_with_a_new_token_and_names_the_old_holder():
    lease = PilotLease(LeaseParams(lapse_s=100.0), first_token=7)
    ask(lease, ACQUIRE, "a")
    took = ask(lease, TAKE, "b", T0 + 2)
    assert took.accepted and took.changed and took.token == 8
    assert took.reason == "control taken from name of a"
    assert lease.holder.client == "b" and lease.change is LeaseChange.TAKEN
    assert lease.previous_name == "name of a" and lease.since_unix == T0 + 2
    assert ask(lease, TAKE, "c", T0 + 3).token == 9  # from anyone, again
    free = PilotLease(first_token=1)
    assert ask(free, TAKE, "a").accepted and free.change is LeaseChange.GRANTED


def test_release_by_the_holder_only():
    lease = PilotLease()
    ask(lease, ACQUIRE, "a")
    refused = ask(lease, RELEASE, "b")
    assert not refused.accepted and "not the holder" in refused.reason
    assert lease.holder.client == "a"
    done = ask(lease, RELEASE, "a", T0 + 1)
    assert done.accepted and done.changed and lease.holder is None
    assert lease.change is LeaseChange.RELEASED and lease.previous_name == "name of a"
    assert ask(lease, ACQUIRE, "b", T0 + 2).accepted  # free again


def test_the_lease_lapses_without_heartbeats():
    lease = PilotLease(LeaseParams(lapse_s=1.0))
    token = ask(lease, ACQUIRE, "a").token
    for k in range(1, 9):  # a heartbeat every 0.25 s keeps it
        hb = ask(lease, HEARTBEAT, "a", T0 + 0.25 * k)
        assert hb.accepted and hb.token == token
    assert not lease.lapse(T0 + 2.0 + 0.99, T0 + 2.0 + 0.99, 2.99)
    assert lease.holder is not None
    assert lease.lapse(T0 + 2.0 + 1.01, T0 + 2.0 + 1.01, 3.01)
    assert lease.holder is None and lease.change is LeaseChange.LAPSED
    assert lease.previous_name == "name of a"
    # the lapsed holder's next heartbeat is refused: it learns it lost the lease
    late = ask(lease, HEARTBEAT, "a", T0 + 3.1)
    assert not late.accepted and late.reason.startswith("lease lost")
    # a heartbeat from a client that does not hold it is refused too
    ask(lease, ACQUIRE, "b", T0 + 4)
    assert not ask(lease, HEARTBEAT, "a", T0 + 4.1).accepted


def test_a_request_arriving_after_the_lapse_sees_the_lease_free():
    lease = PilotLease(LeaseParams(lapse_s=1.0))
    ask(lease, ACQUIRE, "a")
    b = ask(lease, ACQUIRE, "b", T0 + 1.5)  # nobody checked in between: lapse first
    assert b.accepted and lease.holder.client == "b" and lease.change is LeaseChange.GRANTED


def test_tokens_check_commands_and_count_the_rest_with_their_sender():
    lease = PilotLease(first_token=0xFFFFFFFF)
    # nobody holds it: every command is refused
    assert not lease.authorize(VelocityCommand(sender="early bird"))
    token = ask(lease, ACQUIRE, "a").token
    assert token == 0xFFFFFFFF
    assert lease.authorize(signer(lease, "a")(VelocityCommand(sender="name of a")))
    assert not lease.authorize(VelocityCommand(lease=0))
    assert lease.last_rejected == "a sender with no name"
    assert not lease.authorize(VelocityCommand(lease=token - 1, sender="pub@h pid 9"))
    assert (lease.rejected, lease.last_rejected) == (3, "pub@h pid 9")
    a_signs = signer(lease, "a")
    took = ask(lease, TAKE, "b")
    assert took.token == 1  # wrapped past 0: a token is never 0
    assert not lease.authorize(a_signs(VelocityCommand()))  # the old holder's grant is dead
    assert lease.authorize(signer(lease, "b")(VelocityCommand(sender="name of b")))


def test_a_command_is_the_holder_s_only_if_signed_with_its_key_and_never_twice():
    """Invariant 2, the robot's half: a command that carries the holder's token (it is seen
    on every command) but is not signed with the grant's key, or is signed with another key,
    or is a signed command seen before, is refused and counted by reason."""
    lease = PilotLease()
    d = ask(lease, ACQUIRE, "pilot")
    signed = sign(VelocityCommand(vx=0.5), d.key, lease=d.token, auth_seq=1)
    assert lease.authorize(signed)
    forged = dataclasses.replace(signed, vx=1.5)  # the pilot's token and signature, new vx
    assert not lease.authorize(forged)
    other_key = sign(VelocityCommand(vx=1.5), b"\x01" * 16, lease=d.token, auth_seq=2)
    assert not lease.authorize(other_key)
    unsigned = VelocityCommand(vx=1.5, lease=d.token, auth_seq=3)
    assert not lease.authorize(unsigned)
    assert not lease.authorize(signed)  # replayed as it was
    older = sign(VelocityCommand(vx=0.1), d.key, lease=d.token, auth_seq=1)
    assert not lease.authorize(older)  # a counter that does not increase
    assert lease.rejected_by_reason == {"bad signature": 3, "replayed": 2}
    # each kind of command counts on its own (they travel on different keys)
    assert lease.authorize(
        sign(ModeCommand(mode=ModeRequest.HOP), d.key, lease=d.token, auth_seq=1)
    )
    # a heartbeat or a release with the holder's public id but without its key is refused
    forged_release = LeaseRequest(action=RELEASE, client="pilot", lease=d.token, auth_seq=9)
    refused = lease.request(forged_release, now=T0, now_unix=T0, now_robot=0.0)
    assert not refused.accepted and lease.holder is not None and lease.holder.client == "pilot"


def test_a_request_without_a_client_id_is_refused():
    lease = PilotLease()
    req = LeaseRequest(action=ACQUIRE, client="", name="x")
    assert not lease.request(req, now=T0, now_unix=T0, now_robot=0.0).accepted
    assert lease.holder is None


def granted(sup: Supervisor, client: str = "a", t: float = T0):
    """Acquire for ``client``: its signer (a function that signs a command with its grant)."""
    req = LeaseRequest(t_sent=t, action=LeaseAction.ACQUIRE, client=client, name=client)
    d = sup.on_lease(req, t, t, t - T0)
    assert d.accepted
    _GRANTS[(id(sup.lease), client)] = (d.token, d.key)
    return signer(sup.lease, client)


def test_supervisor_drops_commands_without_the_current_token():
    sup = Supervisor()
    vel = VelocityCommand(t_sent=T0, vx=0.5, sender="rogue")
    assert not sup.on_velocity(vel, T0 + 0.01, T0 + 0.01)
    signed = granted(sup)
    assert sup.on_velocity(signed(VelocityCommand(t_sent=T0, vx=0.5)), T0 + 0.01, T0 + 0.01)
    assert sup.setpoint(T0 + 0.02).vx == 0.5
    token = sup.lease.holder.token
    assert not sup.authorize(FootholdPlan(lease=token + 1, sender="old plan"))
    assert sup.authorize(signed(FootholdPlan()))
    stand = sup.on_mode(ModeCommand(mode=ModeRequest.STAND, lease=0, sender="x"))
    assert (
        not stand.accepted and stand.unauthorized and stand.reason == "not the pilot: piloted by a"
    )
    assert sup.mode is Mode.HOP
    assert sup.on_mode(signed(ModeCommand(mode=ModeRequest.STAND))).accepted
    assert sup.lease.rejected == 3 and sup.lease.last_rejected == "x"


def test_estop_from_anyone_latches_and_clearing_it_needs_the_lease():
    sup = Supervisor()
    signed = granted(sup)
    # a client without the lease stops the robot
    stop = sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP, sender="watcher"))
    assert stop.accepted and sup.estop and sup.mode is Mode.ESTOP
    assert sup.lease.rejected == 0  # not a rejected command
    # ... but cannot clear it, nor can anyone but the holder
    clear = sup.on_mode(ModeCommand(mode=ModeRequest.CLEAR_ESTOP, sender="watcher"))
    assert not clear.accepted and sup.estop
    assert not sup.on_mode(signed(ModeCommand(mode=ModeRequest.HOP))).accepted  # latched
    clear = signed(ModeCommand(mode=ModeRequest.CLEAR_ESTOP, estop_epoch=sup.estop_epoch))
    assert sup.on_mode(clear).accepted
    assert not sup.estop
    # with nobody holding the lease, an E-stop still latches
    release = signed(LeaseRequest(action=LeaseAction.RELEASE, client="a"))
    assert sup.on_lease(release, T0 + 1, T0 + 1, 1.0).accepted and sup.lease.holder is None
    assert sup.on_mode(ModeCommand(mode=ModeRequest.ESTOP)).accepted and sup.estop


def test_a_takeover_or_lapse_ends_the_command_in_force_at_once():
    sup = Supervisor()
    a = granted(sup, "a")
    assert sup.on_velocity(a(VelocityCommand(t_sent=T0, vx=1.0)), T0, T0)
    assert sup.setpoint(T0 + 0.1).fresh
    # b's clock is 0.07 s behind the robot's: its take says so, and its commands are judged so
    take = LeaseRequest(t_sent=T0 + 0.03, action=LeaseAction.TAKE, client="b")
    took = sup.on_lease(take, T0 + 0.1, T0 + 0.1, 0.1)
    _GRANTS[(id(sup.lease), "b")] = (took.token, took.key)
    b = signer(sup.lease, "b")
    sp = sup.setpoint(T0 + 0.11)  # not 0.3 s later: now
    assert (sp.fresh, sp.vx) == (False, 0.0)
    assert not sup.on_velocity(a(VelocityCommand(t_sent=T0 + 0.12, vx=1.0)), T0 + 0.12, T0 + 0.12)
    # the new holder's clock may be behind the old one's: its commands are not "out of order"
    assert sup.on_velocity(b(VelocityCommand(t_sent=T0 + 0.05, vx=0.3)), T0 + 0.13, T0 + 0.13)
    assert sup.setpoint(T0 + 0.14).vx == 0.3
    assert not sup.tick(T0 + 0.9, T0 + 0.9, 0.9)
    assert sup.tick(T0 + 1.2, T0 + 1.2, 1.2)  # b sent no heartbeat since its take at T0 + 0.1
    assert sup.lease.holder is None and not sup.setpoint(T0 + 1.21).fresh


def test_a_takeover_ends_the_old_holder_s_foothold_mode():
    """What the old pilot asked for does not outlive its lease: foothold mode falls back to
    hopping (the robot holds the spot) and the process is told to drop the plan."""
    sup = Supervisor()
    a = granted(sup, "a")
    assert sup.on_mode(a(ModeCommand(mode=ModeRequest.FOOTHOLDS)), footholds=2).accepted
    assert sup.mode is Mode.FOOTHOLDS
    changes = sup.holder_changes
    take = LeaseRequest(t_sent=T0 + 1, action=LeaseAction.TAKE, client="b", name="b")
    assert sup.on_lease(take, T0 + 1, T0 + 1, 1.0).accepted
    assert sup.mode is Mode.HOP and sup.holder_changes == changes + 1
