"""groundstation: the operator's web page (viser) for one hopping robot."""

from groundstation._link import LinkStatus, RobotLink
from groundstation._malloc import return_freed_memory
from groundstation._memtrace import ENV as MEMTRACE_ENV
from groundstation._scene import RobotPose, RobotScene
from groundstation._trace import ENV as TRACE_ENV
from groundstation.app import GroundStation

__all__ = [
    "MEMTRACE_ENV",
    "TRACE_ENV",
    "GroundStation",
    "LinkStatus",
    "RobotLink",
    "RobotPose",
    "RobotScene",
    "return_freed_memory",
]
