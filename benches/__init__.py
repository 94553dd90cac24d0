"""``hopper bench``: speed numbers against a baseline measured in the same run.

* ``sim``: the headless closed loop (physics 2 kHz, firmware 1 kHz with sensors and the
  controller) vs pymunk stepping the same world alone (the floor), as multiples of real time
  on one core, and their ratio; ``--model salto3d``: the 3D robot (``sim3d.py``) vs MuJoCo
  stepping the same model alone;
* ``codec``: encode + decode of one RobotState;
* ``zenoh``: command latency between two sessions over loopback TCP (the station -> robot
  path) vs the same put delivered within one session (the Zenoh floor);
* ``station`` (only when asked: it drives headless Chromium): the station's CPU share at full
  telemetry with 1 and 3 browsers, bytes/s per browser, gamepad-to-robot latency;
* ``link`` (only when asked): the XBee line at each rate, adapter and emulator over a pty;
* ``record`` (only when asked): the flight recorder's sustained rate against the live rate;
* ``safety`` (only when asked): E-stop press to the robot's Ack on loopback, through a TLS
  router, over the radio with frame loss and under a lease flood, against the idle figure;
* ``params`` (only when asked): a live parameter's set answered and applied, hopping and
  standing, against the lease heartbeat's round trip;
* ``soak`` (only when asked; ``hopper bench soak``): the demo driven for minutes.
"""

from __future__ import annotations

from benches.core import bench_codec, bench_sim, bench_zenoh


def run_benches(what: str, *, seconds: float, port: int, model: str = "planar") -> dict[str, float]:
    """The numbers of bench WHAT ("all", "sim", "codec", "zenoh", "station" or "link"); the
    sim bench of MODEL ("planar" or "salto3d": ``sim3d.MujocoMissing`` without MuJoCo)."""
    results: dict[str, float] = {}
    if what in ("all", "sim") and model == "salto3d":
        from benches.sim3d import bench_sim3d

        results |= bench_sim3d(seconds)
    elif what in ("all", "sim"):
        results |= bench_sim(seconds)
    if what in ("all", "codec"):
        results |= bench_codec()
    if what in ("all", "zenoh"):
        results |= bench_zenoh(port=port)
    if what == "station":  # not in "all": it needs Chromium and takes ~40 s
        from benches.station import bench_station

        results |= bench_station(min(seconds, 5.0))
    if what == "link":  # not in "all": two processes per line rate, ~20 s
        from benches.link import bench_link

        results |= bench_link(min(seconds, 4.0))
    if what == "safety":  # not in "all": six robot sides in turn, ~2 min
        from benches.safety import bench_safety

        results |= bench_safety()
    if what == "params":  # not in "all": one robot side, ~30 s
        from benches.params import bench_params

        results |= bench_params()
    if what == "record":  # not in "all": a demo for the live rate, then the sustained rate
        from benches.record import bench_record

        results |= bench_record()
    return results


__all__ = ["bench_codec", "bench_sim", "bench_zenoh", "run_benches"]
