"""The ground station: a viser page bound to loopback, fed by one robot's Zenoh topics.

First version (foundation issue): terrain, the robot moving live, vx and takeoff-vz controls
behind a "Drive" switch (the on-screen deadman), E-stop and its clear, and the link status.
"""

from __future__ import annotations

import threading
import time

import viser
import zenoh

from groundstation._assets import run_page_script
from groundstation._link import RobotLink
from groundstation._scene import RobotPose, RobotScene
from robot_link import ModeRequest

DRIVE_RATE_HZ = 20.0
"""Velocity commands per second while driving: well inside the robot's 0.3 s hold timeout."""
SCENE_RATE_HZ = 30.0
STATUS_RATE_HZ = 5.0


class GroundStation:
    """One page for one robot. ``run()`` blocks until ``close()`` (or Ctrl-C)."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        robot: str = "salto",
        host: str = "127.0.0.1",
        port: int = 8080,
    ) -> None:
        self.link = RobotLink(session, robot)
        self.server = viser.ViserServer(
            host=host, port=port, label=f"Hopper: {robot}", verbose=False
        )
        self.server.gui.configure_theme(control_width="large")
        self.scene = RobotScene(self.server)
        # Side view of the sagittal plane: the 0.3 m robot and about 3 m of travel each way.
        self.server.initial_camera.position = (0.5, -3.5, 1.0)
        self.server.initial_camera.look_at = (0.5, 0.0, 0.35)
        self._stop = threading.Event()
        self._terrain_drawn = False
        self._build_gui()
        run_page_script(self.server, "safety.js")
        self.server.on_client_disconnect(lambda _: self._release_if_nobody_watches())

    @property
    def url(self) -> str:
        # viser moves to the next port if the asked one is busy: report the real one.
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    # -- GUI ----------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        self.estop_button = gui.add_button(
            "E-STOP", color="red", icon=None, hint="Latch the E-stop: all actuators off"
        )
        self.estop_button.on_click(lambda _: self._estop())
        self.clear_button = gui.add_button("Clear E-stop", hint="Release the latched E-stop")
        self.clear_button.on_click(lambda _: self.link.send_mode(ModeRequest.CLEAR_ESTOP))
        with gui.add_folder("Mode"):
            hop = gui.add_button("Hop", hint="Hop (in place unless driven)")
            hop.on_click(lambda _: self.link.send_mode(ModeRequest.HOP))
            stand = gui.add_button("Stop hopping", hint="Request stand: the robot stops hopping")
            stand.on_click(lambda _: self.link.send_mode(ModeRequest.STAND))
            self.ack_text = gui.add_markdown("Last ack: none")
        with gui.add_folder("Drive"):
            self.drive = gui.add_checkbox(
                "Drive", False, hint="Deadman: commands are sent only while this is on"
            )
            self.vx_slider = gui.add_slider(
                "vx (m/s)", min=-1.5, max=1.5, step=0.05, initial_value=0.0
            )
            self.vz_slider = gui.add_slider(
                "takeoff vz (m/s)", min=1.9, max=4.4, step=0.05, initial_value=3.0
            )
            zero = gui.add_button("vx = 0")
            zero.on_click(lambda _: setattr(self.vx_slider, "value", 0.0))
            self.drive.on_update(lambda _: self._drive_changed())
        with gui.add_folder("Status"):
            self.status_text = gui.add_markdown("Link: waiting")

    def _release_if_nobody_watches(self) -> None:
        # The drive loop runs here, not in the browser: with no page open, stop driving.
        if not self.server.get_clients() and self.drive.value:
            self.drive.value = False
            self._drive_changed()

    def _estop(self) -> None:
        self.drive.value = False
        self.link.send_mode(ModeRequest.ESTOP)

    def _drive_changed(self) -> None:
        if not self.drive.value:
            # Releasing the deadman commands zero at once, not after the robot's timeout.
            self.link.send_velocity(0.0, float(self.vz_slider.value))

    # -- loops --------------------------------------------------------------------------------

    def run(self) -> None:
        """Update scene, status and driving until ``close()``."""
        next_drive = next_scene = next_status = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_drive:
                next_drive = now + 1.0 / DRIVE_RATE_HZ
                if self.drive.value:
                    self.link.send_velocity(
                        float(self.vx_slider.value), float(self.vz_slider.value)
                    )
            if now >= next_scene:
                next_scene = now + 1.0 / SCENE_RATE_HZ
                self._update_scene()
            if now >= next_status:
                next_status = now + 1.0 / STATUS_RATE_HZ
                self._update_status()
            self._stop.wait(max(0.0, min(next_drive, next_scene, next_status) - time.monotonic()))

    def _update_scene(self) -> None:
        if not self._terrain_drawn and self.link.alive:
            info = self.link.fetch_info(timeout_s=0.5)
            if info is not None:
                self.scene.set_terrain(info.get("terrain", []))
                self._terrain_drawn = True
        if self.link.info is None:
            self._terrain_drawn = False
        src = self.link.fresh_truth() or self.link.state
        if src is None:
            return
        with self.server.atomic():  # the robot and a board it stands on in the same frame
            self.scene.update(RobotPose(src.x, src.z, src.pitch, src.leg_length, src.tail_angle))
            self.scene.update_terrain(src.t)

    def _update_status(self) -> None:
        st = self.link.status()
        state = self.link.state
        link = "**ALIVE**" if st.alive else "**LOST**"
        age = "never" if st.state_age_s is None else f"{st.state_age_s * 1000:.0f} ms"
        lines = [
            f"Link: {link}",
            f"State age: {age}",
            f"State rate: {st.state_rate_hz:.0f} Hz",
            f"Lost: {st.lost}, bad: {st.bad_messages}",
        ]
        if state is not None:
            lines += [
                f"Mode: {state.mode.name.lower()}, phase: {state.phase.name.lower()}",
                f"E-stop: {'**LATCHED**' if state.estop else 'off'}",
                f"Hops: {state.hops}, x: {state.x:.2f} m, vx: {state.vx:.2f} m/s",
                f"Command: vx {state.cmd_vx:.2f}, vz {state.cmd_vz:.2f} m/s"
                + (" (**clamped**)" if state.clamped else ""),
            ]
        truth = self.link.fresh_truth()
        if truth is not None and truth.fallen:
            lines.append("Robot: **FALLEN** (press Hop to pick it up)")
        self.status_text.content = "  \n".join(lines)
        ack = self.link.last_ack
        if ack is not None:
            verdict = "accepted" if ack.accepted else "REFUSED"
            self.ack_text.content = (
                f"Last ack: {verdict}, mode {ack.mode.name.lower()}. {ack.reason}"
            )

    def close(self) -> None:
        self._stop.set()
        self.link.close()
        self.server.stop()
