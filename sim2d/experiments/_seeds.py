"""Statistics over seeds (issue 17): ``hopper experiment NAME --seeds A-B [--jobs N]``.

Runs NAME once per seed in worker processes (multiprocessing, "spawn" context: each worker
imports the project afresh, nothing inherited from the parent), one progress line per finished
seed on stderr, and returns one object: ``per_seed`` (each seed's result, with its ``seed``,
in seed order) and ``summary`` (per numeric key the median and the 5th and 95th percentile;
per boolean key the count of true values; numeric lists of one length element by element).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable

import numpy as np

from ._options import ExperimentOptions

__all__ = ["parse_seed_range", "run_one", "run_seeds", "summarise"]


def parse_seed_range(text: str) -> list[int]:
    """``"A-B"`` (inclusive, 0 <= A <= B) or ``"N"`` -> the seeds; argparse type function."""
    parts = text.strip().split("-")
    try:
        if len(parts) == 1:
            lo = hi = int(parts[0])
        elif len(parts) == 2:
            lo, hi = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid seed range {text!r}: expected A-B with integers 0 <= A <= B, e.g. 0-9"
        ) from None
    if lo < 0 or hi < lo:
        raise argparse.ArgumentTypeError(
            f"invalid seed range {text!r}: the first seed must be >= 0 and <= the last"
        )
    return list(range(lo, hi + 1))


def run_one(name: str, options: dict, seed: int) -> dict:
    """One seed of experiment NAME with OPTIONS (its ``Options`` as a dict, which pickles
    without importing the experiment first), in a worker process."""
    from ._registry import ENTRIES, run_with_sensors

    entry = ENTRIES[name]
    typed = entry.Options(**{**options, "seed": seed, "seeds": None})
    result = run_with_sensors(entry, typed)
    result.pop("markdown", None)
    result["seed"] = seed
    return result


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _stats(values: list[float]) -> dict:
    finite = [float(v) for v in values if not math.isnan(float(v))]
    if not finite:
        return {"median": math.nan, "p5": math.nan, "p95": math.nan, "n": 0}
    a = np.asarray(finite)
    return {
        "median": float(np.median(a)),
        "p5": float(np.percentile(a, 5)),
        "p95": float(np.percentile(a, 95)),
        "n": len(finite),
    }


def summarise(per_seed: Iterable[dict]) -> dict:
    """Per key present in every result: numbers -> median, p5, p95 (NaN left out, ``n`` the
    count used); booleans -> ``{"true": count, "of": n}``; equal-length numeric lists -> those
    statistics element by element (lists). ``seed`` and other keys are left out."""
    rows = list(per_seed)
    if not rows:
        return {}
    out: dict = {}
    for key in rows[0]:
        if key == "seed" or not all(key in r for r in rows):
            continue
        values = [r[key] for r in rows]
        if all(isinstance(v, bool) for v in values):
            out[key] = {"true": sum(values), "of": len(values)}
        elif all(_number(v) for v in values):
            out[key] = _stats(values)
        elif (
            all(isinstance(v, list) and v and all(_number(x) for x in v) for v in values)
            and len({len(v) for v in values}) == 1
        ):
            cols = [_stats([v[i] for v in values]) for i in range(len(values[0]))]
            out[key] = {k: [c[k] for c in cols] for k in ("median", "p5", "p95", "n")}
    return out


def run_seeds(name: str, options: ExperimentOptions) -> dict:
    """Experiment NAME over ``options.seeds`` on ``options.jobs`` worker processes (default:
    one per core, at most one per seed)."""
    seeds: list[int] = list(options.seeds or ())
    fields = {
        f.name: getattr(options, f.name)
        for f in dataclasses.fields(options)
        if f.name not in ("seed", "seeds")
    }
    jobs = max(1, min(options.jobs or os.cpu_count() or 1, len(seeds)))
    t0 = time.monotonic()
    results: dict[int, dict] = {}
    print(f"{name}: seeds {seeds[0]}-{seeds[-1]} on {jobs} processes", file=sys.stderr, flush=True)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(jobs) as pool:
        pending = [(s, pool.apply_async(run_one, (name, fields, s))) for s in seeds]
        while pending:
            for item in list(pending):
                seed, res = item
                if res.ready():
                    results[seed] = res.get()  # re-raises a worker's exception
                    pending.remove(item)
                    print(
                        f"seed {seed} done ({len(results)}/{len(seeds)}, "
                        f"{time.monotonic() - t0:.1f} s)",
                        file=sys.stderr,
                        flush=True,
                    )
            if pending:
                pending[0][1].wait(0.2)
    per_seed = [results[s] for s in seeds]
    return {
        "experiment": name,
        "seeds": seeds,
        "sensors": per_seed[0].get("sensors"),
        "estimation": per_seed[0].get("estimation"),
        "estimator": per_seed[0].get("estimator"),
        "per_seed": per_seed,
        "summary": summarise(per_seed),
    }
