"""Gamepad and keyboard input from the browser, turned into velocity commands (pure code).

``web_assets/gamepad.js`` polls the browser Gamepad API (standard mapping) at 60 Hz and sends
an input frame (JSON) to the station; :func:`parse_frame` validates it and
:class:`PadInterpreter` turns the frames of one browser into commands and actions:

- left stick up/down (axis 1, up negative) = vx; left stick left/right (axis 0) = vy (3D
  robots only); right stick left/right (axis 2) = yaw rate;
- right trigger (button 7 value) raises, left trigger (button 6) lowers the takeoff vz
  around its nominal;
- left bumper (button 4) is the deadman: nothing is commanded unless it is held;
- B (button 1) held 0.5 s latches the E-stop; Start (button 9) held 1 s clears it;
- keyboard fallback: W/S = forward/back, A/D = left/right (3D robots), while held.

No I/O here: the station (``_drive.py``) decides whom to listen to (the pilot lease) and
sends the commands.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from onboard.limits import COMMAND_LIMITS

AXIS_VX, AXIS_VY, AXIS_YAW = 1, 0, 2
BUTTON_B, BUTTON_LT, BUTTON_RT, BUTTON_DEADMAN, BUTTON_START = 1, 6, 7, 4, 9
ESTOP_HOLD_S = 0.5
"""B held this long latches the E-stop, s (a brush of the button does not)."""
CLEAR_HOLD_S = 1.0
"""Start held this long clears the E-stop, s."""
MAX_AXES = 16
MAX_BUTTONS = 32
PRESSED = 0.5
"""A button counts as held above this value (0..1; digital buttons report 0 or 1)."""


class InputError(ValueError):
    """A browser input frame that is not what gamepad.js sends (the station drops it)."""


@dataclass(frozen=True)
class PadSettings:
    """Operator settings of the stick mapping."""

    deadzone: float = 0.08
    """Stick deflection below this (0..1) reads as zero: pads rest a few percent off centre."""
    expo: float = 0.3
    """0 = linear, 1 = cubic: ``out = (1 - expo) s + expo s^3`` of the deadzone-rescaled s."""
    vx_max: float = 1.0
    """Full forward stick, m/s (the robot clamps to its own limit, 1.5 m/s for Salto)."""
    vy_max: float = 0.5
    """Full sideways stick, m/s (3D robots only)."""
    yaw_rate_max: float = 1.5
    """Full right-stick deflection, rad/s (3D robots only)."""
    keyboard_fraction: float = 0.5
    """W/S command this fraction of ``vx_max``."""

    def __post_init__(self) -> None:
        for name in ("deadzone", "expo", "keyboard_fraction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0) or (name == "deadzone" and v >= 1.0):
                raise ValueError(f"PadSettings.{name} must be in [0, 1), got {v!r}")
        for name in ("vx_max", "vy_max", "yaw_rate_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"PadSettings.{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class Limits:
    """The robot's command limits (from ``hopper/{robot}/info``)."""

    vx_max: float = COMMAND_LIMITS.vx_max
    """m/s."""
    vz_min: float = COMMAND_LIMITS.vz_min
    """m/s."""
    vz_max: float = COMMAND_LIMITS.vz_max
    """m/s."""
    planar: bool = True
    """A planar robot gets vy = 0 and yaw rate = 0 whatever the sticks say."""

    @classmethod
    def from_info(cls, info: dict | None) -> Limits:
        """Limits of an info description; the defaults for missing or bad fields."""
        if not isinstance(info, dict):
            return cls()
        lim = info.get("limits") if isinstance(info.get("limits"), dict) else {}
        out = {}
        for name in ("vx_max", "vz_min", "vz_max"):
            v = lim.get(name)
            if isinstance(v, int | float) and math.isfinite(v):
                out[name] = float(v)
        return cls(planar=bool(info.get("planar", True)), **out)


@dataclass(frozen=True)
class PadFrame:
    """One validated input frame from a browser."""

    t_ms: float
    """Browser clock (``Date.now()``) when it was polled, ms."""
    visible: bool
    """The page is visible (a hidden tab must not command)."""
    pad_id: str | None
    """The gamepad's id string, None when no pad is connected."""
    axes: tuple[float, ...] = ()
    """Axis values, -1..1 (standard mapping)."""
    buttons: tuple[float, ...] = ()
    """Button values, 0..1 (standard mapping)."""
    keys: frozenset[str] = frozenset()
    """Held keys among w, a, s, d."""
    hop: bool = False
    """Space was pressed: hop in place (needs no deadman)."""
    plots: bool = True
    """The page shows its plots (the station sends plot data only then)."""
    pad_ts: float | None = None
    """Browser wall clock when the pad's state last changed (``Gamepad.timestamp``), ms;
    None when unknown. Only for latency traces: nothing is decided on it."""

    def axis(self, i: int) -> float:
        return self.axes[i] if i < len(self.axes) else 0.0

    def button(self, i: int) -> float:
        return self.buttons[i] if i < len(self.buttons) else 0.0


def _finite(value: object, what: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{what} must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{what} is not finite ({v})")
    if not lo - 1e-6 <= v <= hi + 1e-6:
        raise InputError(f"{what} = {v} is outside [{lo}, {hi}]")
    return min(hi, max(lo, v))


def parse_frame(raw: object) -> PadFrame:
    """Validate one frame sent by gamepad.js (JSON text); raise :class:`InputError` naming the
    bad field. NaN (JSON has no NaN; gamepad.js sends ``null`` for it) is an error, not zero:
    a pad reporting garbage must not drive the robot."""
    if not isinstance(raw, str) or len(raw) > 8192:
        raise InputError("frame must be a JSON string of at most 8 KiB")
    try:
        d = json.loads(raw)
    except ValueError as exc:
        raise InputError(f"frame is not JSON: {exc}") from None
    if not isinstance(d, dict):
        raise InputError("frame must be a JSON object")
    t_ms = _finite(d.get("t_ms"), "t_ms", 0.0, 1e15)
    visible = d.get("visible", True)
    if not isinstance(visible, bool):
        raise InputError("visible must be true or false")
    keys_raw = d.get("keys", [])
    if not isinstance(keys_raw, list) or not all(isinstance(k, str) for k in keys_raw):
        raise InputError("keys must be a list of strings")
    keys = frozenset(k for k in keys_raw if k in ("w", "a", "s", "d"))
    hop, plots = d.get("hop", False), d.get("plots", True)
    if not isinstance(hop, bool) or not isinstance(plots, bool):
        raise InputError("hop and plots must be true or false")
    pad = d.get("pad")
    if pad is None:
        return PadFrame(t_ms, visible, None, keys=keys, hop=hop, plots=plots)
    if not isinstance(pad, dict):
        raise InputError("pad must be an object or null")
    pad_id = pad.get("id", "")
    axes, buttons = pad.get("axes", []), pad.get("buttons", [])
    if not isinstance(pad_id, str):
        raise InputError("pad.id must be a string")
    if not isinstance(axes, list) or len(axes) > MAX_AXES:
        raise InputError(f"pad.axes must be a list of at most {MAX_AXES} numbers")
    if not isinstance(buttons, list) or len(buttons) > MAX_BUTTONS:
        raise InputError(f"pad.buttons must be a list of at most {MAX_BUTTONS} numbers")
    ts = pad.get("ts")
    ts_ok = isinstance(ts, int | float) and not isinstance(ts, bool) and math.isfinite(ts)
    return PadFrame(
        t_ms,
        visible,
        pad_id[:200],
        tuple(_finite(a, f"pad.axes[{i}]", -1.0, 1.0) for i, a in enumerate(axes)),
        tuple(_finite(b, f"pad.buttons[{i}]", 0.0, 1.0) for i, b in enumerate(buttons)),
        keys,
        hop,
        plots,
        float(ts) if ts_ok else None,
    )


def shape_axis(value: float, deadzone: float, expo: float) -> float:
    """Stick value (-1..1) after the deadzone and the expo curve, -1..1.

    The deadzone is removed and the rest rescaled so the output starts at 0 at the deadzone's
    edge (no jump); expo blends in a cubic for fine control near centre.
    """
    mag = abs(value)
    if mag <= deadzone:
        return 0.0
    s = min(1.0, (mag - deadzone) / (1.0 - deadzone))
    out = (1.0 - expo) * s + expo * s**3
    return math.copysign(out, value)


@dataclass(frozen=True)
class DriveCommand:
    """What one browser's input asks for now."""

    vx: float
    """m/s."""
    vy: float
    """m/s."""
    vz: float
    """Takeoff vertical velocity, m/s."""
    yaw_rate: float
    """rad/s."""
    source: str
    """"pad" or "keyboard"."""


def command_from(
    frame: PadFrame, settings: PadSettings, limits: Limits, vz_nominal: float
) -> DriveCommand | None:
    """The command of one frame, or None when nothing may be commanded (no deadman held, no
    drive key held, or the page hidden)."""
    if not frame.visible:
        return None
    vz_nominal = min(limits.vz_max, max(limits.vz_min, vz_nominal))
    if frame.pad_id is not None and frame.button(BUTTON_DEADMAN) > PRESSED:
        dz, ex = settings.deadzone, settings.expo
        vx = -shape_axis(frame.axis(AXIS_VX), dz, ex) * settings.vx_max  # up is negative
        vy = -shape_axis(frame.axis(AXIS_VY), dz, ex) * settings.vy_max  # left is negative
        yaw = -shape_axis(frame.axis(AXIS_YAW), dz, ex) * settings.yaw_rate_max
        # Triggers move vz away from nominal toward the robot's limits (linear, no deadzone
        # beyond the trigger's own).
        vz = (
            vz_nominal
            + frame.button(BUTTON_RT) * (limits.vz_max - vz_nominal)
            - frame.button(BUTTON_LT) * (vz_nominal - limits.vz_min)
        )
        source = "pad"
    elif frame.keys & {"w", "s"} or (not limits.planar and frame.keys & {"a", "d"}):
        k = settings.keyboard_fraction
        vx = k * settings.vx_max * (("w" in frame.keys) - ("s" in frame.keys))
        vy = k * settings.vy_max * (("a" in frame.keys) - ("d" in frame.keys))
        yaw, vz, source = 0.0, vz_nominal, "keyboard"
    else:
        return None
    if limits.planar:
        vy = yaw = 0.0
    return DriveCommand(vx + 0.0, vy + 0.0, vz, yaw + 0.0, source)  # + 0.0: no -0.0


@dataclass
class HoldButton:
    """Fires once when a button has been held for ``hold_s``; re-arms on release."""

    hold_s: float
    _since_ms: float | None = None
    _fired: bool = False

    def update(self, pressed: bool, t_ms: float) -> bool:
        """True exactly once per press, when the hold time is reached."""
        if not pressed:
            self._since_ms, self._fired = None, False
            return False
        if self._since_ms is None or t_ms < self._since_ms:  # a clock step: restart
            self._since_ms = t_ms
        if not self._fired and t_ms - self._since_ms >= self.hold_s * 1000.0:
            self._fired = True
            return True
        return False


@dataclass
class PadInterpreter:
    """One browser's frames over time: the command they ask for and the held-button actions."""

    settings: PadSettings = field(default_factory=PadSettings)
    estop_hold: HoldButton = field(default_factory=lambda: HoldButton(ESTOP_HOLD_S))
    clear_hold: HoldButton = field(default_factory=lambda: HoldButton(CLEAR_HOLD_S))
    last: PadFrame | None = None

    def feed(
        self, frame: PadFrame, limits: Limits, vz_nominal: float
    ) -> tuple[DriveCommand | None, list[str]]:
        """The command of ``frame`` and the actions it triggers ("estop", "clear_estop",
        "hop")."""
        self.last = frame
        pad = frame.pad_id is not None
        actions = ["hop"] if frame.hop else []
        if self.estop_hold.update(pad and frame.button(BUTTON_B) > PRESSED, frame.t_ms):
            actions.append("estop")
        if self.clear_hold.update(pad and frame.button(BUTTON_START) > PRESSED, frame.t_ms):
            actions.append("clear_estop")
        return command_from(frame, self.settings, limits, vz_nominal), actions
