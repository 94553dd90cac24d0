"""Sensors as the robot's firmware reads them (thesis section 3.2; Table 4.1 notes).

Salto-1P reads an IMU (rate gyro +-2000 deg/s and accelerometer +-16 g, 16-bit) and three
14-bit magnetic encoders: leg linkage (crank), leg motor and tail. This module turns the
simulator's true quantities into those readings: white noise, a per-run gyro bias, saturation
at full scale and quantisation to the converter's least significant bit. The spring twist is
not a separate sensor: firmware computes it from the motor and leg encoders, and so do we.

Per-tick code: ``math`` and ``random.Random`` only (no numpy on scalars, see
docs/architecture.md, "Libraries"). The random generator is the simulation's seeded one, so a
seed fixes every noise sample.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

__all__ = ["SensorParams", "SensorReading", "Sensors"]

_TWO_PI = 2.0 * math.pi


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


def _quantise(value: float, full_scale: float, bits: int) -> float:
    """Saturate to +-full_scale and round to the converter's LSB (2 full_scale / 2^bits)."""
    lsb = 2.0 * full_scale / (1 << bits)
    top = full_scale - lsb
    if value > top:
        value = top
    elif value < -full_scale:
        value = -full_scale
    return round(value / lsb) * lsb


class Sensors:
    """Samples :class:`SensorReading` from true quantities with seeded noise."""

    def __init__(self, params: SensorParams, rng: random.Random, gear_ratio: float) -> None:
        self.params = params
        self._rng = rng
        self._gear = gear_ratio
        self.gyro_bias = rng.gauss(0.0, params.gyro_bias_std) if params.gyro_bias_std else 0.0
        """This run's gyro bias, rad/s."""
        self._enc_lsb = _TWO_PI / (1 << params.encoder_bits)
        self.reading = SensorReading()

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
        g = self._rng.gauss
        r = self.reading
        r.t = t
        w = rate_y + self.gyro_bias
        if p.gyro_noise:
            w += g(0.0, p.gyro_noise)
        r.gyro_y = _quantise(w, p.gyro_range, p.gyro_bits)
        ax = specific_force_x
        az = specific_force_z
        if p.accel_noise:
            ax += g(0.0, p.accel_noise)
            az += g(0.0, p.accel_noise)
        r.accel_x = _quantise(ax, p.accel_range, p.accel_bits)
        r.accel_z = _quantise(az, p.accel_range, p.accel_bits)
        lsb = self._enc_lsb
        r.crank_angle = round(crank_angle / lsb) * lsb
        r.motor_angle = round(motor_angle / lsb) * lsb
        r.tail_angle = round(tail_angle / lsb) * lsb
        r.spring_twist = r.motor_angle / self._gear - r.crank_angle
        return r
