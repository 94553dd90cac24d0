"""Planar (x-z) pymunk simulator of a Salto-1P-style monopedal hopping robot."""

from ._bench import bench_realtime_factor
from ._robot import CT_CHASSIS, CT_FOOT, CT_GROUND, add_chassis, add_leg, add_tail, build_robot
from ._simulation import EstimateSample, HopRecord, SimParams, Simulation, TruthSample
from ._terrain import SCENARIOS, Box, Ground, build_terrain, terrain_geometry

__all__ = [
    "CT_CHASSIS",
    "CT_FOOT",
    "CT_GROUND",
    "SCENARIOS",
    "Box",
    "EstimateSample",
    "Ground",
    "HopRecord",
    "SimParams",
    "Simulation",
    "TruthSample",
    "add_chassis",
    "add_leg",
    "add_tail",
    "bench_realtime_factor",
    "build_robot",
    "build_terrain",
    "terrain_geometry",
]
