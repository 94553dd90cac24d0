"""What the simulation reports: truth, the robot's estimate, one record per hop, logs."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from onboard.phase import Phase

__all__ = ["EstimateSample", "HopRecord", "Log", "TruthSample"]


@dataclass(frozen=True)
class TruthSample:
    """Ground truth at time ``t`` (s).

    ``x``, ``z``, ``vx``, ``vz``: position (m) and velocity (m/s) of the whole robot's CG
    (chassis + wheel + foot), world x forward, z up. ``pitch`` (rad): chassis rotation about
    world +y; positive tilts the body's foot-to-head axis toward +x, i.e. puts the foot BEHIND
    the CG (foot_x ~ x - leg_length sin(pitch)); ``pitch_rate`` its derivative (rad/s).
    ``leg_length``: chassis CG to foot centre along the leg axis (m). ``tail_angle``: wheel
    angle relative to the chassis about +y (rad). ``motor_angle``: leg motor angle, motor side
    (rad). ``spring_twist``: leg spring twist (rad, positive loaded). ``foot_x``, ``foot_z``:
    toe contact point (lowest point of the toe circle, m; foot_z = 0 on flat ground).
    ``in_stance``: toe touching terrain. ``fallen``: the chassis or heel touched the terrain
    (latched until reset).
    """

    t: float
    x: float
    z: float
    pitch: float
    pitch_rate: float
    vx: float
    vz: float
    leg_length: float
    tail_angle: float
    motor_angle: float
    spring_twist: float
    foot_x: float
    foot_z: float
    in_stance: bool
    fallen: bool


@dataclass(frozen=True)
class EstimateSample:
    """What the robot believes at ``t`` (s).

    ``phase``: the controller's :class:`onboard.phase.Phase` (IDLE: e-stop). ``x``, ``z``
    (m), ``vx``, ``vz`` (m/s): CG estimate (until the onboard estimator exists: the true CG).
    ``pitch`` (rad, convention of :class:`TruthSample`): the attitude the controller uses,
    truth plus noise plus any injected error. ``leg_length`` (m): from the leg encoder.
    ``hops``: touchdowns counted by the controller.
    """

    t: float
    phase: Phase
    x: float
    z: float
    pitch: float
    vx: float
    vz: float
    leg_length: float
    hops: int


@dataclass(frozen=True)
class HopRecord:
    """One record per touchdown detected by the controller.

    ``t`` (s): touchdown time; ``hop``: controller hop index (1 = first touchdown);
    ``foot_x``, ``foot_z`` (m): toe contact point at touchdown; ``td_angle_cmd``, ``td_angle``
    (rad): commanded and achieved touchdown pitch. The following describe the stance and the
    flight that led to this touchdown (NaN for the first touchdown after start/reset):
    ``vx_liftoff``, ``vz_liftoff`` (m/s): true CG velocity at the previous physical liftoff;
    ``stance_duration`` (s): foot-ground contact time of the previous stance;
    ``peak_accel`` (m/s^2): peak leg force over chassis+wheel mass in that stance (what the
    chassis accelerometer reads along the leg); ``apex_z`` (m): highest CG height in the flight
    that ended here; ``liftoff_z`` (m): CG height at that flight's liftoff. With the onboard
    stack: ``target_x``, ``target_z`` (m): the foothold that flight aimed at (NaN in velocity
    mode); ``shove_correction`` (rad): SHOVE's correction after the previous liftoff;
    ``vx_liftoff_est``, ``vz_liftoff_est`` (m/s): the stack's estimate of that liftoff velocity;
    ``vx_cmd``, ``vz_cmd`` (m/s): the takeoff velocity the stack planned for that stance.
    ``slip`` (m): how far the toe travelled along x between that stance's first and last
    contact (world frame: on a moving platform it includes the platform's travel).
    ``td_angle_est`` (rad): its pitch estimate at this touchdown (``td_angle_est - td_angle``
    is the estimate's error there, before the landing shock rings the gyro).
    ``td_angle_injected`` (rad): the error added to the motion-capture attitude in the flight
    that ended here (chapter 2's touchdown-angle noise; 0 without it). The tail holds the
    estimate at the command, so the true touchdown angle is off the command by minus this.
    """

    t: float
    hop: int
    foot_x: float
    foot_z: float
    vx_liftoff: float
    vz_liftoff: float
    td_angle_cmd: float
    td_angle: float
    stance_duration: float
    peak_accel: float
    apex_z: float
    liftoff_z: float
    target_x: float = float("nan")
    target_z: float = float("nan")
    shove_correction: float = 0.0
    vx_liftoff_est: float = float("nan")
    vz_liftoff_est: float = float("nan")
    vx_cmd: float = float("nan")
    vz_cmd: float = float("nan")
    slip: float = float("nan")
    td_angle_est: float = float("nan")
    td_angle_injected: float = 0.0


_TRUTH_FIELDS = tuple(f.name for f in fields(TruthSample))
_EST_FIELDS = tuple(f.name for f in fields(EstimateSample) if f.name != "phase")


class Log:
    """Truth and estimate sampled every ``every`` physics steps, read back as numpy arrays.

    Started with :meth:`sim2d.Simulation.start_log`; rows are kept in Python lists while the
    simulation runs (cheap appends) and converted on read.
    """

    def __init__(self, every: int, dt: float) -> None:
        self.every = every
        """Physics steps between samples."""
        self.period = every * dt
        """Sampling period, s."""
        self._truth: list[tuple] = []
        self._est: list[tuple] = []
        self._phase: list[str] = []

    def append(self, truth: TruthSample, est: EstimateSample) -> None:
        """Add one sample (called by the simulation)."""
        self._truth.append(tuple(truth.__dict__.values()))  # field order; astuple deep-copies
        e = tuple(est.__dict__.values())
        self._phase.append(e[1].label)
        self._est.append(e[:1] + e[2:])

    def __len__(self) -> int:
        return len(self._truth)

    def truth(self) -> dict[str, np.ndarray]:
        """Truth columns by :class:`TruthSample` field name (float64; flags as bool)."""
        a = np.array(self._truth, dtype=float).reshape(-1, len(_TRUTH_FIELDS))
        out = {name: a[:, i] for i, name in enumerate(_TRUTH_FIELDS)}
        out["in_stance"] = out["in_stance"].astype(bool)
        out["fallen"] = out["fallen"].astype(bool)
        return out

    def estimate(self) -> dict[str, np.ndarray]:
        """Estimate columns by :class:`EstimateSample` field name; ``phase`` as str array of
        :attr:`Phase.label` ("flight", "stance", "fallen", "idle")."""
        a = np.array(self._est, dtype=float).reshape(-1, len(_EST_FIELDS))
        out = {name: a[:, i] for i, name in enumerate(_EST_FIELDS)}
        out["hops"] = out["hops"].astype(int)
        out["phase"] = np.array(self._phase, dtype=str)
        return out
