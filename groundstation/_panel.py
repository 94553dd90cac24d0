"""The control panel of one browser (viser per-client GUI).

Per-client so that a watcher's controls cannot command: the lease decides which panel's
controls are enabled, and the station checks the lease again before every command.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import viser

from groundstation._gamepad import PadSettings
from robot_link import ModeRequest

if TYPE_CHECKING:
    from groundstation._drive import Driver
    from groundstation._lease import RobotLease
    from groundstation._params_panel import ParamsPanel
    from groundstation._planner import FootholdPlanner
    from groundstation._plots import TelemetryPlots
    from groundstation._timeline import HopTimeline


class PanelHost(Protocol):
    """What a panel needs of the station that owns it (the station is one; the panel does
    not import it, so the two modules depend one way)."""

    driver: Driver
    lease: RobotLease
    plots: TelemetryPlots | None
    timeline: HopTimeline | None
    footholds: FootholdPlanner | None
    params: ParamsPanel | None

    def take_control(self, client_id: int) -> None: ...

    def send_mode(self, client_id: int, request: ModeRequest) -> None: ...


MODE_BUTTONS = (
    ("Stand", ModeRequest.STAND, "Stop hopping and stand"),
    ("Hop", ModeRequest.HOP, "Hop (in place unless driven)"),
    ("Footholds", ModeRequest.FOOTHOLDS, "Follow the sent foothold queue"),
    ("Leap", ModeRequest.LEAP, "Leap to the next foothold and land balanced"),
    ("Land", ModeRequest.LAND, "Land and stop"),
)


class ClientPanel:
    """Controls, HUD and plots of one browser."""

    def __init__(self, client: viser.ClientHandle, station: PanelHost) -> None:
        self.client = client
        self.id = client.client_id
        self.station = station
        gui = client.gui
        self.role_text = gui.add_markdown("Connecting...")
        self.take_button = gui.add_button(
            "Take control", hint="Become the pilot: the current pilot is told and stops"
        )
        self.take_button.on_click(lambda _: station.take_control(self.id))
        self.estop_button = gui.add_button(
            "E-STOP", color="red", hint="Latch the E-stop: all actuators off (any browser, Esc)"
        )
        self.estop_button.on_click(lambda _: station.driver.action(self.id, "estop"))
        self.clear_button = gui.add_button("Clear E-stop", hint="Release the latched E-stop")
        self.clear_button.on_click(lambda _: station.send_mode(self.id, ModeRequest.CLEAR_ESTOP))
        self._commanding: list = [self.clear_button]
        self.read_only = False
        """The robot side is a replay: no command control is enabled, E-STOP included."""
        self._role: tuple[bool, str | None] = (False, None)
        with gui.add_folder("Mode"):
            for label, request, hint in MODE_BUTTONS:
                b = gui.add_button(label, hint=hint)
                b.on_click(lambda _, r=request: station.send_mode(self.id, r))
                self._commanding.append(b)
            self.ack_text = gui.add_markdown("Last ack: none")
        self.timeline = station.timeline.build(client) if station.timeline is not None else None
        with gui.add_folder("Drive"):
            self.drive = gui.add_checkbox(
                "Drive", False, hint="On-screen deadman: commands are sent only while on"
            )
            self.vx_slider = gui.add_slider(
                "vx (m/s)", min=-1.5, max=1.5, step=0.05, initial_value=0.0
            )
            self.vz_slider = gui.add_slider(
                "takeoff vz (m/s)",
                min=1.9,
                max=4.4,
                step=0.05,
                initial_value=3.0,
                hint="Hop height; the gamepad's triggers move it up (RT) and down (LT)",
            )
            zero = gui.add_button("vx = 0")
            zero.on_click(lambda _: setattr(self.vx_slider, "value", 0.0))
            self._commanding += [self.drive, self.vx_slider, zero]
            for h in (self.drive, self.vx_slider, self.vz_slider):
                h.on_update(lambda _: self._onscreen_changed())
            self.input_text = gui.add_markdown("Pad: no input yet")
        with gui.add_folder("Gamepad settings", expand_by_default=False):
            self.deadzone = gui.add_slider("deadzone", 0.0, 0.5, 0.01, PadSettings.deadzone)
            self.expo = gui.add_slider("expo", 0.0, 1.0, 0.05, PadSettings.expo)
            self.vx_max = gui.add_slider("max vx (m/s)", 0.0, 1.5, 0.05, PadSettings.vx_max)
            self.vy_max = gui.add_slider("max vy (m/s)", 0.0, 1.5, 0.05, PadSettings.vy_max)
            self.yaw_max = gui.add_slider(
                "max yaw rate (rad/s)", 0.0, 3.0, 0.1, PadSettings.yaw_rate_max
            )
            for h in (self.deadzone, self.expo, self.vx_max, self.vy_max, self.yaw_max):
                h.on_update(lambda _: self._settings_changed())
            gui.add_markdown(
                "LB = deadman, left stick = vx (vy), right stick = yaw, RT/LT = vz up/down, "
                "B held 0.5 s = E-stop, Start held 1 s = clear. Keys: W/S drive, "
                "space = hop in place, Esc = E-stop."
            )
        with gui.add_folder("Status"):
            self.status_text = gui.add_markdown("Link: waiting")
        self.plots = station.plots.build(gui) if station.plots is not None else None
        self.footholds = (
            station.footholds.build_panel(gui, self.id) if station.footholds is not None else None
        )
        if station.params is not None:
            station.params.build(gui, self.id, client)

    # -- callbacks ------------------------------------------------------------------------

    def _onscreen_changed(self) -> None:
        self.station.driver.set_onscreen(
            self.id,
            bool(self.drive.value) and self.station.lease.is_pilot(self.id),
            float(self.vx_slider.value),
            float(self.vz_slider.value),
        )

    def _settings_changed(self) -> None:
        try:
            settings = PadSettings(
                deadzone=float(self.deadzone.value),
                expo=float(self.expo.value),
                vx_max=float(self.vx_max.value),
                vy_max=float(self.vy_max.value),
                yaw_rate_max=float(self.yaw_max.value),
            )
        except ValueError as exc:
            self.client.add_notification("Bad gamepad setting", str(exc), color="red")
            return
        self.station.driver.set_settings(self.id, settings)

    # -- updates from the station ---------------------------------------------------------

    def set_role(self, is_pilot: bool, pilot: str | None) -> None:
        """Enable the commanding controls for the pilot only (for nobody while read only)."""
        self._role = (is_pilot, pilot)
        commanding = is_pilot and not self.read_only
        if self.read_only:
            self.role_text.content = "**Replay**: a recording plays; nothing commands the robot"
        elif is_pilot:
            self.role_text.content = "**You are the pilot** (this browser commands the robot)"
        else:
            who = pilot or "nobody"  # the robot's lease holder, here or elsewhere
            self.role_text.content = f"**View only**: the pilot is {who}. E-STOP still works."
        self.take_button.visible = not is_pilot and not self.read_only
        self.estop_button.disabled = self.read_only
        for h in self._commanding:
            h.disabled = not commanding
        if not commanding and self.drive.value:
            self.drive.value = False
        if self.footholds is not None:
            self.footholds.set_enabled(commanding)

    def set_read_only(self, on: bool) -> None:
        """A replay (on: every command control off) or a live robot again (as the lease
        says)."""
        self.read_only = on
        self.set_role(*self._role)

    def drop_drive(self) -> None:
        """Untick Drive (after an E-stop: driving resumes only by a new decision)."""
        if self.drive.value:
            self.drive.value = False
