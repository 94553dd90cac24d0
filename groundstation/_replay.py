"""The station in front of a replay (``hopper replay``): a banner, no commands, and the
replay's own controls (play/pause, speed, a time scrubber).

The robot's ``info`` says ``"kind": "replay"``. Then every panel shows a REPLAY banner at
the top, its command controls are disabled (``ClientPanel.set_read_only``) and the link
refuses to send (``RobotLink.read_only``): a recording cannot be commanded. The replay
controls call the replayer's queryable (``flightlog.replay.control_key``) from a thread of
their own, newest request first (a dragged scrubber asks for many seeks: only the last one
still waiting is sent), and follow its status (``flightlog.replay.status_key``). Any browser
may use them: they move the recording, not the robot.
"""

from __future__ import annotations

import html
import json
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

import zenoh

from flightlog.replay import control_key, status_key
from groundstation._link import RobotLink

if TYPE_CHECKING:
    import viser

    from groundstation._panel import ClientPanel

SPEEDS = ("0.25", "0.5", "1", "2", "4", "8")
"""Speed factors the dropdown offers (the replay's own one is added if it is not here)."""
USER_HOLD_S = 1.0
"""After a browser moves its scrubber, the replay's status does not move it back for this
long (the seek is on its way)."""
STATUS_STALE_S = 2.0
"""No replay status for this long: the panel says so."""
CONTROL_TIMEOUT_S = 2.0
"""How long a control query waits for the replayer's answer, s."""
BANNER_ORDER = -1000.0
"""viser ``order`` of the banner and the replay folder: above the rest of the panel."""


def _seconds(t: float) -> str:
    minutes, seconds = divmod(max(0.0, t), 60.0)
    return f"{int(minutes)}:{seconds:04.1f}"


class ReplayPanel:
    """The banner and replay controls of one browser."""

    def __init__(self, panel: ClientPanel, owner: ReplayControls, info: dict) -> None:
        self.panel = panel
        gui = panel.client.gui
        replay = info.get("replay") if isinstance(info.get("replay"), dict) else {}
        name = str(replay.get("file", "a flight log")).rsplit("/", 1)[-1]
        self.duration = float(replay.get("duration_s") or 0.0)
        self.banner = gui.add_html(
            '<div id="hopper-replay-banner" style="background:#c05621;color:#fff;'
            "font-weight:700;letter-spacing:0.08em;text-align:center;padding:0.5em;"
            'border-radius:4px">REPLAY<div style="font-weight:400;letter-spacing:0;'
            f'font-size:0.85em">{html.escape(name)}: a recording; nothing here commands '
            "the robot</div></div>",
            order=BANNER_ORDER,
        )
        self.folder = gui.add_folder("Replay", order=BANNER_ORDER + 1)
        with self.folder:
            self.play = gui.add_button("Pause", hint="Play or pause the recording")
            self.speed = gui.add_dropdown(
                "Replay speed", SPEEDS, initial_value="1", hint="Playback speed factor"
            )
            self.time = gui.add_slider(
                "Replay time (s)",
                min=0.0,
                max=max(0.1, round(self.duration + 0.05, 1)),
                step=0.1,
                initial_value=0.0,
                hint="Move to jump in the recording (the robot is shown where it was then)",
            )
            self.text = gui.add_markdown("Replay: waiting for its status")
        self._user_until = 0.0
        self.play.on_click(lambda _: owner.request({"cmd": owner.play_or_pause()}))
        self.speed.on_update(lambda e: self._speed_changed(owner, e))
        self.time.on_update(lambda e: self._time_changed(owner, e))

    def _speed_changed(self, owner: ReplayControls, event: viser.GuiEvent) -> None:
        if event.client is None:  # set by the station from the replay's status
            return
        owner.request({"cmd": "speed", "speed": float(self.speed.value)})

    def _time_changed(self, owner: ReplayControls, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        self._user_until = time.monotonic() + USER_HOLD_S
        owner.request({"cmd": "seek", "t": float(self.time.value)})

    def show(self, status: dict | None, stale: bool) -> None:
        """Follow the replay's status (the scrubber unless this browser just moved it)."""
        if status is None or stale:
            self.text.content = "Replay: **no status** from the replayer"
            return
        t, playing = float(status.get("t", 0.0)), bool(status.get("playing"))
        speed = status.get("speed", 1.0)
        label = f"{speed:g}" if isinstance(speed, int | float) else "1"
        if label not in self.speed.options:
            self.speed.options = sorted({*self.speed.options, label}, key=float)
        if self.speed.value != label:
            self.speed.value = label
        self.play.label = "Pause" if playing else "Play"
        if time.monotonic() >= self._user_until:
            self.time.value = round(min(max(t, 0.0), self.time.max), 1)
        duration = float(status.get("duration", self.duration))
        state = f"playing at {label}x" if playing else "**paused**"
        loop = ", looping" if status.get("loop") else ""
        self.text.content = f"Replay: {_seconds(t)} of {_seconds(duration)}, {state}{loop}"

    def remove(self) -> None:
        for h in (self.banner, self.folder):
            h.remove()


class ReplayControls:
    """Whether the robot side is a replay, and the replay panels of every browser."""

    def __init__(self, session: zenoh.Session, link: RobotLink) -> None:
        self._session = session
        self._link = link
        robot = link.topics.robot
        self._control = control_key(robot)
        self.status: dict | None = None
        """The replayer's latest status (``t``, ``duration``, ``playing``, ``speed``...)."""
        self._status_arrival = 0.0
        self._panels: dict[int, ReplayPanel] = {}
        self._lock = threading.Condition()
        self._pending: list[dict[str, Any]] = []
        self._closed = False
        self.errors = 0
        """Control queries that failed (no answer, or the replayer refused)."""
        self._sub = session.declare_subscriber(status_key(robot), self._on_status)
        self._worker = threading.Thread(target=self._send_loop, name="replay-control", daemon=True)
        self._worker.start()

    @property
    def active(self) -> bool:
        """The robot side is a replay (its info says so)."""
        return self._link.read_only

    # -- status in --------------------------------------------------------------------------

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            status = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        if isinstance(status, dict):
            self.status, self._status_arrival = status, time.monotonic()

    # -- control out ------------------------------------------------------------------------

    def play_or_pause(self) -> str:
        """The command the play/pause button means now."""
        status = self.status
        return "pause" if status is not None and status.get("playing") else "play"

    def request(self, command: dict[str, Any]) -> None:
        """Send COMMAND to the replayer (from the worker thread); a seek replaces a seek
        still waiting."""
        with self._lock:
            if command.get("cmd") == "seek":
                self._pending = [c for c in self._pending if c.get("cmd") != "seek"]
            self._pending.append(command)
            self._lock.notify()

    def _send_loop(self) -> None:
        while True:
            with self._lock:
                while not self._pending and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                command = self._pending.pop(0)
            self._query(command)

    def _query(self, command: dict[str, Any]) -> None:
        try:
            replies = self._session.get(
                self._control, payload=json.dumps(command).encode(), timeout=CONTROL_TIMEOUT_S
            )
            for reply in replies:
                if reply.ok is not None:
                    status = json.loads(reply.ok.payload.to_bytes())
                    if isinstance(status, dict):
                        self.status, self._status_arrival = status, time.monotonic()
                    return
                self._failed(command, reply.err.payload.to_bytes().decode(errors="replace"))
                return
        except (zenoh.ZError, ValueError) as exc:
            self._failed(command, str(exc))
            return
        self._failed(command, "no answer")

    def _failed(self, command: dict[str, Any], why: str) -> None:
        self.errors += 1
        print(f"ground station: replay {command.get('cmd')} failed: {why}", file=sys.stderr)

    # -- the station loop -------------------------------------------------------------------

    def hud_line(self) -> str | None:
        """The input line of every HUD while replaying (None: not a replay)."""
        if not self.active:
            return None
        return "Replay: this page commands nothing (pad, keys and buttons are off)"

    def pilot_line(self) -> str | None:
        """The HUD's pilot line while replaying (None: not a replay): nobody pilots a replay;
        who did at the replayed time, from the log (the replayer's status)."""
        if not self.active:
            return None
        status = self.status or {}
        recorded = status.get("pilot")
        if not isinstance(recorded, str):
            return "Pilot: none (a replay has no pilot; this log has no lease record)"
        return f"Pilot: none (a replay); in the recording: {recorded or 'nobody'}"

    def update(self, panels: list[ClientPanel]) -> None:
        """Show or drop the replay panels, disable or re-enable the command controls, and
        follow the status. Called by the station loop a few times a second."""
        info = self._link.info
        active = self._link.read_only and isinstance(info, dict)
        ids = {p.id for p in panels}
        for cid in [c for c in self._panels if c not in ids]:  # browsers gone
            del self._panels[cid]
        stale = time.monotonic() - self._status_arrival > STATUS_STALE_S
        for panel in panels:
            if panel.read_only != active:  # checked every time: a failed update heals
                panel.set_read_only(active)
            shown = self._panels.get(panel.id)
            if active and shown is None:
                shown = self._panels[panel.id] = ReplayPanel(panel, self, info)
            elif not active and shown is not None:
                del self._panels[panel.id]
                shown.remove()
                continue
            if shown is not None:
                shown.show(self.status, stale)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify()
        self._sub.undeclare()
