"""The fast layer's parameters (:class:`FirmwareParams`), SI units, each with its thesis
source: the 1 kHz loop, touchdown and liftoff detection, standing and leaping (chapter 4), and
the motion-capture setup of chapter 2. Split from :mod:`.firmware` to keep that module a
readable phase machine."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .leaning import LeaningParams
from .leg_model import LegParams
from .observer import ObserverParams

__all__ = ["FirmwareParams"]


@dataclass(frozen=True)
class FirmwareParams:
    """Fast-loop parameters (SI)."""

    leg: LegParams = field(default_factory=LegParams)
    """The firmware's model of the leg (lookup tables, spring)."""
    observer: ObserverParams = field(default_factory=ObserverParams)
    """Stance observer gains and model."""
    gravity: float = 9.81
    """g, m/s^2."""
    tick: float = 0.001
    """Control period, s (1 kHz)."""
    attitude_every: int = 2
    """Ticks per attitude integration step (2 -> 500 Hz)."""
    td_leg_length: float = 0.2275
    """Leg length held in flight, m."""
    kp_pitch: float = 0.25
    """Flight pitch PD proportional gain, N m/rad."""
    kd_pitch: float = 0.016
    """Flight pitch PD derivative gain, N m s/rad."""
    kd_tail_brake: float = 1.5e-3
    """Stance tail brake on the wheel speed, N m s/rad (section 2.2)."""
    land_pitch_offset: float = 0.0
    """Added to eq. 4.12's touchdown angle in land mode, rad. Salto-1P needed -1 degree
    against its leg motor's retraction kick (section 4.3); this simulated robot's balance window
    is centred without it (``hopper experiment landing-limits``)."""
    balance_pole: float = -12.0
    """Triple closed-loop pole of the leaning controller when standing, 1/s (section 4.3:
    -12 crouched, -9 with the leg extended)."""
    balance_pole_extended: float = -9.0
    """The same pole once the leg is at least partially extended, 1/s (section 4.3)."""
    extended_margin: float = 0.02
    """The leg counts as extended beyond r_min plus this, m."""
    land_leg_slope: float = -10.0
    """Eq. 4.20, the leg after apex in a landing flight: ``q3c = slope v_z + offset``, rad of
    leg motor per m/s. Salto-1P's constants, kept: this leg motor spans a like range (0 rad
    crouched to 53 rad extended), and they give the held 0.2275 m leg at v_z ~ -2.3 m/s."""
    land_leg_offset: float = 25.0
    """Eq. 4.20's offset, rad."""
    leap_liftoff_leg: float = 0.223
    """CG-to-foot distance at a leap's liftoff, m (the jump planner's r at liftoff; measured
    with ``hopper experiment leap-targets``, where eq. 4.6 assumes r_max = 0.234)."""
    leap_coupling_correction: bool = False
    """Add eq. 4.21's adjusted lean ``-sign(v_xc) G_omega3 (q3c - 30)`` (eq. 4.22's G_omega3
    from Table 4.1, ~5e-4) to forward leaps. Off: this robot's push disturbs the lean
    differently from Salto-1P's (a forward kick whatever the lean, and a lean reached short on
    soft pushes and long on hard ones); with it ``hopper experiment leap-grid
    --coupling-correction`` measured a launch angle error of 0.0055 rad mean / 0.0112 std
    (0.0009 / 0.0101 without) and a vx error std of 0.042 m/s (0.025)."""
    leap_push_slope: float = 14.6
    """Leap push-off, eq. 4.19's form ``push = slope r_c + offset``: rad of leg motor per m/s
    of liftoff leg speed, measured on this simulated robot (Salto-1P: 17)."""
    leap_push_offset: float = 13.1
    """Eq. 4.19's offset, rad (Salto-1P: 18.5)."""
    leap_push_delay: tuple[tuple[float, float], ...] = (
        (30.0, 0.145),
        (50.0, 0.115),
        (70.0, 0.102),
        (84.0, 0.097),
    )
    """Measured time from the leg motor's start to liftoff, by push angle (rad, s): the leg
    motor starts this long before the planned liftoff (Salto-1P: ~0.14 s)."""
    leaning: LeaningParams = field(default_factory=LeaningParams)
    """Mass properties for the leaning controller (Table 4.1)."""
    tail_torque_max: float = 0.045
    """Tail torque command limit, N m (stall torque)."""
    td_twist: float = 0.05
    """Spring twist that signals touchdown, rad."""
    lo_twist: float = 0.01
    """Spring twist below which the leg is unloaded, rad."""
    lo_extension_margin: float = 0.002
    """Leg within this of full extension counts as extended (liftoff), m."""
    lockout: float = 0.25
    """No touchdown for this long after liftoff, s (the lab firmware used 0.3 s)."""
    min_stance: float = 0.005
    """No liftoff before this time into stance, s."""
    estop_angle: float = math.radians(60.0)
    """|pitch| beyond which the firmware cuts the actuators, rad."""
    stand_leg_length: float = 0.095
    """Rest leg length when standing, m: crouched near r_min, as chapter 4 balances and
    launches (the inertia about the foot is smallest there, so the wheel can lean the robot)."""
    stand_damping: float = 0.01
    """Rest-length change per leg rate when standing, s (a virtual damper on the leg; the
    thesis emulated 1.5 N s/m by force control). Light: a stiffer one narrowed the
    balanced-landing window, a missing one shortened leaps (``hopper experiment
    landing-limits``, ``leap-targets``)."""
    offset_observer: bool = True
    """Run the balance offset observer while standing (section 4.2)."""
    offset_observer_tau: float = 0.5
    """Its time constant, s: slow beside the -12 1/s balance poles (the drift is slow)."""
    offset_observer_delay: float = 0.3
    """It starts this long after the robot begins to stand, s, so that the landing's own
    angular momentum is not read as an offset."""
    offset_observer_limit: float = 0.1
    """Largest offset it may estimate, rad."""
    stand_max_speed: float = 0.1
    """Stopping: keep hopping toward vx = 0 until |vx| at touchdown is below this, m/s."""
    stand_push: float = 36.0
    """Push-off motor angle above the standing angle to hop again from standing, rad."""
    motor_angle_max: float = 84.0
    """Largest leg motor command, rad."""
    gyro_bias_gain: float = 0.0
    """Integral gain of the gyro bias estimate on the SHOVE corrections, 1 (0: the thesis'
    estimator, no bias estimate; :func:`.attitude.gyro_bias_from_correction`)."""
    gyro_bias_limit: float = math.radians(2.0)
    """Largest gyro bias it may estimate, rad/s (far above the calibrated bias left after the
    lab's at-rest calibration, 0.02 deg/s, and the 0.1 deg/s/g g-sensitivity of a stance)."""
    liftoff_after_correction: bool = False
    """True: the flight's velocity is the liftoff velocity evaluated again with the pitch
    SHOVE has just corrected (False: the thesis, where the estimate before the correction
    flies on)."""
    align_stance: int = 0
    """The hop after a reset (1: the first touchdown) whose stance gives the leg's axis in the
    accelerometer's frame, to correct the initial attitude with (0: never, the thesis'
    estimator). The initial estimate is the accelerometer's tilt at rest (section 3.2,
    "Initial Attitude Estimate"), which is the IMU's, not the leg's: its mounting error and
    the accelerometer's cross-axis error (degrees, docs/experiments.md, "Sensor models") go
    into it. The thesis removes them by standing up on the toe and balancing before the first
    hop; a robot that starts hopping at once can read them in stance instead, where the
    spring's force on the body acts along the leg (the stance model of section 3.2, "Velocity
    Estimation", which neglects forces perpendicular to the leg): the specific force's
    direction in the accelerometer's frame is then the leg's axis, and the same errors bend it
    as they bent gravity at rest. So the pitch estimate drops by that direction's angle,
    ``atan2(-sum a_x, sum a_z)`` over the stance (:attr:`align_after`,
    :attr:`align_force`), at that liftoff, where SHOVE makes no correction. Not the first
    touchdown: a soft landing from rest, it read +0.7 degrees beyond the mounting error (mean
    of seeds 0-11, realistic sensors), the next hop -0.02 (std 0.19)."""
    align_after: float = 0.025
    """Accelerometer samples for :attr:`align_stance` from this long after touchdown, s: the
    landing's ringing (8 ms decay, docs/experiments.md "Sensor models"; section 3.1) is over."""
    align_force: tuple[float, float] = (3.0 * 9.81, 15.0 * 9.81)
    """... and of a specific force within these (m/s^2): well loaded, below the +-16 g full
    scale (a clipped axis would bend the direction)."""
    shock_median: int = 0
    """Samples of the running median that takes a landing shock's ringing out of the pitch
    estimate (0: none, the thesis' estimator). Thesis section 3.1: the landings' vibrations
    are large enough to saturate the gyro; rung at a chassis mode far faster than the body
    turns (180 Hz here, 5.5 samples a period, against the stance's ~15 Hz), the rate the
    gyro reports departs from the body's in a way a median over one period of samples does
    not follow, while a ramp's median is its middle sample. In the stance's first
    :attr:`shock_window` the departures from the median centred on each sample are summed and
    that angle is taken out of the estimate at the window's end (or at liftoff). Seven samples:
    a ring's net angle 0.41 -> 0.19 degrees std (five: 0.24; nine: 0.21; seeds 10-15,
    realistic sensors); the sum of ideal sensors' departures is noise."""
    shock_window: float = 0.03
    """Length of a landing shock's window after touchdown, s (the ringing decays in 8 ms on
    realistic sensors, docs/experiments.md "Sensor models")."""
    foothold_height_gate: float = 0.08
    """Onboard estimation in foothold mode: the foot's height at a touchdown is taken from
    the foothold the flight aimed at when the dead-reckoned height is within this, per flight
    since the height was last known, of the foothold's (m per flight; 0: never, dead
    reckoning alone). Why: the planner puts the coming touchdown at the foothold's height
    (section 2.2, "Velocity Planner": the flight from p_l to p_t) while the CG height it
    measures that against is dead-reckoned, and nothing stops dead reckoning drifting in z
    (the liftoff vz estimate reads a few cm/s high, section 3.3's rigid floor: ~3 cm of height
    per hop); after a few hops the touchdown velocity it plans with is off by ~0.5 m/s and the
    jumps onto the chair fall short (docs/experiments.md, "Chair and desk"). A surface
    touched is a measurement of the foot's height, as the foothold is not of its horizontal
    position. The gate keeps a touchdown beside the foothold (on the ground below the seat, on
    the desk beyond it: 0.29 m or more in this course) on dead reckoning; it grows with the
    flights since the height was last known (the reset's drop, or the last foothold taken),
    as the dead-reckoned height's error does."""
    plan_every: int = 5
    """Ticks between brain evaluations in flight (5 -> 200 Hz)."""
    mocap: bool = False
    """True: position, velocity and attitude come from :meth:`OnboardController.on_mocap`."""
    mocap_attitude_noise: float = 0.0
    """With mocap: std of an attitude error drawn anew at each liftoff, rad (chapter 2's
    random walk saw touchdown-angle errors of ~0.58 degrees std)."""
