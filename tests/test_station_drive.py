"""The station's drive arbitration with a recording link: who commands, zero at once,
staleness, re-arming after a takeover, E-stop from anyone. The robot's lease is faked here
(``LocalLease``: grants at once, as the robot side would); the real one: tests/test_lease*.py."""

from __future__ import annotations

import json
import math
import time

import pytest

from groundstation._drive import STALE_S, Driver
from groundstation._gamepad import InputError
from robot_link import ModeCommand, ModeRequest, RobotState
from tests.helpers import LocalLease


class RecordingLink:
    info = {"planar": True, "limits": {"vx_max": 1.5, "vz_min": 1.9, "vz_max": 4.4}}
    read_only = False
    telemetry = True

    def __init__(self) -> None:
        self.velocity: list[tuple[float, float]] = []
        self.modes: list[ModeRequest] = []
        self.tokens: list[int] = []
        """The lease token each velocity command carried."""
        self._state: RobotState | None = None
        self.state_arrival = -math.inf
        self.last_ack = None

    @property
    def state(self) -> RobotState | None:
        """The robot's newest state, as a test sets it (arriving now)."""
        return self._state

    @state.setter
    def state(self, value: RobotState | None) -> None:
        self._state, self.state_arrival = value, time.monotonic()

    def send_velocity(self, vx, vz, *, vy=0.0, yaw_rate=0.0, lease=0, sender=""):
        self.velocity.append((vx, vz))
        self.tokens.append(lease)

    def send_mode(self, mode, *, lease=0, sender=""):
        self.modes.append(mode)
        return ModeCommand(seq=len(self.modes), mode=mode, lease=lease, sender=sender)


def pad(vx_axis=0.0, held=(), t_ms=None):
    buttons = [1.0 if i in held else 0.0 for i in range(17)]
    return json.dumps(
        {
            "t_ms": time.time() * 1000 if t_ms is None else t_ms,
            "pad": {"id": "p", "axes": [0.0, vx_axis, 0.0, 0.0], "buttons": buttons},
        }
    )


@pytest.fixture
def rig():
    link, lease = RecordingLink(), LocalLease()
    return link, lease, Driver(link, lease)


def test_only_the_pilot_commands_and_release_sends_zero_once(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(2, pad(-1.0, held=[4]))  # a watcher: nothing
    assert link.velocity == []
    drv.on_frame(1, pad(-1.0, held=[4]))
    assert link.velocity == [(1.0, 3.0)]
    drv.on_frame(1, pad(-1.0, held=[4]))  # unchanged and within 1/20 s: not resent
    assert len(link.velocity) == 1
    drv.on_frame(1, pad(-1.0))  # deadman released
    drv.on_frame(1, pad(-1.0))
    assert link.velocity[1:] == [(0.0, 3.0)]
    assert link.tokens == [lease.token, lease.token]  # every command carries the pilot's token


def test_a_silent_browser_stops_commanding_after_the_stale_time(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(1, pad(-0.5, held=[4]))
    time.sleep(STALE_S + 0.05)
    drv.tick()
    assert link.velocity[-1] == (0.0, 3.0) and drv.active is None


def test_a_bad_frame_stops_commanding_and_is_reported(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(1, pad(-1.0, held=[4]))
    with pytest.raises(InputError):
        drv.on_frame(1, '{"t_ms": 1, "pad": {"id": "p", "axes": [null], "buttons": []}}')
    assert link.velocity[-1] == (0.0, 3.0)
    assert drv.client(1).bad_frames == 1


def test_takeover_with_the_deadman_held_needs_a_release_first(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(2, pad(-1.0, held=[4]))
    lease.take(2)
    drv.on_frame(2, pad(-1.0, held=[4]))
    assert link.velocity == []
    drv.on_frame(2, pad(-1.0))
    drv.on_frame(2, pad(-1.0, held=[4]))
    assert link.velocity == [(1.0, 3.0)]


def test_losing_the_lease_or_leaving_stops_the_command(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(1, pad(-1.0, held=[4]))
    lease.take(2)
    assert link.velocity[-1] == (0.0, 3.0)
    assert link.tokens[-1] == lease.token  # the zero goes out as the new pilot's
    drv.on_frame(2, pad(-1.0))
    drv.on_frame(2, pad(-0.5, held=[4]))
    n = len(link.velocity)
    drv.forget(2)
    assert len(link.velocity) == n + 1 and link.velocity[-1] == (0.0, 3.0)


def test_estop_from_a_watcher_clear_only_from_the_pilot(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    for t in (0, 600):  # B held 0.6 s by a watcher
        drv.on_frame(2, pad(held=[1], t_ms=t))
    assert link.modes == [ModeRequest.ESTOP]
    for t in (0, 1100):  # Start held 1.1 s by the watcher: ignored
        drv.on_frame(2, pad(held=[9], t_ms=t))
    for t in (0, 1100):  # ... and by the pilot: cleared
        drv.on_frame(1, pad(held=[9], t_ms=t))
    assert link.modes == [ModeRequest.ESTOP, ModeRequest.CLEAR_ESTOP]


def test_an_estop_is_resent_until_the_robot_state_says_latched(rig):
    # A lost E-stop (link cut, session re-opening) must not be left at one try: the driver
    # sends it again every RESEND_S until the robot's own state says it is latched.
    link, lease, drv = rig
    link.state = RobotState(seq=1, estop=False)
    drv.action(2, "estop")  # a watcher
    assert link.modes == [ModeRequest.ESTOP] and drv.estop.pending_sends == 1
    deadline = time.monotonic() + 0.75
    while time.monotonic() < deadline:
        drv.tick()
        time.sleep(0.02)
    assert len(link.modes) >= 3 and set(link.modes) == {ModeRequest.ESTOP}  # resent
    assert drv.estop.pending
    stale = link.state_arrival
    link.state = RobotState(seq=2, estop=True)
    link.state_arrival = stale  # a latched state from before the press does not count
    drv.tick()
    assert drv.estop.pending
    link.state = RobotState(seq=3, estop=True)  # the robot says so, after the press
    drv.tick()
    assert not drv.estop.pending and drv.estop.pending_sends is None
    n = len(link.modes)
    time.sleep(0.3)
    drv.tick()
    assert len(link.modes) == n  # confirmed: no more re-sends


def test_a_replay_gets_no_pending_estop(rig):
    link, lease, drv = rig
    link.read_only = True
    drv.action(1, "estop")
    assert link.modes == [] and not drv.estop.pending


def test_on_screen_drive_is_the_fallback(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.set_onscreen(1, True, 0.4, 3.5)
    assert link.velocity == [(0.4, 3.5)]
    drv.on_frame(1, pad(-1.0, held=[4]))  # the pad takes over while its deadman is held
    assert link.velocity[-1] == (1.0, 3.5)
    drv.set_onscreen(1, False, 0.4, 3.5)
    drv.on_frame(1, pad(0.0))
    assert link.velocity[-1] == (0.0, 3.5)


def test_a_deadman_held_through_an_estop_must_be_pressed_again(rig):
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(1, pad(-1.0, held=[4]))
    drv.action(1, "estop")
    assert link.modes == [ModeRequest.ESTOP] and link.velocity[-1] == (0.0, 3.0)
    n = len(link.velocity)
    drv.on_frame(1, pad(-1.0, held=[4]))
    assert len(link.velocity) == n  # still held: nothing
    drv.on_frame(1, pad(-1.0))
    drv.on_frame(1, pad(-1.0, held=[4]))
    assert link.velocity[-1] == (1.0, 3.0)


def test_latency_trace_ties_a_pad_change_to_the_command_it_sent():
    """``hopper bench station`` traces each pad change (its browser timestamp) to the
    VelocityCommand it produced; a pad timestamp that is not a number changes nothing."""
    from robot_link import VelocityCommand

    class SeqLink(RecordingLink):
        def send_velocity(self, vx, vz, *, vy=0.0, yaw_rate=0.0, lease=0, sender=""):
            super().send_velocity(vx, vz)
            return VelocityCommand(seq=len(self.velocity), t_sent=time.time(), vx=vx, vz=vz)

    link, lease = SeqLink(), LocalLease()
    drv = Driver(link, lease)
    traced = []
    drv.trace = traced.append
    lease.acquire_if_free(1)

    def frame(vx_axis, ts):
        d = json.loads(pad(vx_axis, held=[4]))
        d["pad"]["ts"] = ts
        return json.dumps(d)

    t0 = time.time()
    drv.on_frame(1, frame(-1.0, 1234.5))
    drv.on_frame(1, frame(-1.0, 1234.5))  # the same state again: nothing new sent
    drv.on_frame(1, frame(-0.5, "soon"))  # not a number: still drives, not traced
    assert [v for v, _ in link.velocity] == [1.0, pytest.approx(0.339, abs=0.01)]
    assert traced[0]["pad_ts"] == 1234.5 and traced[0]["seq"] == 1
    assert t0 <= traced[0]["recv"] <= traced[0]["t_sent"] <= time.time()
    assert traced[1]["seq"] is None and len(traced) == 2


def test_bench_counts_a_change_the_page_never_polled_with_the_state_that_replaced_it():
    """``hopper bench station`` does not drop the changes a held main thread never saw (the
    worst waits): each counts until the command of the change that replaced it arrived."""
    from benches.station import _hop_summary, _match_changes

    changes = [1000.0, 1100.0, 1200.0, 1300.0]  # browser ms
    browser = {  # 1100 was replaced by 1200 before any poll; 1300 polled, then lost
        1000.0: {"poll": 1004.0, "sent": 1005.0},
        1200.0: {"poll": 1290.0, "sent": 1291.0},
        1300.0: {"poll": 1302.0, "sent": 1303.0},
    }
    station = {
        1000.0: {"recv": 1.006, "t_sent": 1.007, "seq": 1},
        1200.0: {"recv": 1.292, "t_sent": 1.293, "seq": 2},
        1300.0: {"recv": 1.304, "t_sent": 1.305, "seq": 3},
    }
    arrivals = {1: 1.008, 2: 1.294}  # seq 3 never arrived
    rows, superseded = _match_changes(changes, browser, station, arrivals, skew=0.0)
    assert [r["change"] for r in rows] == [1.0, 1.2]
    assert superseded == [{"change": 1.1, "robot": 1.294}]
    lat = {
        "rows": rows,
        "superseded": superseded,
        "n": 4,
        "skew_ms": 0.0,
        "loop_lag_ms": [],
        "gc_ms": [],
        "bench_lag_ms": [],
        "long_task_ms": [],
        "window_s": 1.0,
    }
    out = _hop_summary(lat, "pad")
    assert out["pad_delivered_pct"] == 75.0 and out["pad_superseded_pct"] == 25.0
    # totals: 8, 194 (the superseded one) and 94 ms; the poll hop only the polled two
    assert out["pad_latency_p50_ms"] == pytest.approx(94.0)
    assert out["pad_over_50ms_pct"] == pytest.approx(200.0 / 3)
    assert out["pad_poll_p50_ms"] == pytest.approx((4.0 + 90.0) / 2)


def test_the_lease_going_elsewhere_sends_nothing_the_robot_would_drop(rig):
    """When no browser of this station holds the lease any more (taken by another station or
    ``hopper pub``, or lapsed) the driver stops at once without a command: it would carry no
    valid token, and the robot already ended the old pilot's command itself."""
    link, lease, drv = rig
    lease.acquire_if_free(1)
    drv.on_frame(1, pad(-1.0, held=[4]))
    n = len(link.velocity)
    lease.release(1)  # as RobotLease.poll reports a lease gone to a client elsewhere
    assert len(link.velocity) == n and drv.active is None
    drv.on_frame(1, pad(-1.0, held=[4]))
    drv.tick()
    assert len(link.velocity) == n
