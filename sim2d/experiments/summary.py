"""``hopper experiment all [--markdown]``: run every experiment with its defaults and print
the thesis-vs-ours table (docs/experiments.md carries its output). With ``--seeds A-B`` each
row's experiment runs over those seeds in parallel and the table shows the medians (booleans:
how many seeds were true)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ._common import Experiment
from ._options import ExperimentOptions

__all__ = ["ROWS", "table_experiment"]

# (experiment, extra CLI args, [(figure, thesis value, result key, format)])
ROWS = (
    (
        "hop-in-place",
        [],
        [
            ("stance duration at vz 3 m/s", "~70 ms (1.4)", "stance_ms", "{:.1f} ms"),
            ("peak stance acceleration", "~14 g (1.4)", "peak_accel_g", "{:.1f} g"),
            ("duty factor at vz 3 m/s", "0.077 (1.4)", "duty_factor", "{:.3f}"),
            ("lowest steady takeoff vz", "1.9 m/s", "takeoff_vz_min", "{:.2f} m/s"),
            ("highest steady takeoff vz", "4.4 m/s", "takeoff_vz_max", "{:.2f} m/s"),
            ("highest hop (CG rise)", "~0.9 m", "apex_max_m", "{:.2f} m"),
            ("10 degree pitch error settled to 1 degree", "-", "pitch_settle_ms", "{:.0f} ms"),
        ],
    ),
    (
        "random-walk",
        [],
        [
            ("random walk, DFPHC: foot error std", "0.097 m (Table 2.1)", "std_m", "{:.3f} m"),
            ("random walk, DFPHC: 95th percentile", "0.3 m", "p95_m", "{:.2f} m"),
        ],
    ),
    (
        "random-walk",
        ["--controller", "raibert"],
        [
            ("random walk, Raibert: foot error std", "0.306 m (Table 2.1)", "std_m", "{:.3f} m"),
            ("random walk, Raibert: 95th percentile", "0.6 m", "p95_m", "{:.2f} m"),
        ],
    ),
    (
        "chair-desk",
        [],
        [
            ("chair and desk: success", "done (Fig. 2.8-2.9)", "success", "{}"),
            ("chair and desk: largest foot error", "-", "max_error_m", "{:.2f} m"),
        ],
    ),
    (
        "moving-platform",
        [],
        [("moving board: captures", "done (Fig. 2.10)", "captures", "{} of 6")],
    ),
    (
        "pitch-disturbance",
        [],
        [
            (
                "-5 deg estimate error, SHOVE: jumps to recover",
                "10 (Fig. 3.6)",
                "jumps_to_recover",
                "{}",
            ),
            ("-5 deg estimate error, SHOVE: max excursion", "< 2 m", "max_excursion_m", "{:.2f} m"),
        ],
    ),
    (
        "pitch-disturbance",
        ["--no-shove"],
        [("-5 deg estimate error, no SHOVE: recovered", "no", "recovered", "{}")],
    ),
    (
        "dead-reckoning",
        [],
        [
            ("200 s onboard only: fell", "no (Fig. 3.7)", "fell", "{}"),
            ("200 s onboard only: position drift", "< 2 m", "drift_m", "{:.2f} m"),
            ("200 s onboard only: pitch error std", "1.1 deg", "pitch_err_std_deg", "{:.2f} deg"),
        ],
    ),
    (
        "foam",
        [],
        [
            ("foam: stable", "yes (Fig. 3.8)", "stable", "{}"),
            ("foam: liftoff vz estimate bias", "-0.33 m/s", "vlo_bias_mps_foam", "{:+.2f} m/s"),
            ("rigid: liftoff vz estimate bias", "~0", "vlo_bias_mps_rigid", "{:+.2f} m/s"),
        ],
    ),
    (
        "step-teleop",
        [],
        [("joystick onto the 0.43 m step and back", "done (Fig. 3.9)", "success", "{}")],
    ),
    (
        "landing-limits",
        [],
        [
            (
                "balanced landing at -4 m/s: angle error limit",
                "0.040 rad (eq. 4.13)",
                "angle_limit_rad",
                "{:.3f} rad",
            ),
            (
                "balanced landing: velocity error limit",
                "0.20 m/s (eq. 4.14)",
                "velocity_limit_mps",
                "{:.2f} m/s",
            ),
        ],
    ),
    (
        "leap-grid",
        [],
        [
            ("launch grid: landed", "57 of 60 (Fig. 4.6)", "landed", "{} of 60"),
            (
                "launch grid: lean angle error std",
                "0.023 rad",
                "launch_angle_err_std_rad",
                "{:.3f} rad",
            ),
            ("launch grid: vx error std", "0.079 m/s", "vx_err_std_mps", "{:.3f} m/s"),
            ("launch grid: vz error std", "0.047 m/s", "vz_err_std_mps", "{:.3f} m/s"),
        ],
    ),
    (
        "leap-precision",
        [],
        [
            ("10 fixed leaps: distance mean", "0.351 m (Fig. 4.8)", "distance_mean_m", "{:.3f} m"),
            ("10 fixed leaps: distance std", "0.016 m", "distance_std_m", "{:.4f} m"),
        ],
    ),
    (
        "leap-precision",
        ["--pitch-error-deg", "3"],
        [
            (
                "leaps, 3 deg drift of vertical: landed",
                "- (4.2 observer)",
                "landed",
                "{} of 10",
            ),
            (
                "leaps, 3 deg drift of vertical: distance mean",
                "-",
                "distance_mean_m",
                "{:.3f} m",
            ),
        ],
    ),
    (
        "leap-precision",
        ["--pitch-error-deg", "3", "--no-offset-observer"],
        [("the same without the offset observer: landed", "-", "landed", "{} of 10")],
    ),
    (
        "leap-targets",
        [],
        [
            (
                "leaps to 0, 0.10, 0.40 m: errors",
                "0.008, 0.010, -0.020 m (Fig. 4.9)",
                "errors_m",
                "{}",
            ),
        ],
    ),
)


@dataclass(frozen=True, kw_only=True)
class Options(ExperimentOptions):
    """``hopper experiment all``'s options."""

    markdown: bool = False
    """Print the table as Markdown (the whole of stdout)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")


def table_experiment(
    experiments: Mapping[str, Experiment],
    parse_args: Callable[[str, list[str]], ExperimentOptions],
) -> Experiment:
    """The ``all`` entry: runs EXPERIMENTS (each with the options PARSE_ARGS gives it)."""
    return Experiment(
        " ".join((__doc__ or "").split()),
        add_arguments,
        lambda options: run(options, experiments, parse_args),
        options=Options,
    )


def run(
    options: Options,
    experiments: Mapping[str, Experiment],
    parse_args: Callable[[str, list[str]], ExperimentOptions],
) -> dict:
    from ._seeds import run_seeds

    seeds = options.seeds
    lines = ["| figure | thesis | ours | command |", "|---|---|---|---|"]
    results = {}
    for i, (name, extra, rows) in enumerate(ROWS, 1):
        shared = ["--sensors", options.sensors] if options.sensors else []
        if name != "hop-in-place" and options.estimator:
            shared += ["--estimator", options.estimator]
        if seeds is None:
            sub = parse_args(name, ["--seed", str(options.seed), *shared, *extra])
        else:
            span = f"{seeds[0]}-{seeds[-1]}"
            sub = parse_args(name, ["--seeds", span, *shared, *extra])
            if options.jobs:
                sub = dataclasses.replace(sub, jobs=options.jobs)
        print(f"[{i}/{len(ROWS)}] {name} {' '.join(extra)}", file=sys.stderr, flush=True)
        res = experiments[name].run(sub) if seeds is None else run_seeds(name, sub)
        results[" ".join([name, *extra])] = res
        defaults = parse_args(name, [])
        shown = [
            *(shared[:2] if shared and shared[1] != defaults.sensors else []),
            *(shared[2:] if shared[2:] and shared[3] != defaults.estimator else []),
        ]
        opts = " ".join([name, *extra, *shown] + ([f"--seeds {span}"] if seeds else []))
        cmd = f"`hopper experiment {opts} --json`"
        for figure, thesis, key, fmt in rows:
            value = res.get(key) if seeds is None else _median(res["summary"].get(key))
            if isinstance(value, str):
                lines.append(f"| {figure} | {thesis} | {value} | {cmd} |")
                continue
            if isinstance(value, list):
                value = ", ".join(f"{v:+.3f}" for v in value) + " m"
            ours = "n/a" if value is None else fmt.format(value)
            lines.append(f"| {figure} | {thesis} | {ours} | {cmd} |")
    # The table is the whole of stdout with --markdown (the command prints it).
    table = "\n".join(lines)
    if seeds is not None:
        return {
            "experiment": "all",
            "seeds": seeds,
            "sensors": options.sensors,
            "results": results,
            "markdown": table,
        }
    return {
        "experiment": "all",
        "seed": options.seed,
        "sensors": options.sensors,
        "results": results,
        "markdown": table,
    }


def _median(stat: dict | None):
    """The table's value from a summary entry: the median, or "k of n" for a boolean."""
    if stat is None:
        return None
    if "true" in stat:
        return f"{stat['true']} of {stat['of']} seeds"
    return stat["median"]
