"""The ground station: a viser page bound to loopback, fed by one robot's Zenoh topics.

Wiring only: the scene (``_scene``), one control panel per browser (``_panel``), the pilot
lease (``_lease``), gamepad/keyboard input (``_bridge`` -> ``_drive``), the HUD text
(``_hud``), the state banner (``_banner``), each browser's camera (``_camera``), live plots
(``_plots``), the hop timeline (``_timeline``) and the foothold planner (``_footholds``).
"""

from __future__ import annotations

import contextlib
import io
import json
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable

import viser
import zenoh

from flightlog import RecordStatus
from groundstation import _hud
from groundstation._assets import run_page_script, run_page_script_first, run_script
from groundstation._banner import Banner, banner_items
from groundstation._bridge import InputBridge, MessageGuard
from groundstation._camera import CameraMan
from groundstation._drive import Driver
from groundstation._lease import RobotLease
from groundstation._link import RobotLink
from groundstation._memtrace import StationMemTrace
from groundstation._overlays import Overlays
from groundstation._panel import ClientPanel
from groundstation._params_panel import ParamsPanel
from groundstation._planner import FootholdPlanner
from groundstation._replay import ReplayControls
from groundstation._scene import RobotPose, RobotScene
from groundstation._timeline import HopTimeline
from groundstation._trace import StationTrace
from groundstation._viser_origin import install_origin_check
from groundstation._viser_race import install_event_shim
from robot_link import Mode, ModeCommand, ModeRequest, Phase

DRIVE_TICK_HZ = 25.0
"""Station-side staleness checks and command resends per second."""
SCENE_RATE_HZ = 30.0
STATUS_RATE_HZ = 5.0
PLOT_RATE_HZ = 10.0


class GroundStation:
    """One page for one robot. ``run()`` blocks until ``close()`` (or Ctrl-C)."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        robot: str = "salto",
        host: str = "127.0.0.1",
        port: int = 8080,
        plots: bool = True,
        recording: Callable[[], RecordStatus] | None = None,
    ) -> None:
        self.recording = recording
        """The flight recorder's status, shown in the HUD (None: not recording); settable."""
        self.link = RobotLink(session, robot)
        self.replay = ReplayControls(session, self.link)  # a replayed robot: banner, no commands
        # viser prints a boxed banner of its own addresses even when not verbose; the
        # station prints its one "Ground station: URL" line (which may be the TLS relay's).
        install_event_shim()  # viser 1.1's push() sets an asyncio.Event off its loop
        install_origin_check()  # viser 1.1 checks no Origin: the page's own only
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(
                host=host, port=port, label=f"Hopper: {robot}", verbose=False
            )
        self.guard = MessageGuard(self.server)  # a bad browser message must not drop it
        self.server.gui.configure_theme(control_width="large")
        self.scene = RobotScene(self.server)
        self.overlays = Overlays(self.server, self.link)
        self.camera = CameraMan(self.server)  # follows the robot in each browser
        self.banner = Banner()
        self._next_camera = 0.0
        self._stop = threading.Event()
        self._terrain_drawn = False
        # The robot side keeps the pilot lease; this station asks for it for its browsers.
        self.lease = RobotLease(
            session, robot, name=f"station@{socket.gethostname()}:{self.server.get_port()}"
        )
        self._taking: set[int] = set()
        """Browsers that asked to take control (told "You have control" when it comes)."""
        self._roles: dict[int, tuple[bool, str | None]] = {}
        """What each panel was last told: pilot or not, and who pilots."""
        self._loss_notices: dict[int, viser.NotificationHandle] = {}
        """Each browser's "Control taken" / "Lease lost" notice: it stays until closed or
        until that browser pilots again, so a look away from the page cannot miss it."""
        self.driver = Driver(
            self.link, self.lease, send_mode=self.send_mode, on_action=self._after_action
        )
        self.bridge = InputBridge(self.server, self.driver.on_frame)
        self.plots = None
        self.timeline = HopTimeline(self.link, self.server)
        self.footholds = FootholdPlanner(
            self.server,
            self.link,
            self.lease,
            send_mode=self.send_mode,
            notify=self._notify,
            terrain_time=lambda: self.scene.terrain_t,
        )
        self.params = ParamsPanel(
            self.link, credentials=self.lease.credentials, is_pilot=self.lease.is_pilot
        )
        if plots:
            from groundstation._plots import TelemetryPlots

            self.plots = TelemetryPlots(self.link)
            run_page_script(self.server, "plots_view.js")
        self._panels: dict[int, ClientPanel] = {}
        self._panels_lock = threading.Lock()
        self._mode_requests: dict[int, str] = {}
        self._mode_senders: dict[int, int] = {}
        """seq of a mode request -> the browser that sent it (told if the robot refuses)."""
        self._acks_seen = -1
        self.lease.on_change(self._lease_changed)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.trace = StationTrace.from_env(self.server)
        self.memtrace = StationMemTrace.from_env(self.server)
        if self.trace is not None:
            self.driver.trace = self.trace.frame
        run_page_script(self.server, "render.js")
        run_page_script(self.server, "banner.js")
        run_script(self.server, f"document.title = {json.dumps(f'Hopper: {robot}')};")

    @property
    def url(self) -> str:
        # viser moves to the next port if the asked one is busy: report the real one.
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    # -- browsers -------------------------------------------------------------------------

    def panels(self) -> list[ClientPanel]:
        with self._panels_lock:
            return list(self._panels.values())

    def _on_connect(self, client: viser.ClientHandle) -> None:
        # The input paths (Esc = E-stop, the pad's B = E-stop) are live before the first
        # control is drawn, not whenever the server's backlog reaches this page.
        run_page_script_first(client, "safety.js")
        run_page_script_first(client, "gamepad.js")
        panel = ClientPanel(client, self)
        self.camera.add(client)
        with self._panels_lock:
            self._panels[client.client_id] = panel
        self._set_role(panel, False, self.lease.pilot_text())
        # the first browser pilots if nobody does, here or elsewhere: the robot decides, and
        # the answer comes through RobotLease.poll
        self.lease.acquire_if_free(client.client_id)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            self._panels.pop(client.client_id, None)
        # The drive loop runs here, not in the browser: a pilot gone stops commanding now.
        self.driver.forget(client.client_id)
        self.footholds.forget(client.client_id)
        self.params.forget(client.client_id)
        self.camera.forget(client.client_id)
        self.banner.forget(client.client_id)
        self.timeline.forget(client.client_id)
        self.lease.forget(client.client_id)  # releases its lease, if it holds it
        self._taking.discard(client.client_id)
        self._roles.pop(client.client_id, None)
        self._loss_notices.pop(client.client_id, None)

    def _set_role(self, panel: ClientPanel, is_pilot: bool, pilot: str | None) -> None:
        self._roles[panel.id] = (is_pilot, pilot)
        panel.set_role(is_pilot, pilot)

    def take_control(self, client_id: int) -> None:
        """The explicit takeover of the pilot lease by browser ``client_id``, from whoever
        holds it (a browser here or at another station, ``hopper pub``...)."""
        self._taking.add(client_id)
        self.lease.take(client_id)

    def _lease_changed(self, old: int | None, new: int | None) -> None:
        """The browser of this station holding the lease changed (RobotLease.poll)."""
        with self._panels_lock:
            panels = dict(self._panels)
        pilot = self.lease.browser_name(new) if new is not None else self.lease.pilot_text()
        for cid, panel in panels.items():
            self._set_role(panel, cid == new, pilot)
        if old is not None and old in panels:
            why = self.lease.lost_reason(old) or "lease lost"
            if why.startswith("control taken by"):  # by anyone, anywhere
                title, body = why[0].upper() + why[1:], "This page is now view only."
            else:
                title, body = (
                    "Lease lost",
                    f"{why[0].upper() + why[1:]}: this page is now view only.",
                )
            self._drop_loss_notice(old)
            self._loss_notices[old] = panels[old].client.add_notification(
                title, body, color="orange"
            )
        if new is None:
            return
        self._drop_loss_notice(new)  # pilots again: the old loss is no longer true
        if new in panels and new in self._taking:
            self._taking.discard(new)
            panels[new].client.add_notification(
                "You have control",
                "This browser now commands the robot; a deadman already held must be pressed"
                " again before it drives.",
                color="green",
                auto_close_seconds=5.0,
            )

    # -- commands -------------------------------------------------------------------------

    def send_mode(self, client_id: int, request: ModeRequest) -> ModeCommand | None:
        """A mode request from a browser's panel; only the pilot's go out (E-stop: anyone)."""
        if request is not ModeRequest.ESTOP and not self.lease.is_pilot(client_id):
            return None
        if request is ModeRequest.LEAP and (why := self.footholds.leap_refusal()):
            self._notify(client_id, "Leap not sent: unreachable", why)
            return None
        cmd = self.link.send_mode(request, **self.lease.credentials(client_id))
        self._mode_requests[cmd.seq] = request.name.lower()
        self._mode_senders[cmd.seq] = client_id
        if len(self._mode_requests) > 64:
            self._mode_requests.pop(next(iter(self._mode_requests)))
            self._mode_senders.pop(next(iter(self._mode_senders)))
        return cmd

    def _drop_loss_notice(self, client_id: int) -> None:
        notice = self._loss_notices.pop(client_id, None)
        if notice is not None:  # also one the user closed already (viser then sends a removal)
            notice.remove()

    def _notify(self, client_id: int, title: str, body: str) -> None:
        with self._panels_lock:
            panel = self._panels.get(client_id)
        if panel is not None:
            panel.client.add_notification(title, body, color="orange", auto_close_seconds=6.0)

    def _after_action(self, client_id: int, action: str) -> None:
        if action == "estop":
            for panel in self.panels():
                panel.drop_drive()

    # -- loops ----------------------------------------------------------------------------

    def run(self) -> None:
        """Update scene, status, plots and driving until ``close()``."""
        now = time.monotonic()
        next_drive = next_scene = next_status = next_plot = now
        failures_shown: set[type] = set()
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now >= next_drive:
                    next_drive = now + 1.0 / DRIVE_TICK_HZ
                    self.lease.poll()  # grants and losses of the robot's lease, then drive
                    self.driver.tick()
                if now >= next_scene:
                    next_scene = now + 1.0 / SCENE_RATE_HZ
                    self._update_scene()
                if now >= next_status:
                    next_status = now + 1.0 / STATUS_RATE_HZ
                    self._update_status()
                if now >= next_plot:
                    next_plot = now + 1.0 / PLOT_RATE_HZ
                    if self.plots is not None:
                        self.plots.update(
                            [
                                p.plots
                                for p in self.panels()
                                if p.plots and self.driver.client(p.id).plots_visible
                            ]
                        )
            except Exception as exc:  # one bad update must not stop driving and the HUD
                print(f"ground station: update failed: {exc!r}", file=sys.stderr, flush=True)
                if type(exc) not in failures_shown:  # where, once per kind of failure
                    failures_shown.add(type(exc))
                    traceback.print_exc(file=sys.stderr)
            wake = min(next_drive, next_scene, next_status, next_plot)
            self._stop.wait(max(0.0, wake - time.monotonic()))

    def _update_scene(self) -> None:
        if not self._terrain_drawn and self.link.alive:
            info = self.link.fetch_info(timeout_s=0.5)
            if info is not None:
                self.scene.set_terrain(info.get("terrain", []))
                self.camera.set_terrain(info.get("terrain", []))
                if self.footholds is not None:
                    self.footholds.set_info(info)
                self._terrain_drawn = True
        if self.link.info is None:
            self._terrain_drawn = False
        src = self.link.fresh_truth() or self.link.state
        if src is None:
            return
        now = time.monotonic()
        with self.server.atomic():  # the robot and a board it stands on in the same frame
            self.scene.update(RobotPose(src.x, src.z, src.pitch, src.leg_length, src.tail_angle))
            self.scene.update_terrain(src.t)
            self.overlays.update(now)
        self.timeline.update()  # a new hop, or a browser's click on one
        self.camera.robot_x = src.x
        if now >= self._next_camera:
            self._next_camera = now + 1.0 / self.camera.params.rate_hz
            self.camera.update(now, (src.x, src.z), self._next_footholds(src.x), terrain_t=src.t)

    def _next_footholds(self, x: float) -> list[tuple[float, float]]:
        """The queued footholds from the one nearest the robot's ``x`` on (the camera keeps
        them in view; those behind it are left out)."""
        queue = [(f.x, f.z) for f in self.footholds.queue] if self.footholds else []
        if not queue:
            return []
        nearest = min(range(len(queue)), key=lambda i: abs(queue[i][0] - x))
        return queue[nearest:]

    def _tell_refusal(self) -> None:
        """A notification to the browser whose mode request the robot refused."""
        ack = self.link.last_ack
        if ack is None or ack.seq == self._acks_seen:
            return
        self._acks_seen = ack.seq
        client_id = self._mode_senders.get(ack.command_seq)
        if ack.accepted or client_id is None:
            return
        if ack.client and ack.client != self.lease.credentials(client_id)["sender"]:
            return  # another client's request with the same seq
        asked = self._mode_requests.get(ack.command_seq, "mode change")
        self._notify(client_id, f"Refused: {asked}", ack.reason or "the robot refused it")

    def _update_status(self) -> None:
        if self.footholds is not None:
            self.footholds.refresh()  # the first foothold becomes a leap once the robot stands
        state = self.link.state
        truth = self.link.fresh_truth()
        last = self.link.last_ack
        unconfirmable = (self.link.info or {}).get("estop_confirmed") is False
        lines = _hud.link_lines(
            self.link.status(),
            state,
            truth,
            estop_sends=self.driver.estop.pending_sends,
            estop_unconfirmed=unconfirmable
            and last is not None
            and last.accepted
            and last.mode is Mode.ESTOP,
        )
        replay_pilot = self.replay.pilot_line()  # a replay: the recorded pilot, not "unknown"
        lines += [replay_pilot] if replay_pilot else _hud.lease_lines(self.lease.state)
        lines.append(_hud.recording_line(self.recording() if self.recording else None))
        status = "  \n".join(lines)
        ack = self.link.last_ack
        ack_text = _hud.ack_line(ack, self._mode_requests.get(ack.command_seq) if ack else None)
        pilot = self.lease.holder
        pilot_text = self.lease.pilot_text()  # the robot's holder, wherever it is
        replay_line = self.replay.hud_line()
        self._tell_refusal()
        st = self.link.status()
        fallen = bool(truth is not None and truth.fallen) or (
            state is not None and state.phase is Phase.FALLEN
        )
        info = self.link.info or {}
        holds_station = info.get("kind") == "simulator"  # idle = station-keeping there only
        latched = state is not None and (state.estop or state.mode is Mode.ESTOP)
        for panel in self.panels():
            if panel.id != pilot and self._roles.get(panel.id) != (False, pilot_text):
                self._set_role(panel, False, pilot_text)  # the lease moved between others
            panel.status_text.content = status
            panel.ack_text.content = ack_text
            panel.input_text.content = replay_line or _hud.input_line(
                self.driver.client(panel.id),
                panel.id == pilot,
                pilot_text,
                self.driver.active,
                dropped_messages=self.guard.dropped(panel.id),
                state=state,
                fallen=fallen,
                holds_station=holds_station,
            )
            label = "E-STOP LATCHED" if latched else "E-STOP"
            if panel.estop_button.label != label:
                panel.estop_button.label = label
            self.banner.show(
                panel.client,
                banner_items(
                    alive=st.alive,
                    state=state,
                    fallen=fallen,
                    is_pilot=panel.id == pilot,
                    pilot=pilot_text,
                    replay=self.replay.active,
                ),
            )
        self.replay.update(self.panels())
        self.params.update()

    def close(self) -> None:
        self._stop.set()
        self.replay.close()
        self.lease.close()  # releases the lease of a browser still here
        self.link.close()
        self.server.stop()
        if self.trace is not None:
            self.trace.close()
        if self.memtrace is not None:
            self.memtrace.close()
