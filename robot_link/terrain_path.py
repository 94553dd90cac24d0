"""The scripted path of a moving terrain platform, shared by the simulator and the station.

One formula, two users: ``sim2d`` drives the platform's kinematic pymunk body with it and the
ground station animates the platform's node with it, so the drawn board is where the simulated
one is. Pure math, no dependencies.

The path (thesis Fig. 2.10: a board carried by hand, swaying back and forth and up and down)::

    dx(t) = amplitude_x * (sin(w t + phase_rad) - sin(phase_rad))
    dz(t) = amplitude_z * (sin(w t + phase_rad) - sin(phase_rad)),   w = 2 pi / period_s

an offset (m) from the platform's placement at t = 0 (so the geometry in the scenario is the
board's pose at t = 0 whatever the phase), along a straight segment, smooth at all orders.
``t`` is simulation time (s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["path_state", "platform_offset"]

_TWO_PI = 2.0 * math.pi


def path_state(
    amplitude_x: float, amplitude_z: float, period_s: float, phase_rad: float, t: float
) -> tuple[float, float, float, float]:
    """``(dx, dz, vx, vz)`` at time ``t`` (s): offset from the t = 0 placement (m) and its
    time derivative (m/s). Scalar math only: the simulator calls it every physics step."""
    w = _TWO_PI / period_s
    arg = w * t + phase_rad
    s0 = math.sin(phase_rad)
    s = math.sin(arg) - s0
    c = w * math.cos(arg)
    return amplitude_x * s, amplitude_z * s, amplitude_x * c, amplitude_z * c


def platform_offset(piece: Mapping[str, Any] | Any, t: float) -> tuple[float, float]:
    """``(dx, dz)`` (m) of a platform at time ``t`` (s) from its t = 0 placement.

    ``piece`` is a platform's geometry dict (as in ``hopper/{robot}/info``, keys
    ``amplitude_x``, ``amplitude_z``, ``period_s``, ``phase_rad``) or any object with those
    attributes (``sim2d.MovingPlatform``).
    """
    if isinstance(piece, Mapping):
        ax, az = float(piece["amplitude_x"]), float(piece["amplitude_z"])
        period, phase = float(piece["period_s"]), float(piece.get("phase_rad", 0.0))
    else:
        ax, az = piece.amplitude_x, piece.amplitude_z
        period, phase = piece.period_s, piece.phase_rad
    dx, dz, _, _ = path_state(ax, az, period, phase, t)
    return dx, dz
