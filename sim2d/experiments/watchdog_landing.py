"""``hopper experiment watchdog-landing``: the radio watchdog's landing, started at any phase
of the hop (safety invariant 8).

The robot of ``hopper emulate`` (:class:`sim2d.emulator.Emulator`: the firmware with the
radio's :class:`~onboard.remote.SetpointBrain` and its watchdog), run in-process without a
serial line: a ground planner (:class:`~onboard.remote.GroundPlanner`, as ``hopper xbee``
runs it) reads its TELEMETRY and STANCE_EVENTs and sends SETPOINTS every 20 ms, hopping in
place. The setpoints stop at a time drawn from the seed, uniformly over one hop cycle, so
that the watchdog's 3 s expiry (its stop: land balanced, eq. 4.12) falls at a phase spread
over the hop. The run goes on until the robot has stood for 1.5 s, fell, or 8 s passed.

Per seed: ``hopping_at_expiry`` (a true liftoff in the second before it: the trial is
valid), ``phase_at_expiry`` (the time since the last true liftoff over the hop cycle
before it, 0 = liftoff; stance is the last ~0.1), ``part_at_expiry`` ("ascent", "descent"
or "stance", from the truth), ``ended_standing``, ``fallen``, ``time_to_stand_s`` (expiry
to the start of the 1.5 s stand, NaN if none), ``touchdowns_in_air`` (firmware touchdowns
with the toe still off the ground, after the expiry) and ``faked_touchdown`` (any). The
summary counts ``ended_standing`` (and ``faked_touchdown``) of N.

``hopper emulate`` runs the ideal sensor model and FirmwareParams' defaults (the thesis'
estimator): ``--sensors ideal`` is the emulator's robot; ``--estimator`` does not apply.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from dataclasses import dataclass

from onboard.phase import Phase

from ._options import ExperimentOptions

__all__ = ["add_arguments", "run", "run_one"]

ESTIMATION = "onboard"
"""The emulated robot estimates its state from its own sensors (``--estimation`` must say
so: the emulator has no motion capture)."""
ESTIMATOR = "thesis"
"""The emulator's firmware runs FirmwareParams' and BrainParams' defaults, which are the
thesis' estimator (``onboard.estimator``); ``--estimator`` does not change it."""

PERIOD = 0.008
"""The emulator's loop step, s."""
SETPOINT_EVERY = 0.02
"""The adapter sends SETPOINTS every 20 ms."""
SETPOINTS_FROM_S = 0.5
"""The ground's setpoints start here (``hopper xbee`` connects a little after ``hopper
emulate`` starts: until then the watchdog has the robot land from its drop and stand)."""
WARMUP_S = 2.0
"""The setpoints stop at the earliest here, s (the unplug test unplugs 1-3 s in)."""
STAND_FOR_S = 1.5
"""Standing means the toe on the ground this long without a break (the unplug test's)."""
AFTER_EXPIRY_S = 8.0
"""Longest run after the expiry, s."""


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment watchdog-landing``'s options."""

    vz: float = 3.0
    """Takeoff vz the ground planner asks, m/s."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vz", type=float, default=Options.vz, help="takeoff vz the ground planner asks, m/s"
    )


def _hop_cycle(liftoffs: list[float], t: float) -> float:
    """Phase of time ``t`` in the hop cycle from the true liftoff times before it."""
    before = [lo for lo in liftoffs if lo <= t]
    if len(before) < 2:
        return math.nan
    return (t - before[-1]) / (before[-1] - before[-2])


def run_one(seed: int, *, vz: float = 3.0) -> dict:
    """One seed: hop on setpoints, stop them, watch the watchdog's landing."""
    from onboard.brain import Brain, BrainParams, Target
    from onboard.remote import GroundPlanner
    from robot_link import Mode
    from robot_link.radio import STANCE_EVENT, TELEMETRY
    from sim2d.emulator import Emulator

    emu = Emulator(-1, seed=seed)
    sim, ctl, brain = emu.sim, emu.ctl, emu.brain
    planner = GroundPlanner(Brain(BrainParams(controller="dfphc")))
    stop_after = brain.watchdog.stop_after_s

    liftoffs: list[float] = []
    was_stance = sim.truth().in_stance

    def step() -> None:
        nonlocal was_stance
        emu.step_robot(PERIOD)
        for msg, fields in emu.robot_messages():
            if msg is TELEMETRY:
                planner.on_telemetry(fields)
            elif msg is STANCE_EVENT:
                planner.on_stance_event(fields)
        tr = sim.truth()
        if was_stance and not tr.in_stance:
            liftoffs.append(sim.t)
        was_stance = tr.in_stance

    seq = 0
    last_sent = -math.inf
    rng = random.Random(seed * 7919 + 17)
    # one hop cycle of the hold's hopping in place is ~0.7 s; the draw spans it (and a bit)
    t_stop = WARMUP_S + rng.uniform(0.0, 0.75)
    holding = None
    while sim.t < t_stop:
        if sim.t >= SETPOINTS_FROM_S and sim.t - last_sent >= SETPOINT_EVERY - 1e-9:
            if holding is None:
                # idle, as ``hopper xbee`` is without velocity commands: keep the station
                # where the robot's own estimate puts it
                holding = Target(ctl.x, planner.last_foot_z, vz)
                planner.brain.set_footholds([holding])
            planner.brain.set_velocity(0.0, vz)
            seq += 1
            brain.on_setpoints(planner.setpoints(seq, int(Mode.HOP)), sim.t)
            last_sent = sim.t
        step()
    t_expiry = last_sent + stop_after
    while sim.t <= t_expiry and not sim.fallen:
        step()
    # the first step at which the watchdog says "stop" starts here
    tr = sim.truth()
    t_exp = sim.t
    hopping = not sim.fallen and bool(liftoffs) and t_exp - liftoffs[-1] < 1.0
    phase = _hop_cycle(liftoffs, t_exp)
    part = "stance" if tr.in_stance else ("ascent" if tr.vz > 0.0 else "descent")

    in_air = 0
    stance_since: float | None = None
    t_stand = math.nan
    while sim.t - t_exp < AFTER_EXPIRY_S and not sim.fallen:
        fw_phase = ctl.phase
        step()
        tr = sim.truth()
        if fw_phase is not Phase.STANCE and ctl.phase is Phase.STANCE and not tr.in_stance:
            in_air += 1
        if tr.in_stance:
            stance_since = sim.t if stance_since is None else stance_since
            if sim.t - stance_since >= STAND_FOR_S:
                t_stand = stance_since - t_exp
                break
        else:
            stance_since = None
    fallen = sim.fallen
    standing = not fallen and not math.isnan(t_stand) and ctl.standing
    return {
        "t_stop_s": t_stop,
        "t_expiry_s": t_exp,
        "hopping_at_expiry": hopping,
        "phase_at_expiry": phase,
        "part_at_expiry": part,
        "ended_standing": standing,
        "fallen": fallen,
        "time_to_stand_s": t_stand,
        "faked_touchdown": in_air > 0,
        "touchdowns_in_air": in_air,
    }


def run(options: Options) -> dict:
    if (getattr(options, "estimation", None) or ESTIMATION) != ESTIMATION:
        from ._common import OptionError

        raise OptionError("--estimation mocap does not apply: the emulated robot has none")
    from onboard.remote import WatchdogParams

    out = run_one(options.seed, vz=options.vz)
    print(f"watchdog-landing seed {options.seed}: {out}", file=sys.stderr, flush=True)
    wd = WatchdogParams()
    return {
        "experiment": "watchdog-landing",
        "seed": options.seed,
        "robot": "sim2d.emulator.Emulator (hopper emulate's firmware and SetpointBrain)",
        "ground": "onboard.remote.GroundPlanner, station-keeping, setpoints every 20 ms",
        "hold_after_s": wd.hold_after_s,
        "stop_after_s": wd.stop_after_s,
        "vz_cmd": options.vz,
    } | out
