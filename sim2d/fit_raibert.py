"""``hopper fit-raibert``: measure the Raibert baseline's two lookup tables in the simulator.

Thesis section 2.3: the Raibert controller's thrust "was selected by looking up l based on
v_tz in a linearly interpolated lookup table of six experimentally measured pairs of leg length
and steady-state hopping vertical velocity", and the stance duration of its neutral point
``v Ts / 2`` in "a second linearly interpolated lookup table of steady state hopping vertical
velocity and stance duration". Here the push-off motor angle plays the part of Salto's leg
length l: the simulated robot hops in place (velocity mode, vx = 0) with the onboard stack
(:class:`onboard.OnboardController`, motion capture as in chapter 2, Raibert
controller) at each of six fixed push angles until its hopping is steady, and the table pairs
are its mean takeoff vz (the simulator's truth, as motion capture measured it) and its mean
stance duration as the firmware detects it (spring-twist touchdown to liftoff detection: what
the robot itself can time; the foot's ground contact lasts ~2 ms longer).

Steady: after 10 hops to settle, hops are taken in windows of 10 until two consecutive window
means of takeoff vz agree within 0.02 m/s (at most 12 windows); the pair is the mean of those
last two windows. The printed tables are the defaults of
:attr:`onboard.BrainParams.raibert_push_table` and ``raibert_stance_table``.
"""

from __future__ import annotations

import math
import random

import numpy as np

__all__ = ["PUSHES", "format_tables", "hop_in_place", "measure_tables"]

PUSHES = (15.0, 19.0, 23.0, 27.0, 31.0, 35.0)
"""Push-off motor angles above the touchdown angle, rad: takeoff vz ~1.9 to ~4.4 m/s, the
brain's vz command range (push-off is capped at 36 rad)."""

SETTLE_HOPS = 10
WINDOW = 10
MAX_WINDOWS = 12
TOLERANCE = 0.02
"""Window means of takeoff vz closer than this count as steady, m/s."""


def hop_in_place(push: float, seed: int = 0) -> dict:
    """Hop in place at a fixed push-off angle (rad) until steady (module docstring). Returns
    ``push`` (rad), ``vz`` (m/s, mean takeoff vz), ``vz_std`` (m/s), ``stance_s`` (s, mean
    firmware-detected stance), ``contact_s`` (s, mean foot contact), ``hops``, ``steady``."""
    from onboard import BrainParams, FirmwareParams, OnboardController
    from sim2d import Simulation

    bp = BrainParams(
        controller="raibert",
        raibert_push_table=((push, 0.0), (push, 10.0)),  # the same push at any v_tz
        raibert_stance_table=((0.0, 0.065), (10.0, 0.065)),  # vx ~ 0: Ts hardly matters
    )
    ctl = OnboardController(FirmwareParams(mocap=True), bp, rng=random.Random(seed + 1000))
    sim = Simulation(scenario="flat", seed=seed, controller=ctl)
    ctl.set_command(0.0, 3.0)
    vz: list[float] = []
    stance: list[float] = []
    contact: list[float] = []
    detected = math.nan
    need = SETTLE_HOPS + 2 * WINDOW
    steady = False
    while not sim.fallen:
        sim.step(0.001)
        if ctl.t_lo > ctl.t_td:  # in flight: the stance that ended at t_lo
            detected = ctl.t_lo - ctl.t_td
        for r in sim.pop_hop_records():
            if math.isnan(r.vz_liftoff):
                continue  # the first touchdown: no stance before it
            vz.append(r.vz_liftoff)
            stance.append(detected)
            contact.append(r.stance_duration)
        if len(vz) >= need:
            a = np.mean(vz[-2 * WINDOW : -WINDOW])
            b = np.mean(vz[-WINDOW:])
            steady = abs(a - b) < TOLERANCE
            if steady or need >= SETTLE_HOPS + MAX_WINDOWS * WINDOW:
                break
            need += WINDOW
    if sim.fallen:
        raise RuntimeError(f"fell hopping in place at push {push} rad")
    last = slice(-2 * WINDOW, None)
    return {
        "push": push,
        "vz": float(np.mean(vz[last])),
        "vz_std": float(np.std(vz[last])),
        "stance_s": float(np.mean(stance[last])),
        "contact_s": float(np.mean(contact[last])),
        "hops": len(vz),
        "steady": bool(steady),
    }


def measure_tables(seed: int = 0, pushes=PUSHES) -> dict:
    """Both tables from in-place hopping at ``pushes``: ``push_table`` ((push rad, vz m/s)
    pairs), ``stance_table`` ((vz m/s, stance s) pairs), and the per-push ``runs``."""
    runs = [hop_in_place(q, seed) for q in pushes]
    runs.sort(key=lambda r: r["vz"])
    vzs = [round(r["vz"], 3) for r in runs]
    if any(b <= a for a, b in zip(vzs, vzs[1:], strict=False)):
        raise RuntimeError(f"steady takeoff vz not increasing with push: {vzs}")
    return {
        "push_table": [[r["push"], v] for r, v in zip(runs, vzs, strict=True)],
        "stance_table": [[v, round(r["stance_s"], 4)] for r, v in zip(runs, vzs, strict=True)],
        "runs": runs,
    }


def _literal(pairs) -> str:
    return "(\n" + "".join(f"    ({a!r}, {b!r}),\n" for a, b in pairs) + ")"


def format_tables(res: dict) -> str:
    """The measured runs and both tables as Python literals, for the source."""
    lines = ["push (rad)  steady vz (m/s)  vz std  stance (s)  contact (s)  hops  steady"]
    for r in res["runs"]:
        lines.append(
            f"{r['push']:9.1f}  {r['vz']:15.3f}  {r['vz_std']:6.3f}  {r['stance_s']:10.4f}  "
            f"{r['contact_s']:11.4f}  {r['hops']:4d}  {r['steady']}"
        )
    lines.append("RAIBERT_PUSH_TABLE = " + _literal(res["push_table"]))
    lines.append("RAIBERT_STANCE_TABLE = " + _literal(res["stance_table"]))
    return "\n".join(lines)
