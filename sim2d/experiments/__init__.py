"""Headless experiments that reproduce the thesis' figures from the simulator's truth.

Each experiment is a module with ``add_arguments(parser)``, its typed ``Options`` (a frozen
dataclass, :class:`ExperimentOptions` and its own fields) and ``run(options) -> dict``; the
``hopper experiment NAME`` command builds the options from its flags (:meth:`options`) and
prints progress lines and, last, one JSON object. Add an
experiment by adding a module and an entry to ``EXPERIMENTS``. Every entry also takes
``--seeds A-B [--jobs N]`` (statistics over seeds, :mod:`._seeds`).
"""

from __future__ import annotations

import argparse
import os
import re

from onboard.estimator import ESTIMATORS

from . import summary
from ._common import ESTIMATIONS, OptionError, make_controller
from ._options import (
    DEFAULT_ESTIMATOR,
    DEFAULT_SENSORS,
    ExperimentOptions,
    flags_without_a_field,
    options_from,
)
from ._registry import ENTRIES, run_with_sensors
from ._seeds import parse_seed_range, run_seeds


class _Seeded:
    """An EXPERIMENTS entry that runs once (``--seed``) or over seeds (``--seeds``)."""

    def __init__(self, name: str, entry) -> None:
        self.name = name
        self.entry = entry
        self.__doc__ = entry.__doc__
        self.add_arguments = entry.add_arguments
        self.Options: type[ExperimentOptions] = entry.Options

    def options(self, flags: argparse.Namespace) -> ExperimentOptions:
        """The typed options of the parsed FLAGS."""
        return options_from(self.Options, flags)

    def run(self, options: ExperimentOptions) -> dict:
        """Once (``options.seeds`` None), or over seeds: then the result is always one JSON
        object (``per_seed`` and ``summary``)."""
        if options.seeds is None:
            return run_with_sensors(self.entry, options)
        return run_seeds(self.name, options)


EXPERIMENTS = {name: _Seeded(name, entry) for name, entry in ENTRIES.items()}
"""Experiment name -> entry with ``add_arguments`` and ``run`` (once, or over seeds)."""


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
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    seeds.add_argument(
        "--seeds",
        type=parse_seed_range,
        metavar="A-B",
        help="run seeds A to B (inclusive) in parallel; last line: per_seed and summary",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help=f"worker processes with --seeds (default: one per core, {os.cpu_count()})",
    )
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    parser.add_argument(
        "--sensors",
        choices=("realistic", "ideal"),
        default=DEFAULT_SENSORS,
        help="sensor model: realistic (datasheet imperfections, drawn from the seed) or ideal "
        f"(noise, bias, quantisation only); default {DEFAULT_SENSORS}",
    )
    parser.add_argument(
        "--estimation",
        choices=ESTIMATIONS,
        default=None,
        help="state from the robot's own sensors (onboard, ch. 3) or motion capture (mocap, "
        "ch. 2); default: the experiment's own, as the thesis ran it",
    )
    parser.add_argument(
        "--estimator",
        choices=tuple(ESTIMATORS),
        default=DEFAULT_ESTIMATOR,
        help="onboard estimator: ours (SHOVE with the larger gain and the gyro bias integral) "
        f"or thesis (SHOVE as published, section 3.2); default {DEFAULT_ESTIMATOR}",
    )
    EXPERIMENTS[name].add_arguments(parser)


def parse_experiment_args(name: str, argv: list[str]) -> ExperimentOptions:
    """ARGV parsed as ``hopper experiment NAME`` would parse it: its typed options."""
    parser = argparse.ArgumentParser(prog=f"hopper experiment {name}")
    add_experiment_arguments(parser, name)
    return EXPERIMENTS[name].options(parser.parse_args(argv))


# ``all --seeds`` runs each row's experiment over the seeds itself (summary.run)
EXPERIMENTS["all"] = summary.table_experiment(dict(EXPERIMENTS), parse_experiment_args)

__all__ = [
    "DEFAULT_ESTIMATOR",
    "DEFAULT_SENSORS",
    "EXPERIMENTS",
    "ExperimentOptions",
    "OptionError",
    "add_experiment_arguments",
    "flags_without_a_field",
    "help_line",
    "make_controller",
    "parse_experiment_args",
]
