"""The 3D robot on its own sensors: the figures docs/experiments.md reports ("The 3D robot on
its own sensors"), as functions (tests/test_onboard3d.py calls them) and as a command:

    python -m sim3d.onboard_figures --seeds 1000-1019 [--sensors realistic] [--json]

* :func:`hop_in_place`: 20 s hopping in place (vz 3 m/s) on the 3D onboard stack: the roll,
  pitch and yaw estimate errors against truth (std, and yaw's end value: nothing observes
  yaw), the largest true roll and yaw, the distance from the start, falls;
* :func:`roll_error_recovery`: the roll form of Fig. 3.6, an error added to the roll estimate
  at 3 s: hops until the estimate is within 1 degree of the truth, the largest true roll on
  the way, the lateral distance travelled, falls; with SHOVE's roll corrector or without.

Every figure is the simulator's truth against the robot's estimate. Realistic sensors and our
estimator unless told.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from dataclasses import replace

from sim2d import sensor_model, use_sensor_model
from sim2d.experiments import make_controller

from ._control import SagittalController3d
from ._simulation import Simulation3d

__all__ = ["hop_in_place", "roll_error_recovery"]


def _stack(seed: int, estimator: str, **onboard) -> SagittalController3d:
    ctl = SagittalController3d(
        make_controller(estimation="onboard", estimator=estimator, seed=seed)
    )
    if onboard:
        ctl.onboard.params = replace(ctl.onboard.params, **onboard)
    return ctl


def hop_in_place(seed: int, seconds: float = 20.0, *, estimator: str = "ours") -> dict:
    """Hopping in place ``seconds`` (s) on the current sensor model; angles in degrees."""
    ctl = _stack(seed, estimator)
    sim = Simulation3d(seed=seed, controller=ctl)
    ob = ctl.onboard
    er, ep, roll, yaw = [], [], 0.0, 0.0
    while sim.t < seconds and not sim.fallen:
        sim.step(0.01)
        tr = sim.truth()
        er.append(ob.roll - tr.roll)
        ep.append(ob.pitch - tr.pitch)
        roll, yaw = max(roll, abs(tr.roll)), max(yaw, abs(tr.yaw))
    d = math.degrees
    return {
        "seed": seed,
        "fallen": sim.fallen,
        "t": round(sim.t, 3),
        "hops": sim.hop_count,
        "roll_err_std_deg": d(statistics.pstdev(er)),
        "roll_err_mean_deg": d(statistics.fmean(er)),
        "pitch_err_std_deg": d(statistics.pstdev(ep)),
        "yaw_err_end_deg": d(ob.yaw - tr.yaw),
        "roll_max_deg": d(roll),
        "yaw_max_deg": d(yaw),
        "drift_m": math.hypot(tr.x, tr.y),
    }


def roll_error_recovery(
    seed: int,
    error_deg: float = 5.0,
    seconds: float = 20.0,
    *,
    shove: bool = True,
    estimator: str = "ours",
) -> dict:
    """``error_deg`` added to the roll estimate 3 s into hopping in place, then ``seconds``
    (s) more: ``recovered_hops`` (touchdowns until the estimate first comes within 1 degree
    of the truth; None if never), ``recovered_s``, the largest true roll (degrees), the
    lateral distance travelled (m), the error at the end (degrees), falls."""
    ctl = _stack(seed, estimator, roll_shove=shove)
    sim = Simulation3d(seed=seed, controller=ctl)
    sim.step(3.0)
    ctl.onboard.set_roll_error(math.radians(error_deg))
    h0, y0, rec, roll = sim.hop_count, sim.truth().y, None, 0.0
    while sim.t < 3.0 + seconds and not sim.fallen:
        sim.step(0.01)
        tr = sim.truth()
        roll = max(roll, abs(tr.roll))
        if rec is None and abs(ctl.onboard.roll - tr.roll) < math.radians(1.0):
            rec = (sim.hop_count - h0, sim.t - 3.0)
    return {
        "seed": seed,
        "shove": shove,
        "fallen": sim.fallen,
        "fell_after_s": round(sim.t - 3.0, 2) if sim.fallen else None,
        "recovered_hops": None if rec is None else rec[0],
        "recovered_s": None if rec is None else round(rec[1], 2),
        "roll_max_deg": math.degrees(roll),
        "lateral_m": abs(tr.y - y0),
        "late_err_deg": math.degrees(abs(ctl.onboard.roll - tr.roll)),
    }


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def _summary(runs: list[dict], keys: tuple[str, ...]) -> dict:
    out = {}
    for k in keys:
        vals = [r[k] for r in runs if r[k] is not None]
        if vals:
            out[k] = {"median": statistics.median(vals), "min": min(vals), "max": max(vals)}
    out["fallen"] = sum(r["fallen"] for r in runs)
    out["seeds"] = [r["seed"] for r in runs]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim3d.onboard_figures", description=__doc__)
    ap.add_argument("--seeds", default="1000-1019")
    ap.add_argument("--sensors", default="realistic", choices=("realistic", "ideal"))
    ap.add_argument("--estimator", default="ours", choices=("ours", "thesis"))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    before = sensor_model()
    use_sensor_model(args.sensors)
    try:
        seeds = _seeds(args.seeds)
        hop = [hop_in_place(s, estimator=args.estimator) for s in seeds]
        rec = [roll_error_recovery(s, estimator=args.estimator) for s in seeds]
        bare = [roll_error_recovery(s, shove=False, estimator=args.estimator) for s in seeds]
    finally:
        use_sensor_model(before)
    out = {
        "sensors": args.sensors,
        "estimator": args.estimator,
        "hop_in_place": _summary(
            hop,
            (
                "roll_err_std_deg",
                "pitch_err_std_deg",
                "yaw_err_end_deg",
                "roll_max_deg",
                "yaw_max_deg",
                "drift_m",
                "hops",
            ),
        ),
        "roll_error_5deg": _summary(
            rec, ("recovered_hops", "recovered_s", "roll_max_deg", "lateral_m", "late_err_deg")
        ),
        "roll_error_5deg_without_shove": _summary(bare, ("fell_after_s", "roll_max_deg")),
        "runs": {"hop_in_place": hop, "roll_error_5deg": rec, "without_shove": bare},
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k in ("hop_in_place", "roll_error_5deg", "roll_error_5deg_without_shove"):
            print(k, json.dumps(out[k]), file=sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
