"""Sensors as the robot's firmware reads them (thesis section 3.2; Table 4.1 notes).

Salto-1P reads an IMU (rate gyro +-2000 deg/s and accelerometer +-16 g, 16-bit) and three
14-bit magnetic encoders: leg linkage (crank), leg motor and tail. This module turns the
simulator's true quantities into those readings: white noise, a per-run gyro bias, saturation
at full scale and quantisation to the converter's least significant bit. The spring twist is
not a separate sensor: firmware computes it from the motor and leg encoders, and so do we.

Two models (``SENSOR_MODELS``): "ideal" (the above only: :class:`SensorParams` defaults) and
"realistic" (:meth:`SensorParams.realistic`), which adds the imperfections of an MPU-6000 /
ICM-20602 class IMU on a hopping robot, each drawn per run from the seed: gyro scale-factor
error, accelerometer cross-axis sensitivity, gyro bias random walk, gyro g-sensitivity,
ringing of the chassis after each touchdown impact (thesis section 3.1: "large vibrations
induced by the high-impact landing"; shocks can saturate the gyro), IMU-to-leg misalignment
and encoder zero offsets. :func:`use_sensor_model` picks the model new ``SimParams`` get.

Per-tick code: ``math`` and ``random.Random`` only (no numpy on scalars, see
docs/architecture.md, "Libraries"). The random generator is the simulation's seeded one, so a
seed fixes every noise sample; its white noise is drawn in blocks (:mod:`._noise`).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from ._noise import normal_draws

__all__ = [
    "REST_GRAVITY",
    "SENSOR_MODELS",
    "SensorParams",
    "SensorReading",
    "Sensors",
    "default_sensor_params",
    "quantise",
    "sensor_model",
    "use_sensor_model",
]

_TWO_PI = 2.0 * math.pi
_G = 9.81
REST_GRAVITY = _G
"""The specific force at rest the gyro's g-sensitivity acts from (its bias was calibrated
there), m/s^2."""


@dataclass(frozen=True)
class SensorParams:
    """Sensor ranges, resolutions and noise (SI units). Noise 0 gives exact, quantised readings."""

    gyro_range: float = math.radians(2000.0)
    """Gyro full scale, rad/s (+-2000 deg/s)."""
    gyro_bits: int = 16
    """Gyro converter resolution, bits."""
    gyro_noise: float = math.radians(0.1)
    """Gyro white noise std per sample, rad/s (~0.1 deg/s at 1 kHz, MPU-6000 class)."""
    gyro_bias_std: float = math.radians(0.02)
    """Std of the constant per-run gyro bias left after the at-rest calibration (the lab's
    0xA4 gyro-bias command), rad/s: 0.02 deg/s, so that without SHOVE a 5 degree error stays
    put for tens of seconds, as in Fig. 3.6."""
    accel_range: float = 16.0 * 9.81
    """Accelerometer full scale, m/s^2 (+-16 g)."""
    accel_bits: int = 16
    """Accelerometer converter resolution, bits."""
    accel_noise: float = 0.04
    """Accelerometer white noise std per sample, m/s^2."""
    encoder_bits: int = 14
    """Magnetic encoder resolution per turn (leg crank, leg motor, tail), bits."""

    # --- imperfections ("realistic"; 0 = absent). Per-run values are drawn from the seed. ---
    gyro_scale_tolerance: float = 0.0
    """Gyro scale-factor error, fraction, drawn uniform in +-this per run (MPU-6000 datasheet:
    sensitivity scale factor tolerance +-3 %; realistic 0.03)."""
    accel_cross_axis_tolerance: float = 0.0
    """Accelerometer cross-axis sensitivity, fraction of each other axis, drawn uniform in
    +-this per pair of axes (MPU-6000 / ICM-20602: +-2 %; realistic 0.02). The planar robot
    has two pairs (x from z, z from x); the 3D one (``sim3d.Sensors3d``) all six."""
    gyro_cross_axis_tolerance: float = 0.0
    """Gyro cross-axis sensitivity, fraction of each other axis' rate, drawn uniform in +-this
    per pair of axes (MPU-6000: +-2 %; realistic 0.02). It multiplies the roll and yaw rates,
    zero on the planar robot: only the 3D sensors (``sim3d.Sensors3d``) draw it."""
    gyro_rate_random_walk: float = 0.0
    """Gyro bias random walk, rad/s per sqrt(s) (rate random walk plus the in-run drift as
    the motors warm the board; MPU-6000 class Allan deviations put the bias instability near
    0.005 deg/s, its temperature coefficient at +-0.03 deg/s/K over a few kelvin in a run;
    realistic 0.006 deg/s/sqrt(s), calibrated on Fig. 3.7, docs/experiments.md)."""
    gyro_g_sensitivity: float = 0.0
    """Gyro linear-acceleration sensitivity, rad/s per g, drawn uniform in +-this per in-plane
    axis, acting on the specific force minus the 1 g it had when the bias was calibrated at
    rest (MPU-6000 datasheet: 0.1 deg/s/g; realistic 0.1 deg/s/g). At the 14 g of stance
    (Fig. 1.4) that is up to 1.3 deg/s for 70 ms, every hop."""
    ring_trigger: float = 4.0 * _G
    """Specific force magnitude that starts the impact ringing, m/s^2 (4 g: above the 1 g at
    rest and in flight's 0 g, below the ~14 g of stance, Fig. 1.4); re-armed below 2 g."""
    ring_gyro_amplitude: float = 0.0
    """Gyro ringing amplitude after a touchdown impact, rad/s (drawn in [0.5, 1] x this, with
    a random phase, per impact). Thesis section 3.1: landing vibrations large enough that
    shocks can saturate the +-2000 deg/s gyro; realistic 800 deg/s (calibrated on Fig. 3.7)."""
    ring_roll_yaw_fraction: float = 1.0
    """3D sensors only: the roll and yaw gyros' ringing amplitude after an impact, as a
    fraction of the pitch gyro's (each axis its own draw in [0.5, 1] and phase). No figure
    separates the axes; the thesis' roll and pitch errors are alike (Fig. 3.7: 0.91 and 1.10
    degrees std), so the same law on every axis (1)."""
    ring_accel_amplitude: float = 0.0
    """Accelerometer ringing amplitude along b_z after a touchdown impact, m/s^2 (realistic
    8 g: on top of the stance's ~14 g it saturates the 16 g accelerometer, section 3.1)."""
    ring_frequency: float = 180.0
    """Chassis ringing frequency, Hz (a carbon-fibre frame mode below the 500 Hz Nyquist
    limit of the 1 kHz samples; estimate, no figure gives it)."""
    ring_decay: float = 0.008
    """Ringing decay time constant, s (a few cycles, gone well within the 70 ms stance)."""
    imu_misalignment_std: float = 0.0
    """Std of the IMU-to-leg misalignment about y, rad, per run (hand-assembled board;
    section 3.5: the estimator compensates small IMU mounting angle errors; realistic 1 deg).
    It tilts the accelerometer reading, hence the initial attitude, by that angle."""
    encoder_offset_std: float = 0.0
    """Std of each encoder's zero offset (crank, motor, tail), rad, per run (zero set by hand
    at calibration; realistic 0.5 deg, about 23 LSB of the 14-bit encoder)."""

    @classmethod
    def realistic(cls) -> SensorParams:
        """The "realistic" model: ideal's noise plus the imperfections above at the values
        their docstrings give (MPU-6000 / ICM-20602 class datasheets; thesis section 3.1)."""
        return cls(
            gyro_scale_tolerance=0.03,
            accel_cross_axis_tolerance=0.02,
            gyro_cross_axis_tolerance=0.02,
            gyro_rate_random_walk=math.radians(0.006),
            gyro_g_sensitivity=math.radians(0.1) / _G,
            ring_gyro_amplitude=math.radians(800.0),
            ring_accel_amplitude=8.0 * _G,
            imu_misalignment_std=math.radians(1.0),
            encoder_offset_std=math.radians(0.5),
        )

    @property
    def imperfect(self) -> bool:
        """True if any imperfection is on (their per-run values are then drawn)."""
        return any(
            (
                self.gyro_scale_tolerance,
                self.accel_cross_axis_tolerance,
                self.gyro_cross_axis_tolerance,
                self.gyro_rate_random_walk,
                self.gyro_g_sensitivity,
                self.ring_gyro_amplitude,
                self.ring_accel_amplitude,
                self.imu_misalignment_std,
                self.encoder_offset_std,
            )
        )


SENSOR_MODELS = {"ideal": SensorParams, "realistic": SensorParams.realistic}
"""Sensor model name -> SensorParams factory (``--sensors`` of every experiment)."""

_model = ["ideal"]


def use_sensor_model(name: str) -> None:
    """Make NAME ("ideal" or "realistic") the sensors every new ``SimParams()`` gets."""
    if name not in SENSOR_MODELS:
        raise ValueError(f"unknown sensor model {name!r}: one of {', '.join(SENSOR_MODELS)}")
    _model[0] = name


def sensor_model() -> str:
    """The model :func:`default_sensor_params` builds ("ideal" unless changed)."""
    return _model[0]


def default_sensor_params() -> SensorParams:
    """SensorParams of the current model (``SimParams.sensors``' default)."""
    return SENSOR_MODELS[_model[0]]()


@dataclass(slots=True)
class SensorReading:
    """One firmware sample (the simulation reuses one instance per tick: copy to keep).

    Body frame of the planar robot: b_x forward in the sagittal plane, b_z from foot to head,
    b_y = world y (left). Rotations about +y.

    Attributes:
        t: sample time, s.
        gyro_y: body rate about +y, rad/s (noise, bias, saturation, 16-bit).
        accel_x: specific force along b_x, m/s^2 (what the accelerometer reads; +-16 g).
        accel_z: specific force along b_z, m/s^2 (+g standing still upright).
        crank_angle: leg linkage encoder, rad (14-bit; zero crouched).
        motor_angle: leg motor encoder, multi-turn, rad (14-bit per turn).
        tail_angle: reaction wheel encoder relative to the chassis about +y, multi-turn, rad.
        spring_twist: motor_angle / G - crank_angle, rad (derived, as firmware does).
    """

    t: float = 0.0
    gyro_y: float = 0.0
    accel_x: float = 0.0
    accel_z: float = 9.81
    crank_angle: float = 0.0
    motor_angle: float = 0.0
    tail_angle: float = 0.0
    spring_twist: float = 0.0


def _converter(full_scale: float, bits: int) -> tuple[float, float, float]:
    """(lower limit, upper limit, LSB) of a converter of ``bits`` over +-``full_scale``: a
    reading saturates to [-full_scale, full_scale - LSB] and rounds to the LSB, 2 full_scale
    / 2^bits."""
    lsb = 2.0 * full_scale / (1 << bits)
    return -full_scale, full_scale - lsb, lsb


class Sensors:
    """Samples :class:`SensorReading` from true quantities with seeded noise."""

    def __init__(self, params: SensorParams, rng: random.Random, gear_ratio: float) -> None:
        self.params = params
        self._rng = rng
        self._gear = gear_ratio
        self.gyro_bias = rng.gauss(0.0, params.gyro_bias_std) if params.gyro_bias_std else 0.0
        """This run's gyro bias, rad/s (it random-walks with ``gyro_rate_random_walk``)."""
        self._enc_lsb = _TWO_PI / (1 << params.encoder_bits)
        self.reading = SensorReading()
        # per-run imperfections, from their own generator (seeded from the run's) so that the
        # ideal model's draws stay what they were
        p = params
        self._imperfect = p.imperfect
        self.gyro_scale = 1.0
        self.accel_cross = (0.0, 0.0)
        self.g_sensitivity = (0.0, 0.0)
        self.misalignment = 0.0
        self.encoder_offsets = (0.0, 0.0, 0.0)
        self._ring_t0 = -math.inf
        self._ring = (0.0, 0.0, 0.0)  # gyro amplitude, accel amplitude, phase
        self._ring_armed = False
        self._t_last: float | None = None
        if self._imperfect:
            r = random.Random(rng.getrandbits(64))
            self._irng = r
            self.gyro_scale = 1.0 + r.uniform(-1.0, 1.0) * p.gyro_scale_tolerance
            cx = p.accel_cross_axis_tolerance
            self.accel_cross = (r.uniform(-cx, cx), r.uniform(-cx, cx))
            gs = p.gyro_g_sensitivity
            self.g_sensitivity = (r.uniform(-gs, gs), r.uniform(-gs, gs))
            self.misalignment = r.gauss(0.0, p.imu_misalignment_std)
            e = p.encoder_offset_std
            self.encoder_offsets = (r.gauss(0.0, e), r.gauss(0.0, e), r.gauss(0.0, e))
            self._cos_m = math.cos(self.misalignment)
            self._sin_m = math.sin(self.misalignment)
        # the converters' saturation and LSB, once; the white noise from the run's
        # generator in blocks (sim2d._noise: the same draws as rng.gauss, ~25x cheaper a draw)
        self._gyro_q = _converter(p.gyro_range, p.gyro_bits)
        self._accel_q = _converter(p.accel_range, p.accel_bits)
        self.noise = normal_draws(rng)
        """Standard normal draws of the run's generator, in order: every draw the simulation
        takes from that generator after this point goes through here (next(noise))."""

    def read(
        self,
        t: float,
        rate_y: float,
        specific_force_x: float,
        specific_force_z: float,
        crank_angle: float,
        motor_angle: float,
        tail_angle: float,
    ) -> SensorReading:
        """Sample all sensors from true values (rad/s, body-frame m/s^2, rad). Reuses one object."""
        p = self.params
        r = self.reading
        r.t = t
        ax = specific_force_x
        az = specific_force_z
        if self._imperfect:
            rate_y, ax, az = self._imperfections(t, rate_y, ax, az)
            o = self.encoder_offsets
            crank_angle += o[0]
            motor_angle += o[1]
            tail_angle += o[2]
        w = rate_y + self.gyro_bias
        if p.gyro_noise:
            w += next(self.noise) * p.gyro_noise
        r.gyro_y = quantise(w, self._gyro_q)
        if p.accel_noise:
            ax += next(self.noise) * p.accel_noise
            az += next(self.noise) * p.accel_noise
        q = self._accel_q
        r.accel_x = quantise(ax, q)
        r.accel_z = quantise(az, q)
        self._read_encoders(r, crank_angle, motor_angle, tail_angle)
        return r

    def _read_encoders(
        self, r: SensorReading, crank_angle: float, motor_angle: float, tail_angle: float
    ) -> None:
        """The three encoders (rad, true) into ``r``: 14-bit, and the spring twist from them."""
        lsb = self._enc_lsb
        r.crank_angle = round(crank_angle / lsb) * lsb
        r.motor_angle = round(motor_angle / lsb) * lsb
        r.tail_angle = round(tail_angle / lsb) * lsb
        r.spring_twist = r.motor_angle / self._gear - r.crank_angle

    def _walk_bias(self, t: float) -> float:
        """Advance the gyro bias' random walk to ``t`` (s); the step's std (rad/s, 0: none),
        for the other axes of a 3-axis gyro to walk by as much."""
        p = self.params
        sigma = 0.0
        if self._t_last is not None and p.gyro_rate_random_walk and t > self._t_last:
            sigma = p.gyro_rate_random_walk * math.sqrt(t - self._t_last)
            self.gyro_bias += self._irng.gauss(0.0, sigma)
        self._t_last = t
        return sigma

    def _ring_osc(self, t: float, magnitude: float) -> float | None:
        """The impact ringing's oscillation at ``t`` (s) given the specific force's magnitude
        (m/s^2): ``exp(-age / decay) sin(2 pi f age + phase)``, None outside a ring. A ring
        starts when the magnitude first exceeds ``ring_trigger`` (re-armed below 2 g), with
        its amplitude factor and phase drawn then (``_ring``: gyro and accelerometer
        amplitudes, phase)."""
        p = self.params
        if self._ring_armed and magnitude > p.ring_trigger:
            r = self._irng
            self._ring_armed = False
            self._ring_t0 = t
            k = r.uniform(0.5, 1.0)
            self._ring = (
                k * p.ring_gyro_amplitude,
                k * p.ring_accel_amplitude,
                r.uniform(0.0, _TWO_PI),
            )
        elif magnitude < 2.0 * _G:
            self._ring_armed = True
        age = t - self._ring_t0
        if age < 6.0 * p.ring_decay:
            env = math.exp(-age / p.ring_decay)
            return env * math.sin(_TWO_PI * p.ring_frequency * age + self._ring[2])
        return None

    def _imperfections(
        self, t: float, rate_y: float, fx: float, fz: float
    ) -> tuple[float, float, float]:
        """The realistic model's gyro rate and accelerometer axes before noise and the
        converter (scale, g-sensitivity, bias walk, impact ringing, misalignment, cross axis)."""
        self._walk_bias(t)
        # the IMU is tilted by the misalignment relative to the leg's body frame
        c, s = self._cos_m, self._sin_m
        fx, fz = c * fx - s * fz, s * fx + c * fz
        gx, gz = self.g_sensitivity
        w = self.gyro_scale * rate_y + gx * fx + gz * (fz - _G)
        # impact ringing: starts when the specific force first exceeds ring_trigger
        osc = self._ring_osc(t, math.hypot(fx, fz))
        if osc is not None:
            ag, aa, _ = self._ring
            w += ag * osc
            fz += aa * osc
        cx, cz = self.accel_cross
        return w, fx + cx * fz, fz + cz * fx


def quantise(value: float, converter: tuple[float, float, float]) -> float:
    """``value`` saturated to the converter's (lower, upper) limits and rounded to its LSB."""
    lo, hi, lsb = converter
    value = hi if value > hi else lo if value < lo else value
    return round(value / lsb) * lsb
