"""The hop timeline: the last hops as a strip of cells, one per touchdown, and one hop's numbers.

Each cell is coloured by the foot-placement error (the scene's footfall colours,
``_overlays.footfall_color``) and marked when SHOVE corrected the pitch estimate at the liftoff
before it (the thesis, section 3.2, the attitude corrector), when the toe slipped in that
stance, or when the robot fell after landing. A click on a cell selects that hop in this
browser: its numbers appear under the strip and its footfall (and target) is ringed in this
browser's scene.

The strip is viser HTML; its cells call ``window.__viserMutable.sendMessage`` with a
:class:`HopperSelectHopMessage`, a custom viser message type handled on viser's websocket
server like the gamepad's frames (``_bridge``, docs/architecture.md "Libraries"). The handler
only records the choice; the station loop draws it.
"""

from __future__ import annotations

import dataclasses
import html
import math
import sys
import threading
from collections import deque
from dataclasses import dataclass

import viser
from viser import _messages

from groundstation._link import RobotLink
from groundstation._overlays import footfall_color
from robot_link import HopEvent, Phase, RobotState

HOPS_SHOWN = 30
"""Cells in the strip: the last 30 hops, about 18 s of hopping at 0.6 s a hop."""
CELL_WIDTH = f"calc((100% - {HOPS_SHOWN - 1}px) / {HOPS_SHOWN})"
"""Fixed slots, newest at the right: a cell stays put under the pointer until the strip is
full, then moves one slot left per hop."""
SHOVE_MARK_RAD = math.radians(0.2)
"""A SHOVE correction at least this large marks its hop: about a fifth of SHOVE's clamp of
0.92 deg per hop (``onboard.shove``); hopping in place corrects by hundredths."""
SLIP_MARK_M = 0.003
"""A toe travel over the stance of at least this marks a slip: a stance on a floor of
friction 1 moves the toe about 1 mm (it rolls), one at friction 0.1 about 4 mm (measured
in the simulator at vx 0.8 m/s); the controller fit rejects stances beyond 2 mm."""
HIGHLIGHT_COLOR = (230, 40, 200)
"""Magenta: no footfall, terrain or target colour uses it."""
PIN_HEIGHT = 0.5
"""m: the selected footfall's pin, above the robot's 0.3 m so it shows beside it."""


@dataclasses.dataclass
class HopperSelectHopMessage(_messages.Message, include_in_scene_serialization=False):
    """A click on a timeline cell (browser -> station): the hop index chosen."""

    hop: int = 0

    @classmethod
    def _from_serializable_dict(cls, mapping: dict) -> dict:
        # An unknown key would raise in viser's receive loop and drop the browser.
        return {"hop": mapping.get("hop", 0)}


# viser caches the Message subclasses by name; a server made before this import missed us.
_messages.Message._subclass_from_type_string.cache_clear()


@dataclass(frozen=True)
class HopCell:
    """One hop of the strip: the HopEvent, and whether the robot fell after it."""

    event: HopEvent
    fell: bool = False
    params_changed: bool = False
    """A live parameter changed before this hop (its ``params_version`` differs from the
    hop before's: docs/parameters.md)."""

    @property
    def shove_marked(self) -> bool:
        return abs(self.event.shove_correction) >= SHOVE_MARK_RAD

    @property
    def slipped(self) -> bool:
        return self.event.slip >= SLIP_MARK_M


def cell_html(cell: HopCell, *, selected: bool) -> str:
    """One cell: background by foot error, marks P (a parameter changed), S (SHOVE), ~ (slip),
    X (fall)."""
    e = cell.event
    r, g, b = footfall_color(e.has_target, e.error_x)
    marks = "P" if cell.params_changed else ""
    marks += ("S" if cell.shove_marked else "") + ("~" if cell.slipped else "")
    marks += "X" if cell.fell else ""
    error = f"{e.error_x * 100:+.1f} cm" if e.has_target else "no target"
    title = f"hop {e.hop}: {error}" + (f" [{marks}]" if marks else "")
    border = "2px solid #d61fc8" if selected else "1px solid rgba(0,0,0,0.25)"
    fall = "outline:2px solid #c00;outline-offset:-4px;" if cell.fell else ""
    # On press, not on click: the strip is redrawn at each hop (~0.6 s), and a click whose
    # press and release meet two different cells (the old one and its redraw) is no click.
    send = "window.__viserMutable&&window.__viserMutable.sendMessage"
    click = f"{send}({{type:'HopperSelectHopMessage',hop:{e.hop}}})"
    return (
        f'<div class="hopper-hop" data-hop="{e.hop}" title="{html.escape(title)}"'
        f' onpointerdown="{click}" style="flex:0 0 {CELL_WIDTH};height:26px;cursor:pointer;'
        f"background:rgb({r},{g},{b});border:{border};border-radius:2px;{fall}"
        'font:bold 9px/26px monospace;color:#fff;text-align:center;overflow:hidden">'
        f"{html.escape(marks)}</div>"
    )


def strip_html(cells: list[HopCell], *, selected: int | None) -> str:
    """The strip (oldest left) and its legend."""
    if not cells:
        return '<div style="font-size:0.8em;color:#888">Hops: none yet</div>'
    row = "".join(cell_html(c, selected=c.event.hop == selected) for c in cells)
    first, last = cells[0].event.hop, cells[-1].event.hop
    return (
        '<div class="hopper-timeline" style="display:flex;gap:1px;justify-content:flex-end">'
        f"{row}</div>"
        '<div style="display:flex;justify-content:space-between;font-size:0.75em;color:#666">'
        f"<span>hop {first}</span><span>P parameter change, S SHOVE, ~ slip, X fall; click a hop"
        "</span>"
        f"<span>hop {last}</span></div>"
    )


def hop_details(cell: HopCell, *, slip_measured: bool) -> str:
    """One hop's numbers (markdown): target, achieved, error, takeoff velocity commanded vs
    achieved, stance time, SHOVE, slip. The takeoff velocity, stance and SHOVE are those of
    the stance that launched the flight ending at this touchdown."""
    e = cell.event
    target = f"x {e.target_x:.3f}, z {e.target_z:.3f} m" if e.has_target else "none (velocity)"
    error = f"{e.error_x * 100:+.1f} cm" if e.has_target else "n/a"
    stance = f"{e.stance_time * 1000:.0f} ms" if e.stance_time > 0 else "n/a (first hop)"
    slip = f"{e.slip * 1000:.1f} mm" if slip_measured else "not measured"
    lines = [
        f"**Hop {e.hop}** (t {e.t:.2f} s)" + (": **FELL** after landing" if cell.fell else ""),
        f"Target: {target}",
        f"Achieved: x {e.foot_x:.3f}, z {e.foot_z:.3f} m; error {error}",
        f"Takeoff vx: {e.vx_cmd:+.2f} commanded, {e.vx_lo:+.2f} achieved m/s",
        f"Takeoff vz: {e.vz_cmd:.2f} commanded, {e.vz_lo:.2f} achieved m/s",
        f"Stance: {stance}; SHOVE: {math.degrees(e.shove_correction):+.2f} deg; slip: {slip}",
        f"Parameters: version {e.params_version}"
        + (" (changed before this hop)" if cell.params_changed else ""),
    ]
    return "  \n".join(lines)


class TimelineView:
    """One browser's strip, details and footfall highlight."""

    def __init__(self, client: viser.ClientHandle) -> None:
        self.client = client
        gui = client.gui
        with gui.add_folder("Hop timeline"):
            self.strip = gui.add_html(strip_html([], selected=None))
            self.details = gui.add_markdown("Select a hop in the strip to see its numbers.")
        self.selected: int | None = None
        """Hop index selected in this browser (None: none)."""
        self.requested: int | None = None
        """A click not yet applied (set on viser's event loop, applied by the station loop)."""
        self._drawn: tuple | None = None
        self._marker: viser.SceneNodeHandle | None = None
        self._target: viser.SceneNodeHandle | None = None

    def show(self, cells: list[HopCell], version: int, *, slip_measured: bool) -> None:
        """Redraw what changed since the last call (the strip, the details, the highlight)."""
        if self.requested is not None:
            self.selected, self.requested = self.requested, None
        by_hop = {c.event.hop: c for c in cells}
        cell = by_hop.get(self.selected) if self.selected is not None else None
        key = (version, self.selected, cell is not None)
        if key == self._drawn:
            return
        self._drawn = key
        self.strip.content = strip_html(cells, selected=self.selected if cell else None)
        if cell is None:
            if self.selected is not None:
                self.details.content = f"Hop {self.selected} is no longer in the strip."
            self._highlight(None)
            return
        self.details.content = hop_details(cell, slip_measured=slip_measured)
        self._highlight(cell.event)

    def _highlight(self, e: HopEvent | None) -> None:
        """Ring the footfall of ``e`` (None: hide it) with a pin above it, readable at the
        default zoom, and a bar across the ground at its target."""
        scene = self.client.scene  # this browser only: each page has its own selection
        if e is None:
            for node in (self._marker, self._target):
                if node is not None:
                    node.visible = False
            return
        self._marker = scene.add_frame(
            "/timeline/footfall", show_axes=False, position=(e.foot_x, 0.0, e.foot_z)
        )
        scene.add_icosphere(
            "/timeline/footfall/ball", radius=0.025, color=HIGHLIGHT_COLOR, opacity=0.7
        )
        scene.add_box(
            "/timeline/footfall/pin",
            color=HIGHLIGHT_COLOR,
            dimensions=(0.006, 0.006, PIN_HEIGHT),
            position=(0.0, 0.0, PIN_HEIGHT / 2),
        )
        scene.add_label(
            "/timeline/footfall/label", f"hop {e.hop}", position=(0.0, 0.0, PIN_HEIGHT + 0.03)
        )
        if e.has_target:
            self._target = scene.add_box(
                "/timeline/target",
                color=HIGHLIGHT_COLOR,
                dimensions=(0.006, 0.3, 0.006),
                position=(e.target_x, 0.0, e.target_z + 0.004),
            )
        elif self._target is not None:
            self._target.visible = False


class HopTimeline:
    """The last hops (fed by the link's listeners) and every browser's view of them."""

    def __init__(self, link: RobotLink, server: viser.ViserServer) -> None:
        self._cells: deque[HopCell] = deque(maxlen=HOPS_SHOWN)
        self._lock = threading.Lock()
        self._version = 0
        self._shown = -1
        """The hop version every browser's view was last shown at (-1: show it again)."""
        self._fallen = False
        self._link = link
        self._views: dict[int, TimelineView] = {}
        self._views_lock = threading.Lock()  # browsers come and go on viser's threads
        link.listeners["hop"].append(self._on_hop)
        link.listeners["state"].append(self._on_state)
        server._websock_server.register_handler(HopperSelectHopMessage, self._on_select)

    # -- Zenoh callback thread -------------------------------------------------------------

    def _on_hop(self, e: HopEvent) -> None:
        with self._lock:
            if self._cells and e.hop < self._cells[-1].event.hop:
                self._cells.clear()  # the robot side restarted: its hop count began again
            before = self._cells[-1].event.params_version if self._cells else None
            changed = before is not None and e.params_version != before
            self._cells.append(HopCell(e, params_changed=changed))
            self._version += 1

    def _on_state(self, s: RobotState) -> None:
        fallen = s.phase is Phase.FALLEN
        if fallen and not self._fallen:
            with self._lock:  # the fall belongs to the hop it landed from
                if self._cells and not self._cells[-1].fell:
                    self._cells[-1] = dataclasses.replace(self._cells[-1], fell=True)
                    self._version += 1
        self._fallen = fallen

    # -- viser's event loop: record only ---------------------------------------------------

    def _on_select(self, client_id: int, message: HopperSelectHopMessage) -> None:
        view = self._views.get(client_id)
        if view is None:
            return
        if isinstance(message.hop, int) and not isinstance(message.hop, bool):
            view.requested = message.hop
        else:
            print(
                f"ground station: dropped a bad hop selection from browser {client_id}",
                file=sys.stderr,
                flush=True,
            )

    # -- station loop ----------------------------------------------------------------------

    def build(self, client: viser.ClientHandle) -> TimelineView:
        view = TimelineView(client)
        with self._views_lock:
            self._views[client.client_id] = view
            self._shown = -1  # draw the strip for the new browser at the next update
        return view

    def forget(self, client_id: int) -> None:
        with self._views_lock:
            self._views.pop(client_id, None)

    def cells(self) -> list[HopCell]:
        with self._lock:
            return list(self._cells)

    def update(self) -> None:
        """Redraw each browser's view if a hop came or its selection changed (called at the
        scene's update rate: nothing is copied or looked up while neither happened)."""
        with self._views_lock:
            views = list(self._views.values())
        if self._version == self._shown and all(v.requested is None for v in views):
            return
        with self._lock:
            cells, version = list(self._cells), self._version
        self._shown = version
        info = self._link.info or {}
        # Only a simulator's robot side measures slip (a replay of one has its Truth too).
        slip_measured = bool(info.get("has_truth", False))
        for view in views:
            view.show(cells, version, slip_measured=slip_measured)
