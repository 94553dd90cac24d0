"""The compiled physics loop (sim2d/_physics_loop.c) against the Python one: the same seed
gives the same trajectory, bit for bit, and a machine without a compiler still simulates."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from onboard import OnboardController
from onboard.raibert import RaibertController
from sim2d import SimParams, Simulation


def _run(loop: str, scenario: str, onboard: bool) -> tuple[dict, list, object]:
    sim = Simulation(
        scenario=scenario,
        seed=7,
        controller=OnboardController() if onboard else None,
        physics_loop=loop,
    )
    assert sim.physics_loop == loop
    log = sim.start_log(1000.0)
    sim.set_command(0.6, 3.0)
    sim.step(2.0)
    sim.push(dvx=-0.3)  # a disturbance mid-run, and a stretch without the log
    sim.stop_log()
    sim.step(1.0)
    sim.set_estop(True)  # the limp leg's branch, and the bounces that follow
    sim.step(1.0)
    return log.truth(), sim.pop_hop_records(), sim.truth()


@pytest.mark.parametrize(
    ("scenario", "onboard"),
    [("flat", True), ("moving-platform", False), ("chair-desk", True)],
)
def test_the_compiled_and_the_python_loop_give_the_same_trajectory(scenario, onboard):
    c_log, c_hops, c_end = _run("c", scenario, onboard)
    py_log, py_hops, py_end = _run("python", scenario, onboard)
    assert len(c_hops) >= 3, "the run should hop"
    assert c_end == py_end  # every field, exactly
    for name, column in py_log.items():
        assert np.array_equal(c_log[name], column, equal_nan=True), name
    assert len(c_hops) == len(py_hops)
    for a, b in zip(c_hops, py_hops, strict=True):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            both_nan = isinstance(x, float) and math.isnan(x) and math.isnan(y)
            assert both_nan or x == y, (a.hop, f.name, x, y)


def test_an_unknown_loop_name_is_refused():
    with pytest.raises(ValueError, match="physics loop must be one of auto, c, python"):
        Simulation(physics_loop="fortran")


_NO_COMPILER = """
import warnings
from sim2d import Simulation
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    sim = Simulation(seed=0)
sim.step(1.0)
print(sim.physics_loop, sim.hop_count)
print(*[str(w.message) for w in caught], sep="\\n")
try:
    Simulation(seed=0, physics_loop="c")
except RuntimeError as e:
    print("refused:", e)
"""


def test_without_a_compiler_the_simulator_says_so_and_runs_the_python_loop(tmp_path):
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"), HOPPER_CACHE_DIR=str(tmp_path))
    env.pop("HOPPER_PHYSICS_LOOP", None)
    out = subprocess.run(
        [sys.executable, "-c", _NO_COMPILER],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout.splitlines()
    loop, hops = out[0].split()
    assert loop == "python"
    assert int(hops) >= 2  # it hops all the same
    assert "the compiled physics loop cannot be built" in out[1]
    assert "runs its Python loop" in out[1]
    assert out[-1].startswith("refused: the compiled physics loop cannot be built")


class _FailsOnce(RaibertController):
    """The reference controller, raising once on its 300th tick (a bug in a controller)."""

    def __init__(self) -> None:
        super().__init__(SimParams().controller_params())
        self.ticks = 0

    def step(self, inp):
        self.ticks += 1
        if self.ticks == 300:
            raise RuntimeError("controller bug")
        return super().step(inp)


def _run_through_a_failing_tick(loop: str) -> tuple[object, int]:
    sim = Simulation(seed=2, controller=_FailsOnce(), physics_loop=loop)
    with pytest.raises(RuntimeError, match="controller bug"):
        sim.step(1.0)
    t_fail = sim.t
    sim.step(1.0)  # the failed tick's step runs again, with its state read again
    return sim.truth(), round(t_fail / sim.params.dt)


def test_a_tick_that_raises_leaves_both_loops_where_the_python_loop_stops():
    c_end, c_step = _run_through_a_failing_tick("c")
    py_end, py_step = _run_through_a_failing_tick("python")
    assert c_step == py_step == 2 * 299  # stopped before the step of the 300th tick
    assert c_end == py_end
