"""The gait phase: the one definition, used on board, in the simulator and on the wire."""

from __future__ import annotations

import enum


class Phase(enum.IntEnum):
    """Gait phase as the robot's estimator sees it (RobotState.phase carries its value)."""

    IDLE = 0
    """Not hopping: e-stopped, or waiting after e-stop for the spring to show a load."""
    FLIGHT = 1
    STANCE = 2
    FALLEN = 3
    """Tipped past the e-stop angle: actuators off until picked up."""

    @property
    def label(self) -> str:
        """Lower-case name, as records, reports and the flight log's JSON write it."""
        return self.name.lower()
