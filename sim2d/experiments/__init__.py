"""Headless experiments that reproduce the thesis' figures from the simulator's truth.

Each experiment is a module with ``add_arguments(parser)`` and ``run(args) -> dict``; the
``hopper experiment NAME`` command prints progress lines and, last, one JSON object. Add an
experiment by adding a module and an entry to ``EXPERIMENTS``.
"""

from __future__ import annotations

import argparse
import re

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
}
"""Experiment name -> module (or Experiment) with ``add_arguments`` and ``run``."""


def help_line(name: str) -> str:
    """The one-sentence help of experiment NAME, from its docstring, as plain text."""
    doc = (EXPERIMENTS[name].__doc__ or name).strip().split("\n\n")[0]
    text = " ".join(doc.split())
    if text.startswith("``hopper experiment") and "``: " in text:
        text = text.split("``: ", 1)[1]  # the command's name: argparse shows it already
    if text.startswith(f"{name}: "):
        text = text[len(name) + 2 :]
    text = text.replace("``", "")
    sentence = re.split(r"\.\s+(?=[A-Z])", text, maxsplit=1)[0].rstrip(".")
    return sentence[:1].upper() + sentence[1:]


def add_experiment_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    """The options of ``hopper experiment NAME``: the shared ones, then the experiment's."""
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    EXPERIMENTS[name].add_arguments(parser)


def parse_experiment_args(name: str, argv: list[str]) -> argparse.Namespace:
    """ARGV parsed as ``hopper experiment NAME`` would parse it."""
    parser = argparse.ArgumentParser(prog=f"hopper experiment {name}")
    add_experiment_arguments(parser, name)
    args = parser.parse_args(argv)
    args.experiment = name
    return args


EXPERIMENTS["all"] = summary.table_experiment(dict(EXPERIMENTS), parse_experiment_args)

__all__ = ["EXPERIMENTS", "add_experiment_arguments", "help_line", "parse_experiment_args"]
