"""Placeholder: replaced by the measured table."""

DISTANCES_M = (0.0, 1.0)
HEIGHTS_M = (0.0, 1.0)
TRIALS = 1
LANDED = ((1, 1), (1, 1))
