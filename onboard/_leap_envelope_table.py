"""The leap envelope: how many of 6 leaps landed balanced and kept hopping, per
horizontal distance (foot to target) and height change. Measured, not written by hand:

    hopper experiment leap-envelope --seeds 0-5 --jobs 3 --json > RESULT.json
    python -m sim2d.experiments.leap_table RESULT.json

(seeds 0-5; :mod:`sim2d.experiments.leap_envelope` says what a landing is).
Read by :mod:`onboard.leap_envelope`; docs/experiments.md shows it as a table.
"""

DISTANCES_M = (-0.6, -0.4, -0.2, 0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
"""Horizontal distance from the foot to the target, m (columns)."""
HEIGHTS_M = (-0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8)
"""Target height above the foot, m (rows)."""
TRIALS = 6
"""Leaps per cell (one per seed)."""
LANDED = (
    (6, 6, 6, 0, 6, 6, 6, 6, 6, 6, 0),
    (6, 6, 6, 0, 6, 6, 6, 6, 6, 6, 0),
    (0, 6, 6, 6, 6, 6, 6, 6, 6, 6, 0),
    (0, 0, 0, 0, 6, 6, 6, 6, 6, 0, 0),
    (0, 0, 0, 0, 6, 6, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, 6, 6, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, 6, 0, 0, 0, 0, 0, 0),
)
"""LANDED[height][distance]: leaps that landed balanced, of TRIALS."""
