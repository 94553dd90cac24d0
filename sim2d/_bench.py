"""Headless speed benchmark of the closed-loop simulation (no timing assertions anywhere)."""

from __future__ import annotations

import time

__all__ = ["bench_realtime_factor"]


def bench_realtime_factor(seconds: float = 10.0, vx: float = 0.0, vz: float = 3.0) -> float:
    """Run ``seconds`` of simulated hopping and return sim-seconds per wall-second."""
    from ._simulation import Simulation

    sim = Simulation(seed=0)
    sim.set_command(vx, vz)
    sim.step(0.01)  # warm up
    t0 = time.perf_counter()
    sim.step(seconds)
    wall = time.perf_counter() - t0
    return seconds / wall if wall > 0 else float("inf")
