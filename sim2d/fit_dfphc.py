"""``hopper fit-dfphc``: fit the deadbeat velocity controller to simulated stances.

Thesis section 2.2: stances are simulated over a grid of touchdown conditions (horizontal
touchdown velocity -2.2..2.2 m/s and vertical -2.0..-4.4 m/s in 0.4 m/s steps, a grid of
touchdown pitch and of push-off motor angle); stances with a body impact, a slip (mu = 1) or a
takeoff velocity outside the touchdown range are dropped; third-order polynomials with the
symmetries of :mod:`onboard.dfphc` are fitted by least squares to the inverse map
(v_i, v_o) -> (theta, push). Runs on every core (one worker process each).

Each stance starts the way the onboard firmware runs it (:class:`FirmwareStanceRunner`): the
leg motor goes to the push-off angle only once the spring twist crosses the firmware's
touchdown threshold (a millisecond in; pushing from the first instant gave 0.03 m/s of takeoff
vz and ~0.02 m/s of vx that the robot never saw), and the tail wheel turns at a speed drawn
uniformly in +-60 rad/s (in flight the wheel carries the robot's angular momentum; 17 rad/s std
in the random walk). The wheel speed is the fit's fifth input and the wheel speed at the next
touchdown (angular momentum about the CG at takeoff over the wheel inertia) its third output
(``f_spin``, see :mod:`onboard.dfphc`).
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_OUT", "FirmwareStanceRunner", "fit", "run_fit_dfphc", "sweep"]

DEFAULT_OUT = (
    Path(__file__).resolve().parent.parent / "robot_link" / "onboard" / "dfphc_planar.json"
)
"""The coefficient file the controller loads by default (committed)."""

_VX = np.round(np.arange(-2.2, 2.2001, 0.4), 3)
_VZ = np.round(np.arange(-2.0, -4.4001, -0.4), 3)
_PITCH = np.round(np.arange(-0.50, 0.5001, 0.025), 4)
"""Touchdown pitches of the grid, rad: the thesis' 0.05 rad step halved (its grid became finer
where deflections were small, section 2.2), out to +-0.5 rad so the fit covers the 25 degree
command clamp (``BrainParams.td_pitch_max``)."""
_PUSH = np.arange(-10.0, 40.001, 2.5)
"""Push-off angles of the grid, rad above the touchdown motor angle."""
WHEEL_MAX = 60.0
"""Touchdown wheel speeds of the grid: uniform in +-this, rad/s."""


class _FirmwareProbe:
    """A controller stand-in that runs a stance as the onboard firmware does: the leg motor
    holds the touchdown angle until the spring twist exceeds the touchdown threshold at a
    control tick, then goes to the push-off angle; the tail is braked."""

    def __init__(self, brake: float, td_twist: float) -> None:
        from onboard.phase import Phase
        from onboard.raibert import ControllerOutput

        self.out = ControllerOutput()
        self.brake = brake
        self.td_twist = td_twist
        self.hops = 0
        self.td_angle_cmd = 0.0
        self.phase = Phase.STANCE
        self.q_td = 0.0
        self.push = 0.0
        self.pushing = False

    def step(self, inp):
        if not self.pushing and inp.spring_twist > self.td_twist:
            self.pushing = True
        self.out.leg_motor_cmd = self.q_td + (self.push if self.pushing else 0.0)
        self.out.tail_torque = self.brake * inp.tail_rate
        return self.out

    def reset(self) -> None:
        pass

    def set_estop(self, on: bool) -> None:
        pass


class FirmwareStanceRunner:
    """One stance from given touchdown conditions, started as the firmware starts it (see
    :class:`_FirmwareProbe`) and with the tail wheel turning; reuses one simulated world."""

    def __init__(self) -> None:
        from onboard import FirmwareParams
        from onboard.leg_model import motor_angle_at_rest
        from sim2d import SimParams, Simulation

        fw = FirmwareParams()
        self.params = SimParams()
        self.sim = Simulation(self.params, scenario="flat", seed=0)
        self.probe = _FirmwareProbe(fw.kd_tail_brake, fw.td_twist)
        self.sim.controller = self.probe
        self.q_td = motor_angle_at_rest(self.params.leg, self.params.td_leg_length)

    def _momentum(self) -> float:
        """Angular momentum about the CG, pymunk sense (about -y), kg m^2/s."""
        bodies = (self.sim.robot.chassis, self.sim.robot.wheel, self.sim.robot.foot)
        m = sum(b.mass for b in bodies)
        cx = sum(b.mass * b.position.x for b in bodies) / m
        cy = sum(b.mass * b.position.y for b in bodies) / m
        vx = sum(b.mass * b.velocity.x for b in bodies) / m
        vy = sum(b.mass * b.velocity.y for b in bodies) / m
        h = 0.0
        for b in bodies:
            dx, dy = b.position.x - cx, b.position.y - cy
            h += b.moment * b.angular_velocity
            h += b.mass * (dx * (b.velocity.y - vy) - dy * (b.velocity.x - vx))
        return h

    def run(
        self, vx_td: float, vz_td: float, pitch: float, push: float, wheel: float = 0.0
    ) -> tuple[float, float, float, bool]:
        """Stance from touchdown velocity (vx_td, vz_td) m/s, pitch (rad), push-off ``push``
        rad above the touchdown motor angle and the wheel at ``wheel`` rad/s relative to the
        chassis. Returns the takeoff (vx, vz) (m/s), the wheel speed at the next touchdown
        (rad/s: all the angular momentum in the wheel, the body held still) and whether the
        stance is usable (completed, no body impact, no slip beyond 2 mm)."""
        p = self.params
        sim = self.sim
        pr = self.probe
        pr.q_td, pr.push, pr.pushing = self.q_td, push, False
        sim.place(0.0, 0.0, pitch=pitch, vx=vx_td, vz=vz_td, motor_angle=self.q_td)
        sim.robot.wheel.angular_velocity = -wheel  # relative rate = chassis - wheel (pymunk)
        foot = sim.robot.foot
        x0, a0 = foot.position.x, foot.angle
        r = p.foot_radius
        slip = 0.0
        t0 = sim.t
        started = False
        while sim.t - t0 < 0.4:
            sim.step(p.dt)
            if sim._loop.contacts > 0:
                started = True
                slip = max(slip, abs((foot.position.x - x0) + r * (foot.angle - a0)))
            elif started:
                tr = sim.truth()
                w_next = -self._momentum() / p.wheel_inertia
                return tr.vx, tr.vz, w_next, (not sim.fallen) and slip < 0.002
            if sim.fallen:
                break
        tr = sim.truth()
        return tr.vx, tr.vz, float("nan"), False


def _work(args: tuple[float, float]) -> list[tuple[float, ...]]:
    """One (vx, vz) cell of the grid: every pitch x push, each with its own wheel speed.
    Returns rows (v_ix, v_iz, pitch, push, wheel, v_ox, v_oz, wheel_next, valid)."""
    vx, vz = args
    runner = FirmwareStanceRunner()  # one world per cell: the same rows on any worker
    rng = np.random.default_rng([int(round(vx * 10)) + 100, int(round(-vz * 10))])
    rows = []
    for pitch in _PITCH:
        for push in _PUSH:
            w = float(rng.uniform(-WHEEL_MAX, WHEEL_MAX))
            vox, voz, w_next, ok = runner.run(float(vx), float(vz), float(pitch), float(push), w)
            rows.append((vx, vz, pitch, push, w, vox, voz, w_next, float(ok)))
    return rows


def sweep(processes: int | None = None, progress=sys.stderr) -> np.ndarray:
    """Run the whole grid; returns an array of rows (see :func:`_work`)."""
    cells = [(vx, vz) for vx in _VX for vz in _VZ]
    rows: list = []
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with ctx.Pool(processes or multiprocessing.cpu_count()) as pool:
        for i, cell_rows in enumerate(pool.imap(_work, cells), 1):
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


def fit(rows: np.ndarray, degree: int = 3):
    """Least-squares fit of the polynomials (total degree ``degree``, the thesis' 3 by
    default); returns (model, report dict)."""
    from scipy.optimize import least_squares

    from onboard.dfphc import (
        CENTER_VZ,
        WHEEL_SCALE,
        DfphcModel,
        push_monomials,
        theta_monomials,
        wheel_monomials,
    )

    v_ix, v_iz, pitch, push, wheel, v_ox, v_oz, w_next, valid = rows.T
    keep = (valid > 0) & (np.abs(v_ox) <= 2.2) & (v_oz >= 2.0) & (v_oz <= 4.4)
    a, c, b, d = v_ix[keep], v_iz[keep] + CENTER_VZ, v_ox[keep], v_oz[keep] - CENTER_VZ
    w = wheel[keep] / WHEEL_SCALE
    odd = _design(theta_monomials(degree), a, c, b, d)
    odd_w = np.hstack([odd, w[:, None] * _design(wheel_monomials(degree), a, c, b, d)])
    out = {}
    coeffs = {}
    for name, A, target, scale in (
        ("theta", odd_w, pitch[keep], 0.02),
        ("push", _design(push_monomials(degree), a, c, b, d), push[keep], 1.0),
        ("spin", odd_w, w_next[keep] / WHEEL_SCALE, 0.02),
    ):
        # soft_l1: a few stances near the grid's edges (hard-stop hits) must not dominate
        res = least_squares(
            lambda k, A=A, y=target: A @ k - y,
            np.zeros(A.shape[1]),
            loss="soft_l1",
            f_scale=scale,
        )
        coeffs[name] = tuple(float(v) for v in res.x)
        r = A @ res.x - target
        if name == "spin":
            r = r * WHEEL_SCALE
        out[f"{name}_rms"] = float(np.sqrt(np.mean(r * r)))
        out[f"{name}_p95_abs"] = float(np.percentile(np.abs(r), 95))
    out["stances"] = int(len(rows))
    out["used"] = int(keep.sum())
    n = len(theta_monomials(degree))
    model = DfphcModel(
        theta=coeffs["theta"][:n],
        theta_wheel=coeffs["theta"][n:],
        push=coeffs["push"],
        spin=coeffs["spin"][:n],
        spin_wheel=coeffs["spin"][n:],
        wheel_max=WHEEL_MAX,
        degree=degree,
        source=(
            f"hopper fit-dfphc: degree {degree}, {len(rows)} simulated stances "
            f"(firmware-timed push, wheel +-{WHEEL_MAX:.0f} rad/s), {int(keep.sum())} used; "
            f"theta rms "
            f"{out['theta_rms']:.4f} rad, push rms {out['push_rms']:.2f} rad, next wheel "
            f"speed rms {out['spin_rms']:.1f} rad/s"
        ),
    )
    lin = dict(zip(theta_monomials(degree), model.theta, strict=True))
    out["theta_linear_v_ix"] = lin[(1, 0, 0, 0)]
    out["theta_linear_v_tx"] = lin[(0, 0, 1, 0)]
    return model, out


@dataclass(frozen=True, kw_only=True)
class FitDfphcOptions:
    """``hopper fit-dfphc``'s options."""

    out: str | None = None
    """Coefficient file (None: the committed one, ``DEFAULT_OUT``)."""
    processes: int | None = None
    """Worker processes for the sweep (None: one per core)."""
    rows: str | None = None
    """The simulated stances (.npy): read if the file exists, else simulated and saved."""
    degree: int = 5
    """Polynomial degree of the fit."""


def run_fit_dfphc(options: FitDfphcOptions) -> int:
    """``hopper fit-dfphc``: sweep (or read) stances, fit, write the coefficients."""
    rows_file = Path(options.rows) if options.rows else None
    if rows_file is not None and rows_file.exists():
        rows = np.load(rows_file)
        print(f"read {len(rows)} stances from {rows_file}")
    else:
        rows = sweep(options.processes)
        if rows_file is not None:
            np.save(rows_file, rows)
    model, report = fit(rows, options.degree)
    out = Path(options.out) if options.out else DEFAULT_OUT
    out.write_text(model.to_json() + "\n")
    print(f"wrote {out}")
    print(f"stances simulated {report['stances']}, used {report['used']}")
    print(f"f_theta residual rms {report['theta_rms']:.4f} rad, p95 {report['theta_p95_abs']:.4f}")
    print(f"f_push  residual rms {report['push_rms']:.2f} rad, p95 {report['push_p95_abs']:.2f}")
    print(f"f_spin  residual rms {report['spin_rms']:.2f} rad/s, p95 {report['spin_p95_abs']:.2f}")
    print("linear terms of f_theta      ours      thesis eq. 2.1")
    print(f"  v_ix                    {report['theta_linear_v_ix']:+.4f}   -0.2071")
    print(f"  v_tx                    {report['theta_linear_v_tx']:+.4f}   +0.0780")
    return 0
