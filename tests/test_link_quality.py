"""The station's link-quality figures (groundstation/_link.py) and their HUD lines: the command
round trip matched on the seq the robot echoes, over a sliding window, and the E-stop line
while the robot has not yet said it latched. Real Zenoh on loopback for the round trip."""

from __future__ import annotations

import time

from groundstation._hud import link_lines, round_trip_line
from groundstation._link import QUALITY_WINDOW_S, LinkStatus, RobotLink, _RoundTrips, percentile
from robot_link import LinkStats, RobotState, encode, open_session, zenoh_config
from tests.helpers import free_port


def test_percentile_is_nearest_rank():
    values = sorted(float(v) for v in range(1, 101))
    assert percentile(values, 0.5) == 50.0
    assert percentile(values, 0.99) == 99.0
    assert percentile([7.0], 0.99) == 7.0


def test_round_trips_time_the_first_echo_and_forget_what_the_robot_skipped():
    rt = _RoundTrips()
    for seq, t in ((1, 10.0), (2, 10.05), (3, 10.10)):
        rt.sent(seq, t)
    rt.echoed(1, 10.02)
    rt.echoed(1, 10.03)  # the same echo in the next state: not a second sample
    rt.echoed(3, 10.30)  # 2 was superseded before the robot took it: never timed
    rt.echoed(2, 10.31)  # a late echo of a forgotten seq is no sample either
    assert [round(ms) for ms in rt.window(10.4)] == [20, 200]
    assert rt.window(10.30 + QUALITY_WINDOW_S + 0.1) == []  # out of the window


def test_a_link_times_its_velocity_commands_by_the_states_that_echo_them():
    # The station's RobotLink and a stand-in robot side on real Zenoh sessions: each
    # velocity command is answered 30 ms later by a state carrying its seq.
    ep = f"tcp/127.0.0.1:{free_port()}"
    with (
        open_session(zenoh_config(listen=[ep])) as robot,
        open_session(zenoh_config(connect=[ep])) as station,
    ):
        state_pub = robot.declare_publisher("hopper/salto/state")
        link = RobotLink(station, "salto")
        try:
            deadline = time.monotonic() + 5
            while not state_pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.01)
            for n in range(1, 11):
                cmd = link.send_velocity(0.2, 3.0)
                time.sleep(0.03)
                state_pub.put(encode(RobotState(seq=n, cmd_seq=cmd.seq)))
                time.sleep(0.02)
            deadline = time.monotonic() + 5
            while link.status().rtt_samples < 10 and time.monotonic() < deadline:
                time.sleep(0.02)
            st = link.status()
        finally:
            link.close()
    print(f"round trip p50 {st.rtt_p50_ms:.1f} ms, p99 {st.rtt_p99_ms:.1f} ms")
    assert st.rtt_samples == 10
    assert 30.0 <= st.rtt_p50_ms < 500.0
    assert st.rtt_p99_ms >= st.rtt_p50_ms
    assert st.max_gap_s is not None and st.max_gap_s >= 0.04  # states came every ~50 ms


def _status(**kw) -> LinkStatus:
    base = dict(alive=True, state_age_s=0.01, state_rate_hz=200.0, lost=0, bad_messages=0)
    return LinkStatus(**(base | kw))


def test_hud_lines_show_the_round_trip_rssi_and_a_pending_estop():
    st = _status(rtt_p50_ms=42.4, rtt_p99_ms=230.0, rtt_samples=180, max_gap_s=0.25)
    lines = link_lines(st, RobotState(estop=False), None)
    assert "State age: 10 ms (longest gap 250 ms in 10 s)" in lines
    assert "Round trip: p50 42 ms, p99 230 ms (180 commands in 10 s)" in lines
    assert "E-stop: off" in lines
    # Over an XBee, the radio's RSSI is on the same line.
    radio = LinkStats(rssi_dbm=-61.0, alive=True, connected=True)
    assert round_trip_line(_status(radio=radio)).endswith(", RSSI -61 dBm")
    assert round_trip_line(_status()).startswith("Round trip: no command echoed in 10 s")
    # Pressed, not yet confirmed: never "LATCHED", whatever the (older) state says.
    pending = link_lines(st, RobotState(estop=False), None, estop_sends=3)
    assert "E-stop: **sent, waiting for the robot...** (3x)" in pending
    assert not any(line.startswith("E-stop: off") or "LATCHED" in line for line in pending)
    # No state at all (a cut link): the pending E-stop still shows.
    assert any(
        "waiting for the robot" in line for line in link_lines(st, None, None, estop_sends=1)
    )
