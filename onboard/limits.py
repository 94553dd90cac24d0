"""The robot's command limits: one definition, read by the brain, the reference controller,
the robot side's supervisor (which clamps and reports the clamp), the robot's ``info`` and,
through it, the station's sliders and foothold planner."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["COMMAND_LIMITS", "CommandLimits"]


@dataclass(frozen=True, kw_only=True)
class CommandLimits:
    """What a liftoff velocity command may ask (SI); beyond it a command is clamped."""

    vx_max: float = field(
        default=1.5, metadata={"unit": "m/s", "doc": "largest commanded liftoff |vx|"}
    )
    vz_min: float = field(
        default=1.9,
        metadata={"unit": "m/s", "doc": "smallest takeoff vz (thesis 4.3: push-off 1.9-4.4 m/s)"},
    )
    vz_max: float = field(
        default=4.4,
        metadata={"unit": "m/s", "doc": "largest takeoff vz (the DFPHC grid reaches -4.4 m/s)"},
    )


COMMAND_LIMITS = CommandLimits()
"""The defaults: every parameter set that holds limits starts from these."""
