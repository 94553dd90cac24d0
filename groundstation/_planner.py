"""The foothold queue: click the terrain to add, edit locally, send to the robot.

One queue per station, drawn in the shared scene for everyone; only the pilot edits and
sends it (the station checks the lease). Edits stay local until "Send footholds", and the
panel says so ("UNSENT CHANGES"). Each foothold is drawn with its number, the ballistic arc
from the previous one (the first from where the robot stands), and its expected landing
scatter; footholds that cannot be reached are red, those whose scatter leaves the surface
orange, both before anything is sent (``_footholds``). A plan with an unreachable foothold is
not sent.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import viser

from groundstation._footholds import (
    SCATTER_SIGMAS,
    HopPlan,
    default_vz,
    free_extent,
    pick,
    plan_hop,
    surfaces,
)
from groundstation._gamepad import Limits
from groundstation._lease import LeaseView
from groundstation._link import RobotLink
from onboard import FirmwareParams
from onboard.leap_envelope import choose_leap, refusal
from robot_link import Foothold, Mode, ModeRequest, Phase

OK_COLOR = (40, 170, 80)
RISKY_COLOR = (240, 150, 20)
"""Reachable, but the landing scatter leaves the surface."""
BAD_COLOR = (220, 30, 30)
ARC_COLOR = (70, 110, 200)
LEAP_FIRMWARE = FirmwareParams()
"""The robot's fast-layer parameters a leap's vz is chosen with (the simulated robot's)."""
MAX_FOOTHOLDS = 32
MAX_UNDO = 50


@dataclass(frozen=True)
class QueuedFoothold:
    """A foothold in the local queue."""

    x: float
    y: float
    z: float
    """m, on the clicked surface."""
    vz: float
    """Takeoff vertical velocity toward it, m/s."""
    extent: tuple[float, float]
    """x range of the surface it is on (landing scatter check), m."""


class FootholdPanel:
    """One browser's queue controls."""

    def __init__(self, gui: viser.GuiApi, planner: FootholdPlanner, client_id: int) -> None:
        self.id = client_id
        with gui.add_folder("Footholds"):
            self.click_to_add = gui.add_checkbox(
                "Click adds footholds", True, hint="A click on the terrain adds a foothold"
            )
            self.marker = gui.add_markdown("Queue: empty")
            self.list_text = gui.add_markdown("")
            self.selected = gui.add_number("Selected #", 1, min=1, max=MAX_FOOTHOLDS, step=1)
            self.vz = gui.add_slider("Selected takeoff vz (m/s)", 1.9, 4.4, 0.05, 3.0)
            set_vz = gui.add_button("Set vz of selected")
            delete = gui.add_button("Delete selected")
            undo = gui.add_button("Undo")
            clear = gui.add_button("Clear queue")
            self.send = gui.add_button("Send footholds", color="green")
            # Foothold mode itself is one control, Mode > Footholds (Hop leaves it).
            gui.add_markdown("Then **Mode > Footholds** follows the sent queue.")
        sel = lambda: int(self.selected.value) - 1  # noqa: E731
        set_vz.on_click(lambda _: planner.set_vz(client_id, sel(), float(self.vz.value)))
        delete.on_click(lambda _: planner.delete(client_id, sel()))
        undo.on_click(lambda _: planner.undo(client_id))
        clear.on_click(lambda _: planner.clear(client_id))
        self.send.on_click(lambda _: planner.send(client_id))
        self._controls = [self.click_to_add, set_vz, delete, undo, clear, self.send]

    def set_enabled(self, on: bool) -> None:
        for h in self._controls:
            h.disabled = not on


class FootholdPlanner:
    """The queue, its drawing and its panels."""

    def __init__(
        self,
        server: viser.ViserServer,
        link: RobotLink,
        lease: LeaseView,
        *,
        send_mode: Callable[[int, ModeRequest], None],
        notify: Callable[[int, str, str], None],
        terrain_time: Callable[[], float] = lambda: 0.0,
    ) -> None:
        """``terrain_time()``: the robot/simulation time (s) of the terrain as the station
        draws it now (moving platforms), so a click meets the board where it is shown."""
        self._server = server
        self._terrain_time = terrain_time
        self._link = link
        self._lease = lease
        self._send_mode = send_mode
        self._notify = notify
        self._lock = threading.RLock()
        self.queue: list[QueuedFoothold] = []
        self._undo: list[list[QueuedFoothold]] = []
        self._sent: list[QueuedFoothold] | None = None
        self._sent_seq: int | None = None
        self.plans: list[HopPlan] = []
        self.leap_first = False
        """The robot stands, so the first foothold would be reached by a leap."""
        self._terrain: list = []
        self._limits = Limits()
        self._vz_nominal = 3.0
        self._nodes: list = []
        self._panels: dict[int, FootholdPanel] = {}
        server.scene.on_click()(self._on_click)

    # -- wiring ---------------------------------------------------------------------------

    def set_info(self, info: dict) -> None:
        """The robot's description: terrain, planar, limits, nominal vz."""
        with self._lock:
            terrain = info.get("terrain", [])
            self._terrain = terrain if isinstance(terrain, list) else []
            self._limits = Limits.from_info(info)
            vz = info.get("vz_nominal", 3.0)
            self._vz_nominal = float(vz) if isinstance(vz, int | float) else 3.0
            self._replan()

    def build_panel(self, gui: viser.GuiApi, client_id: int) -> FootholdPanel:
        panel = FootholdPanel(gui, self, client_id)
        with self._lock:
            self._panels[client_id] = panel
            self._refresh_panels()
        return panel

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._panels.pop(client_id, None)

    # -- editing (pilot only) -------------------------------------------------------------

    def _may_edit(self, client_id: int) -> bool:
        if self._lease.is_pilot(client_id):
            return True
        self._notify(client_id, "View only", "Only the pilot edits the foothold queue.")
        return False

    def _edit(self, client_id: int, change: Callable[[list[QueuedFoothold]], bool]) -> None:
        with self._lock:
            if not self._may_edit(client_id):
                return
            before = list(self.queue)
            if not change(self.queue):
                return
            self._undo.append(before)
            del self._undo[:-MAX_UNDO]
            self._replan()

    def _on_click(self, event: viser.SceneClickEvent) -> None:
        with self._lock:
            panel = self._panels.get(event.client_id)
            if panel is None or not panel.click_to_add.value:
                return
            if not self._lease.is_pilot(event.client_id):
                return  # a watcher's clicks only move its camera
            t = self._terrain_time()
            hit = pick(
                tuple(event.ray_origin),
                tuple(event.ray_direction),
                self._terrain,
                planar=self._limits.planar,
                t=t,
            )
        if hit is None:
            self._notify(
                event.client_id,
                "No surface there",
                "Click on a terrain top: the ground, a box, the foam or a board.",
            )
            return

        def add(q: list[QueuedFoothold]) -> bool:
            if len(q) >= MAX_FOOTHOLDS:
                return False
            start_z = q[-1].z if q else self._start()[1]
            vz = default_vz(start_z, hit.z, self._vz_nominal, self._limits.vz_max)
            extent = free_extent(hit.surface, hit.x, self._terrain, t)
            q.append(QueuedFoothold(hit.x, hit.y, hit.z, vz, extent))
            return True

        self._edit(event.client_id, add)

    def set_vz(self, client_id: int, index: int, vz: float) -> None:
        def change(q: list[QueuedFoothold]) -> bool:
            if not 0 <= index < len(q):
                return False
            q[index] = replace(q[index], vz=vz)
            return True

        self._edit(client_id, change)

    def delete(self, client_id: int, index: int) -> None:
        def change(q: list[QueuedFoothold]) -> bool:
            if not 0 <= index < len(q):
                return False
            del q[index]
            return True

        self._edit(client_id, change)

    def clear(self, client_id: int) -> None:
        def change(q: list[QueuedFoothold]) -> bool:
            if not q:
                return False
            q.clear()
            return True

        self._edit(client_id, change)

    def undo(self, client_id: int) -> None:
        with self._lock:
            if not self._may_edit(client_id) or not self._undo:
                return
            self.queue = self._undo.pop()
            self._replan()

    def send(self, client_id: int) -> None:
        """Publish the queue as a FootholdPlan (refused while a foothold is unreachable)."""
        with self._lock:
            if not self._may_edit(client_id):
                return
            bad = [i + 1 for i, p in enumerate(self.plans) if not p.reachable]
            if bad:
                self._notify(
                    client_id,
                    "Not sent",
                    f"Foothold {', '.join(map(str, bad))} cannot be reached: edit or delete it.",
                )
                return
            plan = self._link.send_footholds(
                [Foothold(x=f.x, y=f.y, z=f.z, vz=f.vz) for f in self.queue],
                **self._lease.credentials(client_id),
            )
            self._sent = list(self.queue)
            self._sent_seq = plan.seq
            self._refresh_panels()

    def leap_refusal(self) -> str:
        """Why the robot would refuse a leap to the first foothold it was sent (the local
        queue's if none was sent) from where it stands, or "" (``leap_envelope.refusal``)."""
        with self._lock:
            queue = self._sent if self._sent is not None else self.queue
            if not queue:
                return ""
            return refusal(self._start(), (queue[0].x, queue[0].z), fw=LEAP_FIRMWARE)

    def mode(self, client_id: int, request: ModeRequest) -> None:
        if self._may_edit(client_id):
            self._send_mode(client_id, request)

    # -- planning and drawing -------------------------------------------------------------

    def _start(self) -> tuple[float, float]:
        """Where the first hop takes off: under the robot's foot now (x, height of the top
        there, the highest one not above the foot: it may be in flight)."""
        truth = self._link.fresh_truth()
        state = self._link.state
        x = truth.foot_x if truth is not None else (state.x if state is not None else 0.0)
        foot_z = truth.foot_z if truth is not None else math.inf
        tops, _ = surfaces(self._terrain, self._terrain_time())
        under = [s.z_at(x) for s in tops if s.x0 <= x <= s.x1 and s.z_at(x) <= foot_z + 0.02]
        return x, (max(under) if under else 0.0)

    def refresh(self) -> None:
        """Re-plan when the robot starts or stops standing (cheap otherwise)."""
        with self._lock:
            if self.queue and self._robot_standing() != self.leap_first:
                self._replan()

    def _robot_standing(self) -> bool:
        """The robot stands (after stand, land or a leap): a leap would start from here."""
        state = self._link.state
        return (
            state is not None
            and state.phase is Phase.STANCE
            and state.mode in (Mode.STAND, Mode.LAND, Mode.LEAP)
        )

    def _replan(self) -> None:
        start = self._start()
        lim = self._limits
        self.plans = []
        prev = start
        v_in = (0.0, -self._vz_nominal)  # hopping in place before the first foothold
        self.leap_first = self._robot_standing()
        if self.leap_first:
            v_in = (0.0, 0.0)  # standing: the first hop would be a leap (mode Leap)
        for i, f in enumerate(self.queue):
            leap = self.leap_first and i == 0
            why = refusal(prev, (f.x, f.z), fw=LEAP_FIRMWARE) if leap else ""
            if why:  # the robot would refuse it: unreachable, before anything is sent
                nan = math.nan
                self.plans.append(HopPlan(False, why, nan, f.vz, nan, nan, False, ()))
                prev, v_in = (f.x, f.z), (0.0, -self._vz_nominal)
                continue
            p = plan_hop(
                prev,
                (f.x, f.z),
                # a leap takes off at the vz the robot chooses for it, not the foothold's
                choose_leap(LEAP_FIRMWARE, prev, (f.x, f.z)).vz if leap else f.vz,
                vx_max=lim.vx_max,
                vz_min=lim.vz_min,
                vz_max=lim.vz_max,
                landing_extent=f.extent,
                v_in=v_in,
                vz_after=self._vz_nominal,
                leap=leap,
            )
            self.plans.append(p)
            prev = (f.x, f.z)
            v_in = p.v_td if p.reachable else (0.0, -self._vz_nominal)
        self._draw()
        self._refresh_panels()

    def _draw(self) -> None:
        scene = self._server.scene
        for node in self._nodes:
            node.remove()
        self._nodes = []
        for i, (f, p) in enumerate(zip(self.queue, self.plans, strict=True)):
            color = OK_COLOR if p.ok else (RISKY_COLOR if p.reachable else BAD_COLOR)
            base = f"/footholds/{i}"
            self._nodes.append(
                scene.add_icosphere(
                    f"{base}/mark", radius=0.015, color=color, position=(f.x, f.y, f.z)
                )
            )
            self._nodes.append(
                scene.add_label(f"{base}/label", str(i + 1), position=(f.x, f.y, f.z + 0.06))
            )
            if p.arc:
                pts = np.array([(x, f.y, z) for x, z in p.arc])
                segs = np.stack([pts[:-1], pts[1:]], axis=1)
                self._nodes.append(
                    scene.add_line_segments(
                        f"{base}/arc",
                        segs,
                        ARC_COLOR if p.reachable else BAD_COLOR,
                        thickness=2.0,
                        thickness_units="screen",
                    )
                )
                w = 2 * SCATTER_SIGMAS * p.scatter
                self._nodes.append(
                    scene.add_box(
                        f"{base}/scatter",
                        color=color,
                        dimensions=(max(w, 0.005), 0.06, 0.004),
                        position=(f.x, f.y, f.z + 0.002),
                        opacity=0.45,
                    )
                )

    def _refresh_panels(self) -> None:
        lines = []
        for i, (f, p) in enumerate(zip(self.queue, self.plans, strict=True)):
            verdict = "ok" if p.ok else ("**RISKY**" if p.reachable else "**UNREACHABLE**")
            detail = f": {p.reason}" if p.reason else ""
            vx = f", vx {p.vx:.2f}" if p.vx == p.vx else ""
            kind = " leap," if i == 0 and self.leap_first else ""
            head = f"({i + 1}){kind} x {f.x:.2f} z {f.z:.2f} m, vz {p.vz:.2f}"
            lines.append(
                f"{head}{vx} m/s, scatter +-{SCATTER_SIGMAS * p.scatter:.2f} m, {verdict}{detail}"
                if p.scatter == p.scatter
                else f"{head} m/s, {verdict}{detail}"
            )
        if self._sent is not None and self._sent == self.queue:
            marker = f"Queue: {len(self.queue)} footholds, sent (plan {self._sent_seq})"
        elif not self.queue and self._sent is None:
            marker = "Queue: empty"
        else:
            marker = f"Queue: {len(self.queue)} footholds, **UNSENT CHANGES**"
        text = "  \n".join(lines)
        for panel in self._panels.values():
            panel.marker.content = marker
            panel.list_text.content = text
