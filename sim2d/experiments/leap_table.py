"""``python -m sim2d.experiments.leap_table RESULT.json [COMMAND]``: the robot's leap table
(``onboard/_leap_envelope_table.py``) from the JSON of a ``hopper experiment
leap-envelope --seeds A-B --json`` run (its last line); COMMAND is written into the table as
the command that produced it."""

from __future__ import annotations

import json
import sys

__all__ = ["table_module"]


def table_module(result: dict, command: str) -> str:
    """The robot's envelope table (a Python module's text) from a ``--seeds`` result: per
    cell, how many seeds landed."""
    per_seed = result["per_seed"]
    d, h = per_seed[0]["distances_m"], per_seed[0]["heights_m"]
    counts = [sum(r["landed"][k] for r in per_seed) for k in range(len(d) * len(h))]
    rows = "\n".join(
        "    (" + ", ".join(f"{c}" for c in counts[j * len(d) : (j + 1) * len(d)]) + "),"
        for j in range(len(h))
    )
    seeds = result["seeds"]
    n = len(per_seed)
    return f'''"""The leap envelope: how many of {n} leaps landed balanced and kept hopping, per
horizontal distance (foot to target) and height change. Measured, not written by hand:

    {command}

(seeds {seeds[0]}-{seeds[-1]}; :mod:`sim2d.experiments.leap_envelope` says what a landing is).
Read by :mod:`onboard.leap_envelope`; docs/experiments.md shows it as a table.
"""

DISTANCES_M = {tuple(d)!r}
"""Horizontal distance from the foot to the target, m (columns)."""
HEIGHTS_M = {tuple(h)!r}
"""Target height above the foot, m (rows)."""
TRIALS = {len(per_seed)}
"""Leaps per cell (one per seed)."""
LANDED = (
{rows}
)
"""LANDED[height][distance]: leaps that landed balanced, of TRIALS."""
'''


def _main(argv: list[str]) -> int:
    """``python -m sim2d.experiments.leap_table RESULT.json [COMMAND]``: print the table
    module for a ``--seeds`` run's JSON (its last line)."""
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        result = json.loads(f.read().strip().splitlines()[-1])
    command = argv[1] if len(argv) > 1 else "hopper experiment leap-envelope --json"
    sys.stdout.write(table_module(result, command))
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
