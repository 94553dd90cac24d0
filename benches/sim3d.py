"""``hopper bench sim --model salto3d``: the 3D simulator's closed loop against MuJoCo stepping
the same model alone, in the same run (each number beside its same-run floor)."""

from __future__ import annotations

import time

from benches.core import _best_factors


class _TimedSteps:
    """The ``mujoco`` module with its ``mj_step`` timed (the seconds spent inside it)."""

    def __init__(self, mujoco) -> None:
        self._mujoco = mujoco
        self.seconds = 0.0

    def __getattr__(self, name: str):
        return getattr(self._mujoco, name)

    def mj_step(self, m, d) -> None:
        t0 = time.perf_counter()
        self._mujoco.mj_step(m, d)
        self.seconds += time.perf_counter() - t0


def bench_sim3d(seconds: float, *, repeat: int = 3) -> dict[str, float]:
    """Real-time factors of the 3D robot (``sim3d``): the closed loop (MuJoCo at 2 kHz with the
    planar leg and motor model each step, the 3D onboard stack at 1 kHz on the 3-axis sensors:
    the planar firmware and brain inside, roll and yaw on the thrusters), by the wall clock
    and in this process's CPU time; the same physics with the controller's commands frozen
    (no 1 kHz tick); MuJoCo's ``mj_step`` alone on the same model from a Python loop (one
    call a step: the floor), and ``mj_step(m, d, nstep)`` (one call for the whole run:
    MuJoCo's own speed). The floor's
    robot has no leg force, motor or thrust: it folds up and lies on the floor (its chassis
    box in contact), so ``mujoco_share`` also says what share of the closed loop's own wall
    time its ``mj_step`` calls take (timed one by one in one more run). Raises
    ``sim3d.MujocoMissing`` without MuJoCo."""
    from dataclasses import replace

    from sim3d import Sim3dParams, Simulation3d, require_mujoco

    mujoco = require_mujoco()

    def loop(sim):
        sim.step(0.5)  # past the first touchdown
        return lambda: sim.step(seconds)

    p = Sim3dParams()
    closed = Simulation3d(p, seed=0)
    frozen = Simulation3d(replace(p, planar=replace(p.planar, control_every=10**9)), seed=0)
    bare = Simulation3d(p, seed=0)
    bare.step(0.5)
    m, d = bare.model, bare.data
    d.qfrc_applied[:] = 0.0  # MuJoCo alone: no leg force, no motor, no thrust
    d.ctrl[:] = 0.0
    n = round(seconds / p.planar.dt)
    step = mujoco.mj_step

    def mujoco_alone() -> None:
        for _ in range(n):
            step(m, d)

    def mujoco_nstep() -> None:
        step(m, d, nstep=n)

    f = _best_factors(
        {
            "closed_loop": loop(closed),
            "physics": loop(frozen),
            "mujoco": mujoco_alone,
            "mujoco_nstep": mujoco_nstep,
        },
        seconds,
        repeat,
    )
    timed = Simulation3d(p, seed=0)
    timed.step(0.5)
    clock = _TimedSteps(mujoco)
    timed._mj = clock
    w0 = time.perf_counter()
    timed.step(seconds)
    share = clock.seconds / (time.perf_counter() - w0)
    return {
        "realtime_factor": f["closed_loop"][0],
        "cpu_realtime_factor": f["closed_loop"][1],
        "physics_realtime_factor": f["physics"][1],
        "floor_realtime_factor": f["mujoco"][0],
        "cpu_floor_realtime_factor": f["mujoco"][1],
        "ratio": f["closed_loop"][0] / f["mujoco"][0],
        "mujoco_nstep_realtime_factor": f["mujoco_nstep"][1],
        "mujoco_share": share,
    }
