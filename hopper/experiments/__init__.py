"""Headless experiments that reproduce the thesis' figures from the simulator's truth.

Each experiment is a module with ``add_arguments(parser)`` and ``run(args) -> dict``; the
``hopper experiment NAME`` command prints progress lines and, last, one JSON object. Add an
experiment by adding a module and an entry to ``EXPERIMENTS``.
"""

from __future__ import annotations

from . import (
    chair_desk,
    dead_reckoning,
    foam,
    hop_in_place,
    landing_limits,
    leaping,
    moving_platform,
    pitch_disturbance,
    random_walk,
    step_teleop,
    summary,
)

EXPERIMENTS = {
    "hop-in-place": hop_in_place,
    "random-walk": random_walk,
    "pitch-disturbance": pitch_disturbance,
    "dead-reckoning": dead_reckoning,
    "chair-desk": chair_desk,
    "moving-platform": moving_platform,
    "foam": foam,
    "step-teleop": step_teleop,
    "landing-limits": landing_limits,
    "leap-precision": leaping.precision,
    "leap-targets": leaping.targets,
    "leap-grid": leaping.grid,
    "all": summary,
}
"""Experiment name -> module with ``add_arguments`` and ``run``."""

__all__ = ["EXPERIMENTS"]
