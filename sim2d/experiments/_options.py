"""The typed options of ``hopper experiment NAME``: what every experiment takes
(:class:`ExperimentOptions`), each experiment's own fields on a subclass (its module's
``Options``), built from the command line's flags by :func:`options_from` at the command's
edge, so that no ``argparse.Namespace`` reaches an experiment."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from typing import TypeVar

__all__ = [
    "DEFAULT_ESTIMATOR",
    "DEFAULT_SENSORS",
    "ExperimentOptions",
    "flags_without_a_field",
    "options_from",
]

DEFAULT_ESTIMATOR = "ours"
"""``--estimator`` default: ours (``onboard.estimator``)."""

DEFAULT_SENSORS = "realistic"
"""``--sensors`` default: the realistic model, calibrated on Fig. 3.7 with the thesis'
estimator (docs/experiments.md, "Sensor models"); "ideal" keeps the clean sensors."""


@dataclass(frozen=True, kw_only=True)
class ExperimentOptions:
    """The options every experiment takes."""

    seed: int = 0
    """Random seed of the one run (``--seed``)."""
    seeds: tuple[int, ...] | None = None
    """``--seeds A-B``: run once per seed in worker processes; None: the one ``seed``."""
    jobs: int | None = None
    """Worker processes with ``seeds`` (None: one per core)."""
    json: bool = False
    """The last line printed is one JSON object."""
    sensors: str = DEFAULT_SENSORS
    """Sensor model: "realistic" or "ideal"."""
    estimation: str | None = None
    """"onboard" or "mocap"; None: the experiment's own (its ``ESTIMATION``)."""
    estimator: str = DEFAULT_ESTIMATOR
    """Onboard estimator: "ours" or "thesis"."""


Options = TypeVar("Options", bound=ExperimentOptions)


def options_from(cls: type[Options], namespace: argparse.Namespace | dict) -> Options:
    """CLS built from the parsed flags (a Namespace, or its ``vars``): each field from the
    flag of its name when given, lists as tuples; flags of no field are left out."""
    given = vars(namespace) if isinstance(namespace, argparse.Namespace) else namespace
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in given:
            value = given[f.name]
            values[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**values)


def flags_without_a_field(parser: argparse.ArgumentParser, cls: type) -> list[str]:
    """The flags of PARSER whose value no field of CLS takes (a flag that would do nothing)."""
    names = {f.name for f in dataclasses.fields(cls)}
    skip = {"help", "experiment"}
    return [
        a.option_strings[0] if a.option_strings else a.dest
        for a in parser._actions
        if a.dest not in names and a.dest not in skip
    ]
