"""On-board algorithms (firmware and brain layers): pure code, no I/O."""

from .raibert import (
    PHASE_FALLEN,
    PHASE_FLIGHT,
    PHASE_IDLE,
    PHASE_STANCE,
    ControllerInput,
    ControllerOutput,
    RaibertController,
    RaibertParams,
    clamp_command,
)

__all__ = [
    "PHASE_FALLEN",
    "PHASE_FLIGHT",
    "PHASE_IDLE",
    "PHASE_STANCE",
    "ControllerInput",
    "ControllerOutput",
    "RaibertController",
    "RaibertParams",
    "clamp_command",
]
