"""Shared pieces of the experiments: building a simulated robot with the onboard stack, and
following footholds while counting falls."""

from __future__ import annotations

import argparse
import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field

from ._options import DEFAULT_ESTIMATOR, ExperimentOptions, options_from


class Experiment:
    """An experiment entry: a help line, its arguments, its typed options, its run (as a
    module provides them: ``add_arguments``, ``Options``, ``run``)."""

    def __init__(
        self,
        doc: str,
        add_arguments: Callable[[argparse.ArgumentParser], None],
        run: Callable[[ExperimentOptions], dict],
        *,
        options: type[ExperimentOptions] = ExperimentOptions,
        estimation: str | None = None,
    ) -> None:
        self.__doc__ = doc
        self.add_arguments = add_arguments
        self.run = run
        self.Options = options
        """The options its run takes (built from the flags by ``options_from``)."""
        self.ESTIMATION = estimation
        """Where the state comes from unless ``--estimation`` says, as an experiment module's
        ``ESTIMATION`` (None: no onboard stack, the option does not apply)."""

    def options(self, flags: argparse.Namespace) -> ExperimentOptions:
        """The typed options of the parsed FLAGS."""
        return options_from(self.Options, flags)


class OptionError(ValueError):
    """An experiment option that does not apply (``hopper experiment`` prints it in one
    line and exits 2, as argparse does)."""


ESTIMATIONS = ("onboard", "mocap")
"""``--estimation``: the robot's own sensors (chapter 3) or motion capture (chapter 2)."""


def stack_options(options: ExperimentOptions, estimation: str) -> dict:
    """``estimation`` and ``estimator`` for :func:`make_sim` from OPTIONS' ``estimation``
    (None: ESTIMATION, the experiment's own, as the thesis ran it) and ``estimator``."""
    chosen = options.estimation or estimation
    if chosen not in ESTIMATIONS:
        raise OptionError(f"unknown estimation {chosen!r}: one of {', '.join(ESTIMATIONS)}")
    estimator = options.estimator or DEFAULT_ESTIMATOR
    return {"estimation": chosen, "estimator": estimator}


def make_controller(
    *,
    estimation: str = "onboard",
    estimator: str = DEFAULT_ESTIMATOR,
    seed: int = 0,
    attitude_noise_deg: float = 0.0,
    brain: dict | None = None,
    **firmware,
):
    """The onboard stack (onboard.OnboardController) with ESTIMATION ("onboard"
    or "mocap") and ESTIMATOR ("ours" or "thesis"); BRAIN and FIRMWARE: BrainParams and
    FirmwareParams fields to change."""
    from onboard import BrainParams, FirmwareParams, OnboardController
    from onboard.estimator import estimator_params

    est = estimator_params(estimator)
    fw = FirmwareParams(
        mocap=estimation == "mocap",
        mocap_attitude_noise=math.radians(attitude_noise_deg),
        **(est.firmware_fields() | firmware),
    )
    return OnboardController(
        fw, BrainParams(shove=est.shove, **(brain or {})), rng=random.Random(seed + 1000)
    )


def make_sim(
    *,
    controller: str = "dfphc",
    estimation: str = "onboard",
    estimator: str = DEFAULT_ESTIMATOR,
    seed: int = 0,
    scenario: str = "flat",
    attitude_noise_deg: float = 0.0,
    shove: bool = True,
    raibert_k: float | None = None,
):
    """A Simulation driven by the onboard stack (:func:`make_controller`)."""
    from sim2d import Simulation

    bkw = {"controller": controller, "shove_enabled": shove}
    if raibert_k is not None:
        bkw["raibert_k"] = raibert_k
    ctl = make_controller(
        estimation=estimation,
        estimator=estimator,
        seed=seed,
        attitude_noise_deg=attitude_noise_deg,
        brain=bkw,
    )
    return Simulation(scenario=scenario, seed=seed, controller=ctl)


@dataclass
class FootholdRun:
    """Outcome of following a foothold list: per-touchdown (target_x, target_z, foot_x,
    foot_z) in m, and the number of falls (each followed by a reset where the robot lay).
    ``vz_liftoff`` (m/s): per touchdown, the true takeoff vz of the flight that ended there
    (NaN for the first touchdown after a start or reset)."""

    touchdowns: list[tuple[float, float, float, float]]
    falls: int
    hops: int
    vz_liftoff: list[float] = field(default_factory=list)
    records: list = field(default_factory=list)
    """Every hop record (``sim2d.HopRecord``) of the run, in order, targeted or not."""
    gave_up: bool = False
    """The caller's ``give_up`` ended the run before the list did."""


def foot_errors_x(touchdowns) -> list[float]:
    """The horizontal foot errors, foot x minus target x (m), of
    :attr:`FootholdRun.touchdowns` (or of the list a ``give_up`` is handed so far)."""
    return [fx - tx for tx, _, fx, _ in touchdowns]


def follow_footholds(
    sim,
    targets,
    *,
    timeout_s: float = 600.0,
    max_falls: int = 10,
    give_up: Callable[[list, int], bool] | None = None,
) -> FootholdRun:
    """Send ``targets`` (onboard.Target) and hop until every one was aimed at and
    landed on. A fall costs a reset at the robot's position and the rest of the list; after
    ``max_falls`` falls the run stops, and so it does once ``give_up(touchdowns, falls)``
    says so (asked after each hop and fall)."""
    ctl = sim.controller
    ctl.set_footholds(list(targets))
    sim.pop_hop_records()
    touchdowns = []
    vz_lo = []
    records = []
    falls = 0
    hops = 0
    t_end = sim.t + timeout_s
    remaining = len(targets)
    while remaining > 0 and sim.t < t_end:
        sim.step(0.01)
        for r in sim.pop_hop_records():
            hops += 1
            records.append(r)
            if not math.isnan(r.target_x):
                touchdowns.append((r.target_x, r.target_z, r.foot_x, r.foot_z))
                vz_lo.append(r.vz_liftoff)
                remaining -= 1
                if give_up is not None and give_up(touchdowns, falls):
                    return FootholdRun(touchdowns, falls, hops, vz_lo, records, gave_up=True)
        if sim.fallen:
            falls += 1
            if falls >= max_falls:
                break
            if give_up is not None and give_up(touchdowns, falls):
                return FootholdRun(touchdowns, falls, hops, vz_lo, records, gave_up=True)
            rest = list(ctl.brain.queue)
            x = sim.truth().x
            sim.reset(x=x)
            sim.run(hops=2)
            records += sim.pop_hop_records()
            remaining = len(rest)
            ctl.set_footholds(rest)
    return FootholdRun(touchdowns, falls, hops, vz_lo, records)


def run_policy(sim, policy, duration_s: float, *, period_s: float = 0.01, on_step=None) -> None:
    """Step ``duration_s``, calling ``policy(sim) -> (vx, vz)`` every ``period_s`` (the
    operator or ground-station loop) and ``on_step(sim)`` after each period."""
    t_end = sim.t + duration_s
    while sim.t < t_end - 1e-9:
        vx, vz = policy(sim)
        sim.set_command(vx, vz)
        sim.step(period_s)
        if on_step is not None:
            on_step(sim)
