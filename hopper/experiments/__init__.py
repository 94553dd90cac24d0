"""Headless experiments that reproduce the thesis' figures from the simulator's truth.

Each experiment is a module with ``add_arguments(parser)`` and ``run(args) -> dict``; the
``hopper experiment NAME`` command prints progress lines and, last, one JSON object. Add an
experiment by adding a module and an entry to ``EXPERIMENTS``.
"""

from __future__ import annotations

from . import hop_in_place, random_walk

EXPERIMENTS = {
    "hop-in-place": hop_in_place,
    "random-walk": random_walk,
}
"""Experiment name -> module with ``add_arguments`` and ``run``."""

__all__ = ["EXPERIMENTS"]
