"""Planar (x-z) pymunk simulator of a Salto-1P-style monopedal hopping robot."""

from ._bench import bench_realtime_factor
from ._leg_physics import LegPhysics, leg_physics
from ._params import SimParams
from ._records import EstimateSample, HopRecord, Log, TruthSample
from ._robot import CT_CHASSIS, CT_FOOT, CT_GROUND, add_chassis, add_leg, add_tail, build_robot
from ._sensors import SENSOR_MODELS, SensorParams, SensorReading, Sensors
from ._simulation import Simulation
from ._terrain import (
    SCENARIOS,
    TERRAIN_CATEGORY,
    Box,
    Foam,
    Ground,
    MovingPlatform,
    Scenario,
    Target,
    Terrain,
    build_terrain,
    platform_offset,
    scenario_start_x,
    terrain_geometry,
)

__all__ = [
    "CT_CHASSIS",
    "SENSOR_MODELS",
    "CT_FOOT",
    "CT_GROUND",
    "SCENARIOS",
    "TERRAIN_CATEGORY",
    "Box",
    "EstimateSample",
    "Foam",
    "Ground",
    "HopRecord",
    "LegPhysics",
    "Log",
    "MovingPlatform",
    "Scenario",
    "SensorParams",
    "SensorReading",
    "Sensors",
    "SimParams",
    "Simulation",
    "Target",
    "Terrain",
    "TruthSample",
    "add_chassis",
    "add_leg",
    "add_tail",
    "bench_realtime_factor",
    "build_robot",
    "build_terrain",
    "leg_physics",
    "platform_offset",
    "scenario_start_x",
    "terrain_geometry",
]
