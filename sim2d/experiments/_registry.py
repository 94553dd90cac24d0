"""The experiments by name, and running one with its sensor model: shared by the package's
entry points and the ``--seeds`` workers (which import this, not the package, so that the
package and the workers do not import each other)."""

from __future__ import annotations

from . import (
    _common,
    chair_desk,
    dead_reckoning,
    foam,
    hop_in_place,
    landing_limits,
    leap_envelope,
    leaping,
    moving_platform,
    pitch_disturbance,
    random_walk,
    step_teleop,
    watchdog_landing,
)
from ._options import DEFAULT_ESTIMATOR, DEFAULT_SENSORS, ExperimentOptions

ENTRIES = {
    "hop-in-place": hop_in_place,
    "random-walk": random_walk,
    "pitch-disturbance": pitch_disturbance,
    "dead-reckoning": dead_reckoning,
    "chair-desk": chair_desk,
    "moving-platform": moving_platform,
    "foam": foam,
    "step-teleop": step_teleop,
    "landing-limits": landing_limits,
    "leap-precision": leaping.precision,
    "leap-targets": leaping.targets,
    "leap-grid": leaping.grid,
    "leap-envelope": leap_envelope.envelope,
    "watchdog-landing": watchdog_landing,
}
"""Experiment name -> module (or Experiment) with ``add_arguments``, ``Options`` and ``run``."""


def run_with_sensors(entry, options: ExperimentOptions) -> dict:
    """ENTRY's run on OPTIONS (its ``Options``) with the sensor model ``options.sensors``, the
    estimation ``options.estimation`` (None: the entry's own ``ESTIMATION``) and the
    estimator ``options.estimator``; the result says which of each ran ("estimation" and
    "estimator" are None for an entry without the onboard stack). ValueError when
    ``--estimation`` is asked of such an entry."""
    from sim2d._sensors import use_sensor_model

    model = options.sensors or DEFAULT_SENSORS
    own = getattr(entry, "ESTIMATION", None)
    asked = options.estimation
    if own is None and asked is not None:
        raise _common.OptionError(
            f"--estimation {asked} does not apply: this experiment runs the truth-fed "
            "reference controller, not the onboard stack"
        )
    use_sensor_model(model)
    try:
        result = entry.run(options)
    finally:
        use_sensor_model("ideal")
    result["sensors"] = model
    result.setdefault("estimation", asked or own)  # unless the run says (hop-in-place 3D)
    fixed = getattr(entry, "ESTIMATOR", None)  # an entry whose robot has its own (the emulator's)
    asked_est = options.estimator or DEFAULT_ESTIMATOR
    result.setdefault("estimator", fixed or (asked_est if own else None))
    return result
