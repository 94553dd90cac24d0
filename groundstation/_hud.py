"""Text of the heads-up display: link, robot, command, input (pure formatting)."""

from __future__ import annotations

from flightlog import RecordStatus
from groundstation._gamepad import BUTTON_DEADMAN, PRESSED
from groundstation._link import QUALITY_WINDOW_S, LinkStatus
from robot_link import Ack, LeaseChange, LeaseState, Mode, Phase, RobotState, Truth
from robot_link.lease_link import since_text


def link_lines(
    st: LinkStatus,
    state: RobotState | None,
    truth: Truth | None,
    *,
    estop_sends: int | None = None,
    estop_unconfirmed: bool = False,
) -> list[str]:
    """The link and robot lines (the same for every browser). ``estop_sends``: E-stops sent
    for one the robot has not yet said is latched (None: none pending).
    ``estop_unconfirmed``: an E-stop went out to a robot that cannot say it latched (its
    ``info.estop_confirmed`` is false: the salto1p firmware), so never LATCHED."""
    link = "**ALIVE**" if st.alive else "**LOST**"
    age = "never" if st.state_age_s is None else f"{st.state_age_s * 1000:.0f} ms"
    if st.max_gap_s is not None:
        age += f" (longest gap {st.max_gap_s * 1000:.0f} ms in {QUALITY_WINDOW_S:.0f} s)"
    lines = [
        f"Link: {link}",
        f"State age: {age}",
        f"State rate: {st.state_rate_hz:.0f} Hz",
        f"Lost: {st.lost}, bad: {st.bad_messages}",
        round_trip_line(st),
    ]
    if not st.telemetry:
        lines.append("Telemetry: **none** (this robot's firmware streams none: commands only)")
    r = st.radio
    if r is not None:
        rssi = f", RSSI {r.rssi_dbm:.0f} dBm" if r.rssi_dbm else ""
        port = ""
        if not r.connected:
            port = (
                f" (**{r.serial_error}**, retrying)" if r.serial_error else " (**port unplugged**)"
            )
        lines.append(
            f"Radio: {'**UP**' if r.alive else '**NO TELEMETRY**'}{port}, "
            f"{r.frames_per_s:.0f} frames/s, {r.bytes_per_s / 1000:.1f} kB/s in, "
            f"{r.tx_bytes_per_s / 1000:.1f} kB/s out{rssi}"
        )
        lines.append(
            f"Radio errors: {r.checksum_errors} checksum, {r.lost_frames} lost; "
            f"round trip {r.rtt_ms:.0f} ms; port reopened {r.reopens}x"
        )
        if r.ignored_frames:  # frames carrying no robot data, by XBee API type
            parts = [f"0x{t.api_id:02X} x{t.count}" for t in r.ignored_types]
            rest = r.ignored_frames - sum(t.count for t in r.ignored_types)
            if rest > 0:
                parts.append(f"other types x{rest}")
            lines.append(f"Ignored frames: {', '.join(parts)}")
    if estop_sends is not None:  # LATCHED only once the robot says so (groundstation._estop)
        lines.append(f"E-stop: **sent, waiting for the robot...** ({estop_sends}x)")
    elif estop_unconfirmed:
        lines.append("E-stop: **sent** (salto1p firmware cannot confirm; re-sent at 5 Hz)")
    if state is not None:
        lines += [
            f"Mode: {state.mode.name.lower()}, phase: {state.phase.name.lower()}",
            *([] if estop_sends is not None else [estop_line(state)]),
            f"Hops: {state.hops}, x: {state.x:.2f} m, vx: {state.vx:.2f} m/s",
            f"Command: vx {state.cmd_vx:.2f}, vz {state.cmd_vz:.2f} m/s"
            + (" (**clamped**)" if state.clamped else ""),
        ]
    if truth is not None and truth.fallen:
        lines.append("Robot: **FALLEN** (press Hop to pick it up)")
    return lines


def estop_line(state: RobotState) -> str:
    return f"E-stop: {'**LATCHED**' if state.estop else 'off'}"


def round_trip_line(st: LinkStatus) -> str:
    """The command round trip (a velocity command sent -> the robot's state echoing it):
    p50 and p99 over the last ``QUALITY_WINDOW_S``, and the radio's RSSI where it reports
    one (``hopper xbee``)."""
    rssi = ""
    if st.radio is not None and st.radio.rssi_dbm:
        rssi = f", RSSI {st.radio.rssi_dbm:.0f} dBm"
    if st.rtt_p50_ms is None:
        return (
            f"Round trip: no command echoed in {QUALITY_WINDOW_S:.0f} s (timed while this "
            f"station pilots){rssi}"
        )
    return (
        f"Round trip: p50 {st.rtt_p50_ms:.0f} ms, p99 {st.rtt_p99_ms:.0f} ms "
        f"({st.rtt_samples} commands in {QUALITY_WINDOW_S:.0f} s){rssi}"
    )


def recording_line(st: RecordStatus | None) -> str:
    """The flight log: ``Recording logs/salto-....mcap (1.2 MB)``, or its problem in bold."""
    if st is None:
        return "Recording: off"
    size = st.size
    if st.failed:
        return f"Recording: **{st.problem or st.last_error}** ({st.file}, {size} kept)"
    if not st.writing:
        return f"Recorded {st.file} ({size})"
    line = f"Recording {st.file} ({size})"
    if st.dropped:
        line += f", **{st.dropped} messages dropped**"
    if st.lost:  # lost on the way (radio, Zenoh): said, not alarmed
        line += f", {st.lost} never arrived"
    if st.bad:
        line += f", {st.bad} undecodable"
    return line


def ack_line(ack: Ack | None, request: str | None) -> str:
    """The robot's answer to the last mode request."""
    if ack is None:
        return "Last ack: none"
    verdict = "accepted" if ack.accepted else "REFUSED"
    asked = f" to {request}" if request else ""
    reason = f". {ack.reason}" if ack.reason else ""
    return f"Last ack: {verdict}{asked}, mode {ack.mode.name.lower()}{reason}"


def lease_lines(state: LeaseState | None) -> list[str]:
    """The robot's pilot lease, the same for every browser of every station: who pilots since
    when, and the commands the robot dropped for not carrying the lease."""
    if state is None:
        return ["Pilot: unknown (no lease state from the robot)"]
    if state.holder:
        lines = [f"Pilot: {state.holder_name} since {since_text(state.since_unix)}"]
    else:
        why = {
            LeaseChange.LAPSED: f" ({state.previous_name}'s lease lapsed)",
            LeaseChange.RELEASED: f" ({state.previous_name} released it)",
        }.get(state.change, "")
        lines = [f"Pilot: nobody{why}"]
    if state.rejected:
        lines.append(
            f"Rejected commands: **{state.rejected}** (not the pilot; last from "
            f"{state.last_rejected})"
        )
    return lines


_NOT_DRIVEN = {
    Mode.IDLE: "robot idle: press Hop to start",
    Mode.STAND: "robot stands: press Hop to hop again",
    Mode.FOOTHOLDS: "robot follows the sent foothold queue",
    Mode.LEAP: "robot leaps to the first foothold, then stands",
    Mode.LAND: "robot lands balanced, then stands",
}
"""What the robot does, by mode, when the sticks do not drive it (velocity is used in HOP only)."""


def commanding_line(
    active, state: RobotState | None, *, fallen: bool = False, holds_station: bool = True
) -> str:
    """What the pilot's input does to the robot now, true in every mode: ``active`` is the
    driver's command in force (None: none), ``state`` the robot's latest, ``fallen`` from
    Truth, ``holds_station``: the robot side keeps its spot when not driven (the simulator)
    rather than hopping in place at vx 0 (``hopper xbee`` today)."""
    if state is None:
        why = "no state from the robot"
    elif state.estop or state.mode is Mode.ESTOP:
        why = "E-stop latched: Clear E-stop, then Hop"
    elif fallen or state.phase is Phase.FALLEN:
        why = "robot fallen: press Hop to pick it up"
    elif state.mode is not Mode.HOP:
        why = _NOT_DRIVEN.get(state.mode, f"robot in mode {state.mode.name.lower()}")
    elif active is not None:
        return f"Commanding ({active.source}): vx {active.vx:.2f}, vz {active.vz:.2f} m/s"
    else:
        why = "robot holds its spot" if holds_station else "robot hops in place"
    if active is not None:  # sent, but the robot does not use it in this state
        return f"Commanding: nothing ({why}; {active.source} input ignored)"
    return f"Commanding: nothing ({why})"


def input_line(
    client_input,
    is_pilot: bool,
    pilot: str | None,
    active,
    *,
    dropped_messages: int = 0,
    state: RobotState | None = None,
    fallen: bool = False,
    holds_station: bool = True,
) -> str:
    """This browser's gamepad / keyboard state and whether it commands; ``pilot``: who does
    (None: nobody); ``dropped_messages``: its malformed viser messages the station dropped;
    ``state``, ``fallen`` and ``holds_station`` as for :func:`commanding_line`."""
    frame = client_input.pad.last
    if frame is None:
        pad = "no input yet"
    elif frame.pad_id is None:
        pad = "no gamepad (keyboard: W/S, space = hop in place)"
    else:
        held = frame.button(BUTTON_DEADMAN) > PRESSED
        pad = f"{frame.pad_id[:40]}, deadman {'**HELD**' if held else 'released'}"
    lines = [f"Pad: {pad}"]
    if client_input.bad_frames:
        lines.append(f"Bad input frames: {client_input.bad_frames} ({client_input.last_error})")
    if dropped_messages:
        lines.append(f"Dropped browser messages: {dropped_messages} (malformed)")
    if is_pilot:
        lines.append(commanding_line(active, state, fallen=fallen, holds_station=holds_station))
    else:
        lines.append(f"View only: the pilot is {pilot or 'nobody'}")
    return "  \n".join(lines)
