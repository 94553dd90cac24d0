"""On-board algorithms (firmware and brain layers): pure code, no I/O.

* :class:`OnboardController` (``firmware.py``): the onboard stack, sensors in, actuators out,
  with the :class:`Brain` (``brain.py``: planner, DFPHC or Raibert, SHOVE, footholds) inside;
  :class:`OnboardController3d` (``firmware3d.py``): the 3D robot's, the planar one inside with
  roll and yaw on the thrusters (``thrusters.py``) around it.
* ``attitude.py``, ``observer.py``, ``shove.py``, ``dfphc.py``, ``leg_model.py``: one algorithm
  each, named after the thesis' equations.
* :class:`RaibertController` (``raibert.py``): the truth-fed reference controller the simulator
  uses by default for its fidelity figures.
"""

from .brain import Brain, BrainParams, Target, horizontal_speed_limit
from .dfphc import DfphcModel, flight_time, load_default_model, planned_takeoff_velocity
from .firmware import FirmwareParams, HopInfo, OnboardController, plan_leap
from .firmware3d import Firmware3dParams, OnboardController3d
from .phase import Phase
from .raibert import (
    ControllerInput,
    ControllerOutput,
    RaibertController,
    RaibertParams,
    clamp_command,
)
from .shove import ShoveParams, pitch_correction

__all__ = [
    "Brain",
    "BrainParams",
    "ControllerInput",
    "ControllerOutput",
    "DfphcModel",
    "Firmware3dParams",
    "FirmwareParams",
    "HopInfo",
    "OnboardController",
    "OnboardController3d",
    "Phase",
    "RaibertController",
    "RaibertParams",
    "ShoveParams",
    "Target",
    "clamp_command",
    "flight_time",
    "horizontal_speed_limit",
    "load_default_model",
    "pitch_correction",
    "plan_leap",
    "planned_takeoff_velocity",
]
