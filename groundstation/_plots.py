"""Live plots (viser uPlot): bounded ring buffers fed by the link, drawn at 10 Hz per browser.

One unit per plot (its y axis is labelled with it), in the plots view (:class:`PlotPanel`):

- height: CG z and leg length, m;
- pitch: estimate (RobotState) vs truth (Truth, simulator only), deg;
- velocity x: command vs estimate, m/s;
- the scaled angular momentum about the foot for leaps and landings (chapter 4),
  ``M = T_t^2 (theta' - G_omega q2')`` (eq. 4.2, Table 4.1 parameters at the current leg
  length, wheel rate from the tail encoder), mrad s (the lean itself is the pitch plot);
- per hop (HopEvent): the foot-placement error, cm, and the SHOVE correction, deg.

The Zenoh callbacks only write one column of a preallocated array (no allocation, a few
microseconds). Each browser has its own pause switch and time window; the arrays sent are
decimated to at most ``MAX_POINTS`` per series, so the bytes per update stay bounded
whatever the window (docs/architecture.md, "Libraries": viser has no append API, the whole
series is sent each update).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
import viser

from groundstation._link import RobotLink
from onboard.leaning import LeaningParams, toppling_time_constant, wheel_velocity_gain
from robot_link import HopEvent, RobotState, Truth

STATE_CAPACITY = 200 * 120
"""Samples kept: two minutes of RobotState at 200 Hz."""
HOP_CAPACITY = 500
"""Hops kept."""
MAX_POINTS = 200
"""Points per series per update (stride decimation): the four time plots send 11 arrays
(x included) x 200 x 8 bytes = 17.6 KB per update per browser (the per-hop plots go only when
a hop arrived)."""
WINDOWS = ("10 s", "30 s", "60 s", "120 s")
VIEW_MARKER = "hopper-plots-view"
"""The id of the element that marks the Plots folder for ``web_assets/plots_view.js``."""
TRUTH_MAX_AGE = 0.05
"""A Truth older than this (robot clock, s) is not paired with a state: the plot shows a gap."""

# Columns of the state buffer.
T, Z, LEG, PITCH, PITCH_TRUE, VX, VX_CMD, MOMENTUM = range(8)
_LEAN = LeaningParams()


class Ring:
    """A fixed-capacity ring of float64 rows ``(columns, capacity)``; newest last on read."""

    def __init__(self, columns: int, capacity: int) -> None:
        self._a = np.full((columns, capacity), np.nan)
        self._n = 0
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return min(self._n, self._a.shape[1])

    @property
    def count(self) -> int:
        """Rows appended since the last clear (keeps growing past the capacity)."""
        return self._n

    def append(self, row: tuple[float, ...]) -> None:
        with self._lock:
            self._a[:, self._n % self._a.shape[1]] = row
            self._n += 1

    def clear(self) -> None:
        with self._lock:
            self._n = 0

    def last(self, k: int | None = None) -> np.ndarray:
        """A copy of the newest ``k`` rows (all by default), oldest first."""
        with self._lock:
            cap = self._a.shape[1]
            n = min(self._n, cap)
            k = n if k is None else min(k, n)
            end = self._n % cap
            idx = (np.arange(end - k, end)) % cap
            return self._a[:, idx]


def decimate(cols: np.ndarray, max_points: int) -> np.ndarray:
    """Every s-th column so that at most ``max_points`` remain, always keeping the newest."""
    n = cols.shape[1]
    if n <= max_points:
        return cols
    stride = math.ceil(n / max_points)
    return cols[:, (n - 1) % stride :: stride]


def window_seconds(label: str) -> float:
    """ "30 s" -> 30.0."""
    return float(label.split()[0])


PLOT_ASPECT = 2.4
"""Width / height of each plot: about 420 x 175 px in the plots view of a 1280 px page."""
PLOT_PADDING = (14, 12, 0, 4)
"""uPlot padding (top, right, bottom, left), px: room above the top tick's label (viser's
default top padding is 0, which cut that label in half)."""


@dataclass(frozen=True, kw_only=True)
class PlotSpec:
    """One plot: one unit on its y axis, one or two series."""

    name: str
    title: str
    x_label: str
    unit: str
    """The y axis' unit, the only one on the plot."""
    series: tuple[tuple[str, str], ...]
    """(legend label, colour) per series."""


PLOTS = (
    PlotSpec(
        name="height",
        title="Height",
        x_label="t (s)",
        unit="m",
        series=(("CG height", "#2b6cb0"), ("leg length", "#dd6b20")),
    ),
    PlotSpec(
        name="pitch",
        title="Pitch: estimate vs truth",
        x_label="t (s)",
        unit="deg",
        series=(("estimate", "#2b6cb0"), ("truth", "#38a169")),
    ),
    PlotSpec(
        name="vx",
        title="Velocity x: command vs estimate",
        x_label="t (s)",
        unit="m/s",
        series=(("command", "#e53e3e"), ("estimate", "#2b6cb0")),
    ),
    PlotSpec(
        name="momentum",
        title="Angular momentum about the foot, eq. 4.2 (leap, landing)",
        x_label="t (s)",
        unit="mrad s",
        series=(("M", "#c53030"),),
    ),
    PlotSpec(
        name="foot_error",
        title="Foot-placement error per hop",
        x_label="hop",
        unit="cm",
        series=(("foot error", "#805ad5"),),
    ),
    PlotSpec(
        name="shove",
        title="SHOVE correction per hop",
        x_label="hop",
        unit="deg",
        series=(("correction", "#d69e2e"),),
    ),
)
"""The plots, in the order shown. Time plots first, then the per-hop ones."""
PER_HOP = ("foot_error", "shove")


def _add_plot(gui: viser.GuiApi, spec: PlotSpec) -> viser.GuiUplotHandle:
    """A uPlot panel of ``spec``'s series, empty until data comes. The y axis is labelled
    with its one unit; each legend entry repeats it."""
    empty = np.zeros(2)
    series = [{"label": spec.x_label}] + [
        {"label": f"{label} ({spec.unit})", "stroke": colour, "width": 1.5}
        for label, colour in spec.series
    ]
    return gui.add_uplot(
        (empty,) * (1 + len(spec.series)),
        tuple(series),
        title=f"{spec.title} ({spec.unit})",
        scales={"x": {"time": False, "auto": True}},
        axes=({"label": spec.x_label, "size": 40}, {"label": spec.unit, "size": 56}),
        legend={"show": True},
        aspect=PLOT_ASPECT,
        padding=PLOT_PADDING,
    )


class PlotPanel:
    """One browser's plots and their controls.

    The Plots folder of the panel opens the plots view: ``web_assets/plots_view.js`` lays
    the folder's content over the 3D view, left of the panel, in columns of at least 380 px
    (the marker below tells it which folder). The panel stays usable (E-STOP, drive, the hop
    timeline); closing the folder closes the view.
    """

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Plots", expand_by_default=False):
            gui.add_html(
                f'<div id="{VIEW_MARKER}" style="font-size:0.8em;color:#666">'
                "Plots view: close the panel's Plots folder to return to the 3D view.</div>"
            )
            self.pause = gui.add_checkbox("Pause plots", False, hint="Freeze the plots")
            self.window = gui.add_dropdown("Window", WINDOWS, initial_value="30 s")
            self.handles = {spec.name: _add_plot(gui, spec) for spec in PLOTS}
        self.updates = 0
        """Plot updates sent to this browser (tests, bench)."""
        self.hops_sent = -1
        """Hop count of the per-hop data last sent."""


class TelemetryPlots:
    """Ring buffers fed by the link's listeners, and the per-browser plot updates."""

    def __init__(self, link: RobotLink) -> None:
        self.states = Ring(8, STATE_CAPACITY)
        self._prev_tail: tuple[float, float] | None = None
        self.hop_ring = Ring(3, HOP_CAPACITY)
        self._truth: Truth | None = None
        link.listeners["state"].append(self._on_state)
        link.listeners["truth"].append(self._on_truth)
        link.listeners["hop"].append(self._on_hop)

    # -- Zenoh callback thread: one column write each ---------------------------------------

    def _on_truth(self, msg: Truth) -> None:
        self._truth = msg

    def _on_state(self, s: RobotState) -> None:
        tr = self._truth
        # State and Truth of one tick share the robot clock; pair them, else a gap (NaN).
        truth_pitch = (
            math.degrees(tr.pitch)
            if tr is not None and abs(tr.t - s.t) <= TRUTH_MAX_AGE
            else math.nan
        )
        if len(self.states) and s.t < self.states.last(1)[T, 0]:
            self.states.clear()  # the robot restarted: its clock began again
        self.states.append(
            (
                s.t,
                s.z,
                s.leg_length,
                math.degrees(s.pitch),
                truth_pitch,
                s.vx,
                s.cmd_vx,
                self._momentum(s) * 1000.0,
            )
        )

    def _momentum(self, s: RobotState) -> float:
        """Eq. 4.2's M (rad s) from the pitch rate and the tail encoder's rate."""
        prev, self._prev_tail = self._prev_tail, (s.t, s.tail_angle)
        r = s.leg_length
        if prev is None or s.t <= prev[0] or not 0.05 < r < 1.0:
            return math.nan
        q2_rate = math.remainder(s.tail_angle - prev[1], 2 * math.pi) / (s.t - prev[0])
        t_t = toppling_time_constant(_LEAN, r)
        return t_t * t_t * (s.pitch_rate - wheel_velocity_gain(_LEAN, r) * q2_rate)

    def _on_hop(self, h: HopEvent) -> None:
        # A hop without a target has no error: a gap in the plot, not a 0 cm error.
        error_cm = h.error_x * 100.0 if h.has_target else math.nan
        self.hop_ring.append((float(h.hop), error_cm, math.degrees(h.shove_correction)))

    # -- station loop ---------------------------------------------------------------------

    def build(self, gui: viser.GuiApi) -> PlotPanel:
        return PlotPanel(gui)

    def series(self, window_s: float) -> dict[str, tuple[np.ndarray, ...]]:
        """The data of every plot for a time window (s), decimated."""
        cols = self.states.last()
        if cols.shape[1]:
            cols = cols[:, cols[T] >= cols[T, -1] - window_s]
        cols = decimate(cols, MAX_POINTS)
        hops = decimate(self.hop_ring.last(), MAX_POINTS)
        t = cols[T]
        return {
            "height": (t, cols[Z], cols[LEG]),
            "pitch": (t, cols[PITCH], cols[PITCH_TRUE]),
            "vx": (t, cols[VX_CMD], cols[VX]),
            "momentum": (t, cols[MOMENTUM]),
            "foot_error": (hops[0], hops[1]),
            "shove": (hops[0], hops[2]),
        }

    def update(self, panels: list[PlotPanel]) -> None:
        """Send the newest data to every browser that is not paused (one build per window)."""
        cache: dict[str, dict] = {}
        for panel in panels:
            if panel.pause.value:
                continue
            label = str(panel.window.value)
            if label not in cache:
                cache[label] = self.series(window_seconds(label))
            data = cache[label]
            if data["height"][0].size < 2:
                continue  # uPlot needs two points
            hops = self.hop_ring.count
            send_hops = data["foot_error"][0].size >= 2 and hops != panel.hops_sent
            for name, handle in panel.handles.items():
                if name not in PER_HOP or send_hops:
                    handle.data = data[name]
            if send_hops:
                panel.hops_sent = hops
            panel.updates += 1
