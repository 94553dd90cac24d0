"""Planar (x-z) pymunk simulator of a Salto-1P-style monopedal hopping robot."""

from ._bench import bench_realtime_factor
from ._leg_physics import LegPhysics, leg_physics
from ._noise import normal_draws
from ._params import SimParams
from ._records import EstimateSample, HopRecord, Log, TruthSample
from ._robot import CT_CHASSIS, CT_FOOT, CT_GROUND, add_chassis, add_leg, add_tail, build_robot
from ._sensors import (
    REST_GRAVITY,
    SENSOR_MODELS,
    SensorParams,
    SensorReading,
    Sensors,
    quantise,
    sensor_model,
    use_sensor_model,
)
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
    "REST_GRAVITY",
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
    "normal_draws",
    "platform_offset",
    "quantise",
    "scenario_start_x",
    "sensor_model",
    "terrain_geometry",
    "use_sensor_model",
]
