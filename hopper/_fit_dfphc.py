"""``hopper fit-dfphc``: fit the deadbeat velocity controller to simulated stances.

Thesis section 2.2: stances are simulated over a grid of touchdown conditions (horizontal
touchdown velocity -2.2..2.2 m/s and vertical -2.0..-4.4 m/s in 0.4 m/s steps, a grid of
touchdown pitch and of push-off motor angle); stances with a body impact, a slip (mu = 1) or a
takeoff velocity outside the touchdown range are dropped; third-order polynomials with the
symmetries of :mod:`robot_link.onboard.dfphc` are fitted by least squares to the inverse map
(v_i, v_o) -> (theta, push). Runs on every core (one worker process each).
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_OUT", "fit", "run_fit_dfphc", "sweep"]

DEFAULT_OUT = (
    Path(__file__).resolve().parent.parent / "robot_link" / "onboard" / "dfphc_planar.json"
)
"""The coefficient file the controller loads by default (committed)."""

_VX = np.round(np.arange(-2.2, 2.2001, 0.4), 3)
_VZ = np.round(np.arange(-2.0, -4.4001, -0.4), 3)
_PITCH = np.round(np.arange(-0.40, 0.4001, 0.05), 3)
_PUSH = np.arange(-10.0, 40.001, 5.0)


def _work(args: tuple[float, float]) -> list[tuple[float, ...]]:
    """One (vx, vz) cell of the grid: every pitch x push. Returns rows
    (v_ix, v_iz, pitch, push, v_ox, v_oz, valid)."""
    from sim2d._stance import StanceRunner

    vx, vz = args
    runner = _work.runner = getattr(_work, "runner", None) or StanceRunner()
    rows = []
    for pitch in _PITCH:
        for push in _PUSH:
            o = runner.run(float(vx), float(vz), float(pitch), float(push))
            rows.append((vx, vz, pitch, push, o.vx, o.vz, float(o.valid)))
    return rows


def sweep(processes: int | None = None, progress=sys.stderr) -> np.ndarray:
    """Run the whole grid; returns an array of rows (see :func:`_work`)."""
    cells = [(vx, vz) for vx in _VX for vz in _VZ]
    rows: list = []
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with ctx.Pool(processes or multiprocessing.cpu_count()) as pool:
        for i, cell_rows in enumerate(pool.imap_unordered(_work, cells), 1):
            rows.extend(cell_rows)
            if progress is not None:
                done = int(30 * i / len(cells))
                progress.write(
                    f"\rstances [{'#' * done}{'.' * (30 - done)}] {i}/{len(cells)} cells "
                    f"{len(rows)} stances {time.perf_counter() - t0:5.1f} s"
                )
                progress.flush()
    if progress is not None:
        progress.write("\n")
    return np.array(rows, dtype=float)


def _design(exps, a, c, b, d) -> np.ndarray:
    cols = [a**i * c**j * b**k * d**m for i, j, k, m in exps]
    return np.stack(cols, axis=1)


def fit(rows: np.ndarray):
    """Least-squares fit of both polynomials; returns (model, report dict)."""
    from scipy.optimize import least_squares

    from robot_link.onboard.dfphc import (
        CENTER_VZ,
        DfphcModel,
        push_monomials,
        theta_monomials,
    )

    v_ix, v_iz, pitch, push, v_ox, v_oz, valid = rows.T
    keep = (valid > 0) & (np.abs(v_ox) <= 2.2) & (v_oz >= 2.0) & (v_oz <= 4.4)
    a, c, b, d = v_ix[keep], v_iz[keep] + CENTER_VZ, v_ox[keep], v_oz[keep] - CENTER_VZ
    out = {}
    coeffs = {}
    for name, exps, target in (
        ("theta", theta_monomials(), pitch[keep]),
        ("push", push_monomials(), push[keep]),
    ):
        A = _design(exps, a, c, b, d)
        # soft_l1: a few stances near the grid's edges (hard-stop hits) must not dominate
        res = least_squares(
            lambda k, A=A, y=target: A @ k - y,
            np.zeros(A.shape[1]),
            loss="soft_l1",
            f_scale=0.02 if name == "theta" else 1.0,
        )
        coeffs[name] = tuple(float(v) for v in res.x)
        r = A @ res.x - target
        out[f"{name}_rms"] = float(np.sqrt(np.mean(r * r)))
        out[f"{name}_p95_abs"] = float(np.percentile(np.abs(r), 95))
    out["stances"] = int(len(rows))
    out["used"] = int(keep.sum())
    model = DfphcModel(
        theta=coeffs["theta"],
        push=coeffs["push"],
        source=(
            f"hopper fit-dfphc: {len(rows)} simulated stances, {int(keep.sum())} used; "
            f"theta rms {out['theta_rms']:.4f} rad, push rms {out['push_rms']:.2f} rad"
        ),
    )
    lin = dict(zip(theta_monomials(), model.theta, strict=True))
    out["theta_linear_v_ix"] = lin[(1, 0, 0, 0)]
    out["theta_linear_v_tx"] = lin[(0, 0, 1, 0)]
    return model, out


def run_fit_dfphc(args: argparse.Namespace) -> int:
    rows = sweep(args.processes)
    model, report = fit(rows)
    out = Path(args.out) if args.out else DEFAULT_OUT
    out.write_text(model.to_json() + "\n")
    print(f"wrote {out}")
    print(f"stances simulated {report['stances']}, used {report['used']}")
    print(f"f_theta residual rms {report['theta_rms']:.4f} rad, p95 {report['theta_p95_abs']:.4f}")
    print(f"f_push  residual rms {report['push_rms']:.2f} rad, p95 {report['push_p95_abs']:.2f}")
    print("linear terms of f_theta      ours      thesis eq. 2.1")
    print(f"  v_ix                    {report['theta_linear_v_ix']:+.4f}   -0.2071")
    print(f"  v_tx                    {report['theta_linear_v_tx']:+.4f}   +0.0780")
    return 0
