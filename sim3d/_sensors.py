"""The 3D robot's sensors: a 3-axis gyro and accelerometer, and the planar robot's encoders,
with the planar robot's sensor model (``sim2d.Sensors``, ``sim2d.SensorParams``) on every axis.

:class:`Sensors3d` is a ``sim2d.Sensors``: the same parameters, converters (+-2000 deg/s and
+-16 g, 16-bit; 14-bit encoders), white noise, per-run bias, bias random walk, impact ringing
and encoder offsets. The sagittal channels (gyro about body y, accelerometer along body x and
z, the encoders) are the planar robot's, draw for draw from the run's generator: with the
motion in the x-z plane (roll = yaw = 0, no lateral force) a seed gives the planar readings.
What only three axes have is drawn from a second generator (``lateral``) so the planar draws
stay as they were: the roll and yaw gyros' bias, walk, scale and noise, the accelerometer's y
noise, every cross-axis term (now real: the gyro's +-2 % multiplies the roll and yaw rates),
the full 3x3 g-sensitivity, the misalignment about x and z, and the roll and yaw gyros' own
ringing (``ring_roll_yaw_fraction`` of the pitch gyro's amplitude law, each its own phase).

The misalignment is a rotation ``R_m = Ry(m_y) Rx(m_x) Rz(m_z)`` of the IMU in the leg's body
frame; the IMU reads ``R_m^T`` of the body's rate and specific force (about y alone: the planar
robot's tilt).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from sim2d import REST_GRAVITY, SensorParams, SensorReading, Sensors, normal_draws, quantise

_G = REST_GRAVITY
_TWO_PI = math.tau

__all__ = ["SensorReading3d", "Sensors3d"]


@dataclass(slots=True)
class SensorReading3d(SensorReading):
    """A :class:`sim2d.SensorReading` (gyro_y, accel_x, accel_z, the encoders) plus
    ``gyro_x``, ``gyro_z`` (body rates about +x and +z, rad/s) and ``accel_y`` (specific
    force along body +y, m/s^2), as the 3-axis IMU reads them."""

    gyro_x: float = 0.0
    gyro_z: float = 0.0
    accel_y: float = 0.0


def _uniform_matrix(r: random.Random, tol: float) -> tuple[float, ...]:
    """Six off-diagonal terms (xy, xz, yx, yz, zx, zy), each uniform in +-``tol``."""
    return tuple(r.uniform(-tol, tol) for _ in range(6))


class Sensors3d(Sensors):
    """Samples :class:`SensorReading3d` from the body's true rates and specific force.

    ``rng``: the run's generator (the planar channels, as :class:`sim2d.Sensors`);
    ``lateral``: the generator of what only three axes have (its own, so that the planar
    draws stay the planar robot's; default ``random.Random(0)``: pass the run's own)."""

    def __init__(
        self,
        params: SensorParams,
        rng: random.Random,
        gear_ratio: float,
        lateral: random.Random | None = None,
    ) -> None:
        super().__init__(params, rng, gear_ratio)
        self.reading = SensorReading3d()
        lat = lateral if lateral is not None else random.Random(0)
        self._lat = lat
        p = params
        b = p.gyro_bias_std
        self.gyro_bias_xz = (lat.gauss(0.0, b), lat.gauss(0.0, b)) if b else (0.0, 0.0)
        """This run's roll and yaw gyro biases, rad/s (walking as the pitch gyro's)."""
        self.gyro_scale_xz = (1.0, 1.0)
        self.gyro_cross = (0.0,) * 6
        """Gyro cross-axis terms (xy, xz, yx, yz, zx, zy): reading i gets term ij x rate j."""
        self.accel_cross_3d = (0.0,) * 6
        """Accelerometer cross-axis terms, the same order; xz and zx are the planar pair."""
        self.g_sensitivity_3d = ((0.0,) * 3,) * 3
        """Gyro g-sensitivity rows (x, y, z), rad/s per m/s^2 of (f_x, f_y, f_z - g)."""
        self.misalignment_xz = (0.0, 0.0)
        self._lat_ring = (0.0, 0.0, 0.0, 0.0)  # x amplitude, x phase, z amplitude, z phase
        self._ring_seen = -math.inf
        if self._imperfect:
            tol = p.gyro_scale_tolerance
            self.gyro_scale_xz = (1.0 + lat.uniform(-tol, tol), 1.0 + lat.uniform(-tol, tol))
            self.gyro_cross = _uniform_matrix(lat, p.gyro_cross_axis_tolerance)
            xy, _, yx, yz, _, zy = _uniform_matrix(lat, p.accel_cross_axis_tolerance)
            cx, cz = self.accel_cross  # the planar pair: x from z, z from x
            self.accel_cross_3d = (xy, cx, yx, yz, cz, zy)
            gs = p.gyro_g_sensitivity
            gx, gz = self.g_sensitivity
            rows = [[lat.uniform(-gs, gs) for _ in range(3)] for _ in range(3)]
            rows[1][0], rows[1][2] = gx, gz  # the pitch gyro's: the planar pair
            self.g_sensitivity_3d = tuple(tuple(row) for row in rows)
            m = p.imu_misalignment_std
            self.misalignment_xz = (lat.gauss(0.0, m), lat.gauss(0.0, m))
        mx, mz = self.misalignment_xz
        self._mis_x = (math.cos(mx), math.sin(mx))
        self._mis_z = (math.cos(mz), math.sin(mz))
        self._lat_noise = normal_draws(lat)

    def _imu_frame(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """``R_m^T (x, y, z)``: a body-frame vector as the misaligned IMU sees it."""
        c, s = self._cos_m, self._sin_m  # Ry(-m_y) first: the planar robot's tilt
        x, z = c * x - s * z, s * x + c * z
        c, s = self._mis_x
        y, z = c * y + s * z, -s * y + c * z
        c, s = self._mis_z
        return c * x + s * y, -s * x + c * y, z

    def read3(
        self,
        t: float,
        rate: tuple[float, float, float],
        specific_force: tuple[float, float, float],
        crank_angle: float,
        motor_angle: float,
        tail_angle: float,
    ) -> SensorReading3d:
        """Sample every sensor from true values: body rates (rad/s) and specific force (m/s^2)
        about and along body x, y, z; encoders (rad). Reuses one object."""
        p = self.params
        r = self.reading
        r.t = t
        wx, wy, wz = rate
        fx, fy, fz = specific_force
        bx, bz = self.gyro_bias_xz
        if self._imperfect:
            sigma = self._walk_bias(t)  # the pitch gyro's, from the planar generator
            if sigma:
                bx += self._lat.gauss(0.0, sigma)
                bz += self._lat.gauss(0.0, sigma)
                self.gyro_bias_xz = (bx, bz)
            wx, wy, wz = self._imu_frame(wx, wy, wz)
            fx, fy, fz = self._imu_frame(fx, fy, fz)
            wx, wy, wz, fx, fy, fz = self._imperfections3(t, wx, wy, wz, fx, fy, fz)
            o = self.encoder_offsets
            crank_angle += o[0]
            motor_angle += o[1]
            tail_angle += o[2]
        # the pitch gyro and the x, z accelerometer: the planar draws, in the planar order
        w = wy + self.gyro_bias
        if p.gyro_noise:
            w += next(self.noise) * p.gyro_noise
        r.gyro_y = quantise(w, self._gyro_q)
        if p.accel_noise:
            fx += next(self.noise) * p.accel_noise
            fz += next(self.noise) * p.accel_noise
        q = self._accel_q
        r.accel_x = quantise(fx, q)
        r.accel_z = quantise(fz, q)
        # the roll and yaw gyros and the y accelerometer, from the lateral generator
        wx += bx
        wz += bz
        if p.gyro_noise:
            wx += next(self._lat_noise) * p.gyro_noise
            wz += next(self._lat_noise) * p.gyro_noise
        if p.accel_noise:
            fy += next(self._lat_noise) * p.accel_noise
        r.gyro_x = quantise(wx, self._gyro_q)
        r.gyro_z = quantise(wz, self._gyro_q)
        r.accel_y = quantise(fy, q)
        self._read_encoders(r, crank_angle, motor_angle, tail_angle)
        return r

    def _imperfections3(
        self, t: float, wx: float, wy: float, wz: float, fx: float, fy: float, fz: float
    ) -> tuple[float, float, float, float, float, float]:
        """Scale, cross axis, g-sensitivity and impact ringing on IMU-frame rates and forces
        (before bias, noise and the converter)."""
        p = self.params
        gxy, gxz, gyx, gyz, gzx, gzy = self.gyro_cross
        sx, sz = self.gyro_scale_xz
        dz = fz - _G  # the g-sensitivity acts on what differs from the calibration at rest
        (a, b, c), (d, e, f), (g, h, i) = self.g_sensitivity_3d
        ox = sx * wx + gxy * wy + gxz * wz + a * fx + b * fy + c * dz
        oy = self.gyro_scale * wy + gyx * wx + gyz * wz + d * fx + e * fy + f * dz
        oz = sz * wz + gzx * wx + gzy * wy + g * fx + h * fy + i * dz
        osc = self._ring_osc(t, math.sqrt(fx * fx + fy * fy + fz * fz))
        if osc is not None:
            if self._ring_t0 != self._ring_seen:  # a new impact: the roll and yaw rings
                self._ring_seen = self._ring_t0
                lat, amp = self._lat, p.ring_gyro_amplitude * p.ring_roll_yaw_fraction
                self._lat_ring = (
                    lat.uniform(0.5, 1.0) * amp,
                    lat.uniform(0.0, _TWO_PI),
                    lat.uniform(0.5, 1.0) * amp,
                    lat.uniform(0.0, _TWO_PI),
                )
            ag, aa, phase = self._ring
            oy += ag * osc
            fz += aa * osc
            age = t - self._ring_t0
            env = math.exp(-age / p.ring_decay)
            arg = _TWO_PI * p.ring_frequency * age
            kx, px, kz, pz = self._lat_ring
            ox += kx * env * math.sin(arg + px)
            oz += kz * env * math.sin(arg + pz)
        xy, xz, yx, yz, zx, zy = self.accel_cross_3d
        return ox, oy, oz, fx + xy * fy + xz * fz, fy + yx * fx + yz * fz, fz + zx * fx + zy * fy
