"""Closed-loop planar hopping simulation: pymunk physics at 2 kHz, firmware at 1 kHz.

The physics step applies, between chassis and foot along the leg axis, a series-elastic leg
force ``F = k (l_rest - l) - c l_dot`` where the leg motor's rest length ``l_rest`` follows the
controller's command through a proportional servo with a rate limit, and the tail motor torque
limited by a torque-speed line (Table 4.1: stall 0.045 N m, free speed 120 rad/s). The
controller (:class:`robot_link.onboard.RaibertController`) runs every second physics step.

Sizing of the leg spring (thesis section 1.4: stances ~70 ms, stance accelerations ~14 g):
a linear SLIP of mass m = 0.111 kg bouncing vertically has stance time ``pi sqrt(m/k)``;
k = 224 N/m gives 70 ms, peak compression ``v sqrt(m/k)`` = 67 mm at 3 m/s and peak
acceleration ``v sqrt(k/m)`` = 135 m/s^2 (13.7 g).

First version: the controller's velocity "estimate" is the simulator's TRUE CG velocity
(SHOVE, chapter 3, is a later issue); pitch, pitch rate and leg encoders get small seeded noise.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import pymunk

from robot_link.onboard.raibert import (
    ControllerInput,
    RaibertController,
    RaibertParams,
)

from ._robot import CT_CHASSIS, CT_FOOT, CT_GROUND, build_robot
from ._terrain import build_terrain, terrain_geometry

__all__ = ["EstimateSample", "HopRecord", "SimParams", "Simulation", "TruthSample"]


@dataclass(frozen=True)
class SimParams:
    """Physical and numerical parameters of the simulated robot (SI units)."""

    dt: float = 0.0005
    """Physics step, s (2 kHz)."""
    control_every: int = 2
    """Physics steps per firmware tick (2 -> 1 kHz)."""
    iterations: int = 10
    """pymunk solver iterations."""
    gravity: float = 9.81
    """g, m/s^2."""
    chassis_mass: float = 0.100
    """Chassis mass, kg (chassis + wheel + foot = 0.111 kg, Table 4.1)."""
    chassis_inertia: float = 1.2e-4
    """Chassis moment of inertia about y, kg m^2 (Table 4.1 I_1)."""
    wheel_mass: float = 0.006
    """Reaction-wheel mass, kg (sits at the CG)."""
    wheel_inertia: float = 3.3e-5
    """Reaction-wheel inertia, kg m^2 (Table 4.1 I_2)."""
    foot_mass: float = 0.005
    """Foot (leg) point mass, kg."""
    foot_inertia: float = 1.0e-6
    """Foot body inertia, kg m^2 (rotation locked to the chassis by a GearJoint)."""
    foot_radius: float = 0.005
    """Toe circle radius, m."""
    foot_friction: float = 1.0
    """Toe friction coefficient (times the ground's)."""
    body_friction: float = 0.8
    """Chassis box friction coefficient."""
    ground_friction: float = 1.0
    """Terrain friction coefficient."""
    body_half_width: float = 0.03
    """Chassis box half width along body x, m."""
    body_bottom: float = -0.04
    """Chassis box bottom in body z (below the CG), m."""
    body_top: float = 0.08
    """Chassis box top in body z, m."""
    leg_min: float = 0.090
    """CG-to-foot distance crouched (hard stop), m (Table 4.1 r_min)."""
    leg_max: float = 0.234
    """CG-to-foot distance extended (hard stop), m (Table 4.1 r_max)."""
    leg_k: float = 224.0
    """Leg series-elastic stiffness along the leg axis, N/m (70 ms SLIP stance)."""
    leg_c: float = 0.2
    """Leg damping along the leg axis, N s/m."""
    leg_limp_c: float = 0.3
    """Back-drive damping of an unpowered (limp) leg, N s/m."""
    leg_rest_min: float = 0.090
    """Smallest leg-motor rest length, m."""
    leg_rest_max: float = 0.300
    """Largest leg-motor rest length (push-off preload), m."""
    leg_motor_gain: float = 300.0
    """Leg motor servo bandwidth: rest-length rate = gain * error, 1/s."""
    leg_motor_rate_max: float = 2.5
    """Leg motor rest-length rate limit, m/s."""
    tail_stall_torque: float = 0.045
    """Tail motor stall torque, N m (Table 4.1)."""
    tail_free_speed: float = 120.0
    """Tail motor free-running speed (wheel relative to chassis), rad/s (Table 4.1)."""
    td_leg_length: float = 0.2275
    """Leg length at start and after reset, m."""
    drop_height: float = 0.15
    """Foot clearance above the ground at start / reset, m."""
    gyro_noise: float = 0.005
    """Gyro noise std, rad/s."""
    pitch_noise: float = 1.0e-4
    """Attitude estimate noise std, rad."""
    encoder_noise: float = 2.0e-5
    """Leg encoder noise std, m."""

    @property
    def total_mass(self) -> float:
        """Robot mass m, kg."""
        return self.chassis_mass + self.wheel_mass + self.foot_mass

    def controller_params(self, **overrides) -> RaibertParams:
        """RaibertParams whose robot model matches these physical parameters."""
        kw = dict(
            mass=self.total_mass,
            spring_k=self.leg_k,
            gravity=self.gravity,
            leg_min=self.leg_min,
            leg_max=self.leg_max,
            leg_rest_max=self.leg_rest_max,
            td_leg_length=self.td_leg_length,
            tail_torque_max=self.tail_stall_torque,
        )
        kw.update(overrides)
        return RaibertParams(**kw)


@dataclass(frozen=True)
class TruthSample:
    """Ground truth at time ``t`` (s).

    ``x``, ``z``, ``vx``, ``vz``: position (m) and velocity (m/s) of the whole robot's CG
    (chassis + wheel + foot), world x forward, z up. ``pitch`` (rad): chassis rotation about
    world +y; positive tilts the body's foot-to-head axis toward +x, i.e. puts the foot BEHIND
    the CG (foot_x ~ x - leg_length sin(pitch)); ``pitch_rate`` its derivative (rad/s).
    ``leg_length``: chassis CG to foot centre along the leg axis (m). ``tail_angle``: wheel
    angle relative to the chassis about +y (rad). ``foot_x``, ``foot_z``: toe contact point
    (lowest point of the toe circle, m; foot_z = 0 on flat ground). ``in_stance``: toe touching
    terrain. ``fallen``: the chassis touched the terrain (latched until reset).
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
    foot_x: float
    foot_z: float
    in_stance: bool
    fallen: bool


@dataclass(frozen=True)
class EstimateSample:
    """What the robot believes at ``t`` (s). First version: truth plus sensor noise.

    ``phase``: "flight", "stance", "fallen" or "idle" (e-stop). ``x``, ``z`` (m), ``vx``,
    ``vz`` (m/s): CG estimate (currently the true CG). ``pitch`` (rad, convention of
    :class:`TruthSample`). ``leg_length`` (m). ``hops``: touchdowns counted by the controller.
    """

    t: float
    phase: str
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
    ``peak_accel`` (m/s^2): peak leg force over chassis+wheel mass in that stance (what an
    accelerometer on the chassis reads along the leg; the hard-stop jolt at liftoff excluded);
    ``apex_z`` (m): highest CG height in the flight that ended here.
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


class Simulation:
    """Planar Salto-1P-like hopper in a pymunk world, controller in the loop.

    ``Simulation(SimParams(), scenario="flat", seed=0)`` drops the robot upright at x = 0; it
    hops by default (command vx = 0, vz = 3 m/s). Same seed => bit-identical trajectory.
    """

    def __init__(
        self,
        params: SimParams | None = None,
        scenario: str = "flat",
        seed: int = 0,
        controller_params: RaibertParams | None = None,
    ) -> None:
        self.params = params if params is not None else SimParams()
        p = self.params
        self.scenario = scenario
        self.terrain = terrain_geometry(scenario)
        self._rng = random.Random(seed)
        self.controller = RaibertController(
            controller_params if controller_params is not None else p.controller_params()
        )
        self.estop = False
        self._t = 0.0
        self._nstep = 0

        space = pymunk.Space()
        space.gravity = (0.0, -p.gravity)
        space.iterations = p.iterations
        space.collision_slop = 1.0e-4
        self.space = space
        build_terrain(space, scenario, p.ground_friction)
        self.robot = build_robot(space, p, 0.0, 1.0, p.td_leg_length)
        space.on_collision(CT_CHASSIS, CT_GROUND, begin=self._on_chassis_hit)
        space.on_collision(
            CT_FOOT, CT_GROUND, begin=self._on_foot_begin, separate=self._on_foot_sep
        )
        self._inp = ControllerInput()
        self._records: list[HopRecord] = []
        self._m_c = p.chassis_mass + p.wheel_mass
        self._m = p.total_mass
        self.reset(0.0)

    # --- collision callbacks (events only, never per step) -------------------------------
    def _on_chassis_hit(self, arbiter, space, data) -> None:
        self._fallen = True

    def _on_foot_begin(self, arbiter, space, data) -> None:
        self._contacts += 1

    def _on_foot_sep(self, arbiter, space, data) -> None:
        self._contacts -= 1

    # --- commands ---------------------------------------------------------------------------
    def set_command(self, vx: float, vz: float = 3.0) -> tuple[float, float, bool]:
        """Desired liftoff velocity (m/s). Returns the clamped ``(vx, vz, clamped)``.

        Raises ``ValueError`` on NaN/inf; the previous command then stays in force.
        """
        return self.controller.set_command(vx, vz)

    @property
    def command(self) -> tuple[float, float]:
        """The command in force ``(vx, vz)``, m/s."""
        return self.controller.vx_cmd, self.controller.vz_cmd

    def set_estop(self, on: bool) -> None:
        """E-stop: tail torque zero, leg motor limp, until cleared."""
        self.estop = bool(on)
        self.controller.set_estop(self.estop)

    def set_hopping(self, on: bool) -> None:
        """False: stop pushing off; the robot bounces down and tries to stand on its leg."""
        self.controller.set_hopping(on)

    @property
    def hopping(self) -> bool:
        return self.controller.hopping

    def reset(self, x: float = 0.0) -> None:
        """Put the robot back upright at horizontal position ``x`` (m), dropped from
        ``drop_height`` with zero velocity; clears the fall flag and the controller phase
        (the hop count restarts at 0; unpopped hop records are kept)."""
        p = self.params
        r = self.robot
        z_cg = p.td_leg_length + p.foot_radius + p.drop_height
        for b in (r.chassis, r.wheel):
            b.position = (x, z_cg)
            b.angle = 0.0
            b.velocity = (0.0, 0.0)
            b.angular_velocity = 0.0
        r.foot.position = (x, z_cg - p.td_leg_length)
        r.foot.angle = 0.0
        r.foot.velocity = (0.0, 0.0)
        r.foot.angular_velocity = 0.0
        for b in (r.chassis, r.wheel, r.foot):
            self.space.reindex_shapes_for_body(b)
        self._leg_rest = p.td_leg_length
        self._leg_rest_cmd = p.td_leg_length
        self._leg_limp = False
        self._tail_cmd = 0.0
        self._fallen = False
        self._contacts = 0
        self._in_contact = False
        self._t_contact = math.nan
        self._lo_v = (math.nan, math.nan)
        self._stance_dur = math.nan
        self._peak_force = 0.0
        self._last_peak_acc = math.nan
        self._apex = -math.inf
        self._first_td = True
        self.controller.reset()
        self.controller.set_estop(self.estop)

    # --- state ------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulation time, s."""
        return self._t

    @property
    def hop_count(self) -> int:
        """Touchdowns counted by the controller since start/reset."""
        return self.controller.hops

    @property
    def fallen(self) -> bool:
        return self._fallen

    def _leg_state(self) -> tuple[float, float, float, float]:
        c = self.robot.chassis
        f = self.robot.foot
        a = c.angle
        s = math.sin(a)
        co = math.cos(a)
        cp = c.position
        fp = f.position
        cv = c.velocity
        fv = f.velocity
        leg = (fp.x - cp.x) * s - (fp.y - cp.y) * co
        leg_rate = (fv.x - cv.x) * s - (fv.y - cv.y) * co
        return leg, leg_rate, s, co

    def _cg(self) -> tuple[float, float, float, float]:
        c = self.robot.chassis
        f = self.robot.foot
        mc = self._m_c
        mf = self.params.foot_mass
        m = self._m
        cp = c.position
        fp = f.position
        cv = c.velocity
        fv = f.velocity
        return (
            (mc * cp.x + mf * fp.x) / m,
            (mc * cp.y + mf * fp.y) / m,
            (mc * cv.x + mf * fv.x) / m,
            (mc * cv.y + mf * fv.y) / m,
        )

    def truth(self) -> TruthSample:
        """Ground-truth sample (see :class:`TruthSample`)."""
        r = self.robot
        x, z, vx, vz = self._cg()
        leg, _, _, _ = self._leg_state()
        fp = r.foot.position
        return TruthSample(
            t=self._t,
            x=x,
            z=z,
            pitch=-r.chassis.angle,
            pitch_rate=-r.chassis.angular_velocity,
            vx=vx,
            vz=vz,
            leg_length=leg,
            tail_angle=-(r.wheel.angle - r.chassis.angle),
            foot_x=fp.x,
            foot_z=fp.y - self.params.foot_radius,
            in_stance=self._contacts > 0,
            fallen=self._fallen,
        )

    def estimate(self) -> EstimateSample:
        """The robot's belief (first version: truth CG, the controller's phase and sensors)."""
        x, z, vx, vz = self._cg()
        inp = self._inp
        return EstimateSample(
            t=self._t,
            phase=self.controller.phase,
            x=x,
            z=z,
            pitch=inp.pitch,
            vx=vx,
            vz=vz,
            leg_length=inp.leg_length,
            hops=self.controller.hops,
        )

    def pop_hop_records(self) -> list[HopRecord]:
        """Hop records (one per controller touchdown) since the last call."""
        out = self._records
        self._records = []
        return out

    # --- stepping ---------------------------------------------------------------------------
    def step(self, duration_s: float) -> None:
        """Advance by ``round(duration_s / dt)`` physics steps with the controller inside."""
        p = self.params
        n = int(round(duration_s / p.dt))
        dt = p.dt
        every = p.control_every
        space = self.space
        r = self.robot
        chassis = r.chassis
        foot = r.foot
        wheel = r.wheel
        k = p.leg_k
        c_leg = p.leg_c
        c_limp = p.leg_limp_c
        gain = p.leg_motor_gain
        rate_dt = p.leg_motor_rate_max * dt
        rest_min = p.leg_rest_min
        rest_max = p.leg_rest_max
        stall = p.tail_stall_torque
        inv_free = 1.0 / p.tail_free_speed
        sin = math.sin
        cos = math.cos
        for _ in range(n):
            a = chassis.angle
            s = sin(a)
            co = cos(a)
            cp = chassis.position
            fp = foot.position
            cv = chassis.velocity
            fv = foot.velocity
            leg = (fp.x - cp.x) * s - (fp.y - cp.y) * co
            leg_rate = (fv.x - cv.x) * s - (fv.y - cv.y) * co
            w_c = chassis.angular_velocity
            w_rel = w_c - wheel.angular_velocity  # wheel rate relative to chassis about +y
            if self._nstep % every == 0:
                self._control_tick(a, w_c, leg, leg_rate, w_rel, cp, cv)
            # leg motor + series-elastic spring
            if self._leg_limp:
                self._leg_rest = leg
                force = -c_limp * leg_rate
            else:
                rest = self._leg_rest
                d = gain * (self._leg_rest_cmd - rest) * dt
                if d > rate_dt:
                    d = rate_dt
                elif d < -rate_dt:
                    d = -rate_dt
                rest += d
                if rest < rest_min:
                    rest = rest_min
                elif rest > rest_max:
                    rest = rest_max
                self._leg_rest = rest
                force = k * (rest - leg) - c_leg * leg_rate
            fx = force * s
            fy = -force * co
            foot.force = (fx, fy)
            chassis.force = (-fx, -fy)
            # tail motor: u = torque on the chassis about +y; the wheel gets -u
            u = self._tail_cmd
            if u != 0.0:
                # motor drives the wheel with -u; it fights back-EMF when -u and w_rel agree
                if -u * w_rel > 0.0:
                    lim = stall * (1.0 - abs(w_rel) * inv_free)
                    if lim < 0.0:
                        lim = 0.0
                else:
                    lim = stall
                if u > lim:
                    u = lim
                elif u < -lim:
                    u = -lim
                chassis.torque = -u  # pymunk torque is about -y
                wheel.torque = u
            space.step(dt)
            self._nstep += 1
            self._t = self._nstep * dt
            if self._contacts > 0:
                if force > self._peak_force:
                    self._peak_force = force
                if not self._in_contact:
                    self._in_contact = True
                    self._t_contact = self._t
                    self._peak_force = force
            elif self._in_contact:
                self._in_contact = False
                self._stance_dur = self._t - self._t_contact
                self._last_peak_acc = self._peak_force / self._m_c
                _, _, vx, vz = self._cg()
                self._lo_v = (vx, vz)
                self._apex = -math.inf

    def _control_tick(self, a, w_c, leg, leg_rate, w_rel, cp, cv) -> None:
        p = self.params
        rng = self._rng
        ctl = self.controller
        inp = self._inp
        inp.t = self._t
        inp.pitch = -a + rng.gauss(0.0, p.pitch_noise)
        inp.pitch_rate = -w_c + rng.gauss(0.0, p.gyro_noise)
        leg_m = leg + rng.gauss(0.0, p.encoder_noise)
        inp.leg_length = leg_m
        inp.leg_rate = leg_rate
        inp.spring_deflection = self._leg_rest - leg_m
        inp.tail_rate = w_rel
        # TRUE CG velocity used as the "estimate" (first version; SHOVE comes later)
        mf = p.foot_mass
        fv = self.robot.foot.velocity
        m = self._m
        mc = self._m_c
        inp.vx = (mc * cv.x + mf * fv.x) / m
        inp.vz = (mc * cv.y + mf * fv.y) / m
        z = (mc * cp.y + mf * self.robot.foot.position.y) / m
        if z > self._apex and not self._in_contact:
            self._apex = z
        out = ctl.step(inp)
        self._tail_cmd = out.tail_torque
        self._leg_rest_cmd = out.leg_rest_cmd
        self._leg_limp = out.leg_limp
        if out.touchdown:
            fp = self.robot.foot.position
            first = self._first_td
            self._first_td = False
            nan = math.nan
            self._records.append(
                HopRecord(
                    t=self._t,
                    hop=ctl.hops,
                    foot_x=fp.x,
                    foot_z=fp.y - p.foot_radius,
                    vx_liftoff=nan if first else self._lo_v[0],
                    vz_liftoff=nan if first else self._lo_v[1],
                    td_angle_cmd=ctl.td_angle_cmd,
                    td_angle=-a,
                    stance_duration=nan if first else self._stance_dur,
                    peak_accel=nan if first else self._last_peak_acc,
                    apex_z=self._apex,
                )
            )
