"""3D (roll, pitch, yaw) MuJoCo simulator of the Salto-1P, beside the planar ``sim2d``: the
model, its 3-axis sensors (``Sensors3d``) and the 3D onboard stack in the loop
(``SagittalController3d``: ``onboard.OnboardController3d`` on the robot's own sensors).

Needs MuJoCo (``pip install -e '.[sim3d]'``); importing this package does not, building a
model or a simulation does (:class:`MujocoMissing` says what to install).
"""

from ._control import (
    Controller3d,
    Input3d,
    Output3d,
    SagittalController3d,
    ThrusterPd,
    ThrusterPdParams,
    euler_zxy,
)
from ._model import build_model, model_xml
from ._mujoco import MISSING_MUJOCO, MujocoMissing, require_mujoco
from ._params import GRAM_FORCE, Sim3dParams
from ._sensors import SensorReading3d, Sensors3d
from ._simulation import Simulation3d, Truth3d

__all__ = [
    "GRAM_FORCE",
    "MISSING_MUJOCO",
    "Controller3d",
    "Input3d",
    "MujocoMissing",
    "Output3d",
    "SagittalController3d",
    "SensorReading3d",
    "Sensors3d",
    "Sim3dParams",
    "Simulation3d",
    "ThrusterPd",
    "ThrusterPdParams",
    "Truth3d",
    "build_model",
    "euler_zxy",
    "model_xml",
    "require_mujoco",
]
