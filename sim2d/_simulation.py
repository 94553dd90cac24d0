"""Closed-loop planar Salto-1P simulation: pymunk physics at 2 kHz, firmware at 1 kHz.

Each physics step applies, between chassis and foot along the leg axis, the series-elastic
leg force of :mod:`onboard.leg_model` (motor through a 25:1 gearbox, quadratic
torsional spring, variable mechanical advantage linkage, dry friction K_f, viscous damping),
integrates the leg motor (rotor inertia I_3, a PD driver following the commanded motor angle,
a torque-speed line and hard stops; its reaction torque acts on the chassis), and applies the
tail motor torque limited by its own torque-speed line (Table 4.1: stall 0.045 N m, free speed
120 rad/s), equal and opposite on chassis and wheel. The foot is a small mass on a prismatic
GrooveJoint with hard stops at r_min and r_max; contact friction is Coulomb (pymunk), so the
toe slips when the force leaves the friction cone. The chassis box touching terrain is a fall.

The firmware tick (every ``control_every`` steps) samples the sensors (:mod:`._sensors`) and
runs the controller. Until the onboard estimator exists (SHOVE, the onboard-stack issue) the
controller's attitude is the true pitch plus noise plus any injected error, and its velocity
is the true CG velocity; the leg length, spring twist and gyro rate are sensor readings.
"""

from __future__ import annotations

import math
import random

import pymunk
from pymunk._chipmunk import lib as _cp

from onboard.leg_model import (
    LegLookup,
    crank_angle,
    motor_angle_at_rest,
    spring_energy,
)
from onboard.raibert import ControllerInput, RaibertController, RaibertParams

from ._leg_physics import leg_physics
from ._params import SimParams
from ._physics_loop import STOP_LOG, STOP_TICK, new_loop, resolve_loop
from ._records import EstimateSample, HopRecord, Log, TruthSample
from ._robot import CT_CHASSIS, CT_FOOT, CT_GROUND, build_robot
from ._sensors import Sensors
from ._terrain import build_terrain, scenario_start_x, terrain_geometry

__all__ = ["Simulation"]


class Simulation:
    """Planar Salto-1P-like hopper in a pymunk world, controller in the loop.

    ``Simulation(SimParams(), scenario="flat", seed=0)`` drops the robot upright at the
    scenario's start; it hops by default (command vx = 0, vz = 3 m/s). Same parameters,
    scenario and seed => bit-identical trajectory.
    """

    def __init__(
        self,
        params: SimParams | None = None,
        scenario: str = "flat",
        seed: int = 0,
        controller_params: RaibertParams | None = None,
        controller=None,
        *,
        physics_loop: str | None = None,
    ) -> None:
        self.params = params if params is not None else SimParams()
        p = self.params
        self.scenario = scenario
        self.terrain = terrain_geometry(scenario)
        self.seed = seed
        self._rng = random.Random(seed)
        self.sensors = Sensors(p.sensors, self._rng, p.leg.gear_ratio)
        self._leg_lookup = LegLookup(p.leg)
        self._leg_physics = leg_physics(p)
        if controller is None:
            controller = RaibertController(
                controller_params if controller_params is not None else p.controller_params()
            )
        self.controller = controller
        # "sensors": the onboard stack (onboard.OnboardController) reads sensors
        # and estimates for itself; otherwise the truth-fed reference controller
        self._onboard = getattr(controller, "input_kind", "truth") == "sensors"
        self._mocap_every = max(1, int(round(0.01 / p.dt)))  # 100 Hz
        self._tick_dt = p.dt * p.control_every  # the firmware period, s
        self.estop = False
        self._t = 0.0
        self._log: Log | None = None
        self.attitude_error = 0.0
        """Injected error of the controller's attitude estimate, rad (see inject_...)."""

        space = pymunk.Space()
        space.gravity = (0.0, -p.gravity)
        space.iterations = p.iterations
        space.collision_slop = 1.0e-4
        self.space = space
        self._terrain = build_terrain(space, scenario, p.ground_friction)
        self.robot = build_robot(space, p, 0.0, 1.0, p.td_leg_length)
        space.on_collision(CT_CHASSIS, CT_GROUND, begin=self._on_chassis_hit)
        space.on_collision(
            CT_FOOT, CT_GROUND, begin=self._on_foot_begin, separate=self._on_foot_sep
        )
        self._inp = ControllerInput()
        self.physics_loop = resolve_loop(physics_loop)
        """``"c"`` or ``"python"``: which implementation of the physics step runs (see
        :mod:`sim2d._physics_loop`; the same trajectory either way)."""
        self._loop, self._hp_run = new_loop(p, space, self.robot, self.physics_loop)
        self._records: list[HopRecord] = []
        self._m_c = p.chassis_mass + p.wheel_mass
        self._m = p.total_mass
        self.reset(scenario_start_x(scenario))

    # --- collision callbacks (events only, never per step) -------------------------------
    def _on_chassis_hit(self, arbiter, space, data) -> None:
        self._fallen = True

    def _on_foot_begin(self, arbiter, space, data) -> None:
        self._loop.contacts += 1

    def _on_foot_sep(self, arbiter, space, data) -> None:
        self._loop.contacts -= 1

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

    # --- disturbances -----------------------------------------------------------------------
    def push(self, dvx: float = 0.0, dvz: float = 0.0) -> None:
        """Shove the robot: add (dvx, dvz) m/s to every body's velocity (an impulse of
        m * dv at the CG, N s). Raises ValueError on NaN/inf."""
        if not (math.isfinite(dvx) and math.isfinite(dvz)):
            raise ValueError(f"push must be finite, got dvx={dvx!r}, dvz={dvz!r}")
        for b in (self.robot.chassis, self.robot.wheel, self.robot.foot):
            v = b.velocity
            b.velocity = (v.x + dvx, v.y + dvz)

    def inject_attitude_error(self, pitch_error: float) -> None:
        """Add ``pitch_error`` (rad) to the controller's attitude estimate from now on (the
        disturbance SHOVE corrects, chapter 3). Cumulative; raises ValueError on NaN/inf."""
        if not math.isfinite(pitch_error):
            raise ValueError(f"attitude error must be finite, got {pitch_error!r}")
        if self._onboard:
            self.controller.pitch += pitch_error  # the onboard estimator's own state
        else:
            self.attitude_error += pitch_error

    def tilt(self, dpitch: float) -> None:
        """Rotate the robot's true attitude by ``dpitch`` (rad) about its CG, e.g. to test
        flight attitude control. Raises ValueError on NaN/inf."""
        if not math.isfinite(dpitch):
            raise ValueError(f"tilt must be finite, got {dpitch!r}")
        r = self.robot
        x, z, _, _ = self._cg()
        rot = pymunk.Transform.rotation(-dpitch)  # pymunk angles are about -y
        for b in (r.chassis, r.wheel, r.foot):
            rel = b.position - (x, z)
            b.position = pymunk.Vec2d(x, z) + rot @ rel
            b.angle -= dpitch
            self.space.reindex_shapes_for_body(b)

    def reset(self, x: float | None = None) -> None:
        """Put the robot back upright at horizontal position ``x`` (m; default the scenario's
        start), its foot ``drop_height`` above the terrain there, at rest; clears the fall flag
        and the controller phase (the hop count restarts at 0; unpopped hop records are kept)."""
        p = self.params
        if x is None:
            x = scenario_start_x(self.scenario)
        ground = self._terrain.surface_height(x, self._t)
        self.place(x, ground + p.drop_height)
        ctl = self.controller
        ctl.reset()
        ctl.set_estop(self.estop)
        if self._onboard:
            # held at rest before release: the firmware reads gravity from the accelerometer
            # (section 3.2, initial attitude) and starts dead reckoning where it was put down
            g = p.gravity
            rd = self.sensors.read(self._t, 0.0, 0.0, g, 0.0, 0.0, 0.0)
            ctl.initialize_attitude(rd.accel_x, rd.accel_z)
            cx, cz, _, _ = self._cg()
            ctl.set_position(cx, cz)

    def place(
        self,
        x: float,
        foot_z: float,
        *,
        pitch: float = 0.0,
        leg_length: float | None = None,
        vx: float = 0.0,
        vz: float = 0.0,
        motor_angle: float | None = None,
    ) -> None:
        """Put the robot's toe contact point at (``x``, ``foot_z``) (m) with the body pitched
        ``pitch`` (rad), the leg ``leg_length`` long (m; default the touchdown length), every
        body moving at (``vx``, ``vz``) (m/s) without rotation, the leg motor at
        ``motor_angle`` (rad; default: spring relaxed). Clears the fall flag and the per-stance
        bookkeeping; the controller is left alone (see :meth:`reset`)."""
        p = self.params
        r = self.robot
        leg = p.td_leg_length if leg_length is None else leg_length
        foot = (x, foot_z + p.foot_radius)
        s, c = math.sin(pitch), math.cos(pitch)
        cg = (foot[0] + leg * s, foot[1] + leg * c)  # body z axis = (sin pitch, cos pitch)
        for b, pos in ((r.chassis, cg), (r.wheel, cg), (r.foot, foot)):
            b.position = pos
            b.angle = -pitch  # pymunk angles are about -y
            b.velocity = (vx, vz)
            b.angular_velocity = 0.0
            self.space.reindex_shapes_for_body(b)
        L = self._loop
        L.q = motor_angle_at_rest(p.leg, leg) if motor_angle is None else motor_angle
        L.qd = 0.0
        L.q_cmd = L.q
        L.limp = False
        L.ut_cmd = 0.0
        self._fallen = False
        # contacts is left alone: it mirrors pymunk's arbiters, which outlive a teleport
        # (pymunk reports the separation, or nothing if the toe still touches)
        L.in_contact = False
        L.t_contact = math.nan
        L.lo_vx = L.lo_vz = math.nan
        L.lo_z = math.nan
        L.stance_dur = math.nan
        L.contact_foot_x = math.nan
        L.stance_slip = math.nan
        L.peak_force = 0.0
        L.last_peak_acc = math.nan
        L.apex = -math.inf
        L.pending = False
        self._first_td = True
        self._prev_cv = (vx, vz)
        self._prev_leg_m = leg
        self._leg_rate_f = 0.0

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

    def _leg_state(self) -> tuple[float, float]:
        c = self.robot.chassis
        f = self.robot.foot
        s = math.sin(c.angle)
        co = math.cos(c.angle)
        cp, fp, cv, fv = c.position, f.position, c.velocity, f.velocity
        leg = (fp.x - cp.x) * s - (fp.y - cp.y) * co
        leg_rate = (fv.x - cv.x) * s - (fv.y - cv.y) * co
        return leg, leg_rate

    def _cg(self) -> tuple[float, float, float, float]:
        c = self.robot.chassis
        f = self.robot.foot
        mc = self._m_c
        mf = self.params.foot_mass
        m = self._m
        cp, fp, cv, fv = c.position, f.position, c.velocity, f.velocity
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
        leg, _ = self._leg_state()
        fp = r.foot.position
        p = self.params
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
            motor_angle=self._loop.q,
            spring_twist=self._loop.q / p.leg.gear_ratio - crank_angle(p.leg, leg),
            foot_x=fp.x,
            foot_z=fp.y - p.foot_radius,
            in_stance=self._loop.contacts > 0,
            fallen=self._fallen,
        )

    def estimate(self) -> EstimateSample:
        """The robot's belief (see :class:`EstimateSample`)."""
        if self._onboard:
            c = self.controller
            return EstimateSample(
                t=self._t,
                phase=c.phase,
                x=c.x,
                z=c.z,
                pitch=c.pitch,
                vx=c.vx,
                vz=c.vz,
                leg_length=c.leg_length,
                hops=c.hops,
            )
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

    def mechanical_energy(self) -> float:
        """Kinetic + gravitational energy of the robot's bodies plus the leg spring's elastic
        energy and the leg motor rotor's kinetic energy, J (zero height at z = 0)."""
        p = self.params
        g = p.gravity
        e = 0.0
        for b in (self.robot.chassis, self.robot.wheel, self.robot.foot):
            v = b.velocity
            e += 0.5 * b.mass * (v.x * v.x + v.y * v.y) + 0.5 * b.moment * b.angular_velocity**2
            e += b.mass * g * b.position.y
        leg, _ = self._leg_state()
        twist = self._loop.q / p.leg.gear_ratio - crank_angle(p.leg, leg)
        e += spring_energy(p.leg, twist) + 0.5 * p.leg_motor_inertia * self._loop.qd**2
        return e

    def pop_hop_records(self) -> list[HopRecord]:
        """Hop records (one per controller touchdown) since the last call."""
        out = self._records
        self._records = []
        return out

    # --- scripting --------------------------------------------------------------------------
    def start_log(self, rate_hz: float = 1000.0) -> Log:
        """Record truth and estimate at ``rate_hz`` (at most the physics rate) from now on;
        returns the :class:`Log` (read it with ``log.truth()`` / ``log.estimate()``)."""
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"log rate must be a positive number, got {rate_hz!r}")
        every = max(1, int(round(1.0 / (rate_hz * self.params.dt))))
        self._log = Log(every, self.params.dt)
        return self._log

    def stop_log(self) -> Log | None:
        """Stop recording; returns the log that was running (or None)."""
        log, self._log = self._log, None
        return log

    def run(
        self, seconds: float | None = None, *, hops: int | None = None, timeout_s: float = 120.0
    ) -> None:
        """Advance ``seconds`` of simulated time, or until ``hops`` more touchdowns were
        counted, or until the robot falls when waiting for hops; at most ``timeout_s``
        simulated seconds when waiting for hops."""
        if (seconds is None) == (hops is None):
            raise ValueError("give exactly one of seconds or hops")
        if seconds is not None:
            self.step(seconds)
            return
        target = self.hop_count + int(hops)
        t_end = self._t + timeout_s
        while self.hop_count < target and self._t < t_end and not self._fallen:
            self.step(0.01)

    # --- stepping ---------------------------------------------------------------------------
    def step(self, duration_s: float) -> None:
        """Advance by ``round(duration_s / dt)`` physics steps with the controller inside."""
        dt = self.params.dt
        n = int(round(duration_s / dt))
        space = self.space
        if space._bodies_to_check:
            space.step(0.0)  # pymunk's mass checks of new bodies (chipmunk skips dt = 0)
        L = self._loop
        L.log_every = self._log.every if self._log is not None else 0
        try:
            if self._hp_run is not None:
                self._step_compiled(n)
            else:
                self._step_python(n)
        finally:
            self._t = L.nstep * dt
            # only a tick that raised leaves its step pending: the next call reads it again,
            # as the Python loop does
            L.pending = False
        if space._add_later or space._remove_later or space._post_step_callbacks:
            space.step(0.0)  # what a callback deferred: pymunk's wrapper handles it

    def _step_compiled(self, n: int) -> None:
        """``n`` physics steps in ``_physics_loop.c``, which returns for each firmware tick
        (with the step's state read) and each log sample."""
        L = self._loop
        run = self._hp_run
        dt = self.params.dt
        terrain = self._terrain if self._terrain.has_moving else None
        log = self._log
        tick = self._control_tick
        while n > 0:
            if terrain is not None:  # one step at a time: the platforms move before each
                if not L.pending:
                    terrain.before_step(L.nstep * dt)
                n -= run(L, 1)
            else:
                n -= run(L, n)
            stop = L.stop
            if stop == STOP_TICK:
                self._t = L.nstep * dt
                tick(
                    L.a, L.s, L.co, L.w_c, L.leg_rate, L.w_rel, L.cpx, L.cpy, L.cvx, L.cvy,
                    L.fpx, L.fpy, L.fvx, L.fvy, L.th_c, L.tail,
                )  # fmt: skip
            elif stop == STOP_LOG:
                self._t = L.nstep * dt
                log.append(self.truth(), self.estimate())

    def _step_python(self, n: int) -> None:  # noqa: C901 - one physics step, read top-down
        """``n`` physics steps in Python: the reference for ``_physics_loop.c``, which must
        compute the same, operation for operation (change both together)."""
        L = self._loop
        dt = self.params.dt
        every = L.every
        r = self.robot
        # pymunk's Body properties cost ~0.5 us each (Vec2d, setattr hooks); its cffi functions
        # ~0.15 us. This loop reads or writes bodies 12 times per step: call them directly
        # (pymunk 7.x, pinned in pyproject.toml).
        cb, fb, wb = r.chassis._body, r.foot._body, r.wheel._body
        get_pos, get_vel = _cp.cpBodyGetPosition, _cp.cpBodyGetVelocity
        get_angle, get_w = _cp.cpBodyGetAngle, _cp.cpBodyGetAngularVelocity
        set_force, set_torque = _cp.cpBodySetForce, _cp.cpBodySetTorque
        # Space.step's Python wrapper (~1 us) only handles objects added or removed from
        # callbacks and post-step callbacks; the robot's collision callbacks just count, so
        # chipmunk's step is called directly (step() runs the wrapper's bookkeeping after).
        space = self.space
        cp_step = _cp.cpHastySpaceStep if space.threaded else _cp.cpSpaceStep
        cp_space = space._space
        terrain = self._terrain if self._terrain.has_moving else None
        crank, leg_force, leg_motor, tail_torque = self._leg_physics
        sin, cos = math.sin, math.cos
        log = self._log
        log_every = L.log_every
        # the per-step state lives in locals inside the loop (an attribute costs ~40 ns a
        # read or write) and goes back to L before each control tick and at the end
        nstep = L.nstep
        q, qd = L.q, L.qd
        q_cmd, limp, ut_cmd = L.q_cmd, L.limp, L.ut_cmd
        try:
            for _ in range(n):
                if terrain is not None:
                    terrain.before_step(nstep * dt)
                a = get_angle(cb)
                s = sin(a)
                co = cos(a)
                cp = get_pos(cb)
                fp = get_pos(fb)
                cv = get_vel(cb)
                fv = get_vel(fb)
                leg = (fp.x - cp.x) * s - (fp.y - cp.y) * co
                leg_rate = (fv.x - cv.x) * s - (fv.y - cv.y) * co
                w_c = get_w(cb)
                w_rel = w_c - get_w(wb)  # wheel rate relative to chassis about +y
                # --- series-elastic leg (sim2d._leg_physics, as _physics_loop.c)
                ma, th_c = crank(leg)
                if nstep % every == 0:
                    L.nstep, L.q = nstep, q
                    self._t = nstep * dt
                    tail = a - get_angle(wb)
                    self._control_tick(
                        a, s, co, w_c, leg_rate, w_rel, cp.x, cp.y, cv.x, cv.y,
                        fp.x, fp.y, fv.x, fv.y, th_c, tail,
                    )  # fmt: skip
                    q_cmd, limp, ut_cmd = L.q_cmd, L.limp, L.ut_cmd
                force, tau_s = leg_force(q, th_c, ma, leg_rate)
                fx = force * s
                fy = -force * co
                set_force(fb, (fx, fy))
                # --- leg motor, its rotor's reaction on the chassis about +y (pymunk's torque
                # is about -y); tail motor: ut = torque on the chassis about +y, the wheel -ut
                q, qd, m_react = leg_motor(q, qd, q_cmd, limp, tau_s)
                ut = tail_torque(ut_cmd, w_rel)
                set_force(cb, (-fx, -fy))
                set_torque(cb, -(ut + m_react))
                set_torque(wb, ut)
                cp_step(cp_space, dt)
                nstep += 1
                if L.contacts > 0:
                    if not L.in_contact:
                        L.in_contact = True
                        L.t_contact = nstep * dt
                        L.peak_force = force
                        L.contact_foot_x = get_pos(fb).x
                    elif force > L.peak_force:
                        L.peak_force = force
                elif L.in_contact:
                    L.in_contact = False
                    L.stance_dur = nstep * dt - L.t_contact
                    L.stance_slip = abs(get_pos(fb).x - L.contact_foot_x)
                    L.last_peak_acc = L.peak_force / L.m_c
                    _, L.lo_z, L.lo_vx, L.lo_vz = self._cg()
                    L.apex = -math.inf
                if log_every and nstep % log_every == 0:
                    L.nstep, L.q, L.qd = nstep, q, qd
                    self._t = nstep * dt
                    log.append(self.truth(), self.estimate())
        finally:
            L.nstep, L.q, L.qd = nstep, q, qd

    def _reference_input(self, rd, a, leg_rate, w_rel, cvx, cvy, fvx, fvy, h):
        """Tick of the truth-fed reference controller: sensors for the leg and gyro, true
        pitch (plus noise and any injected error) and true CG velocity."""
        p = self.params
        inp = self._inp
        inp.t = self._t
        # from the sensors' stream of the run's normal draws, interleaved as rng.gauss was
        inp.pitch = -a + self.attitude_error + next(self.sensors.noise) * p.attitude_noise
        inp.pitch_rate = rd.gyro_y
        leg_m = self._leg_lookup.leg_length(rd.crank_angle)
        # leg rate from encoder differences, lightly filtered (firmware does the same)
        raw_rate = (leg_m - self._prev_leg_m) / h
        self._prev_leg_m = leg_m
        self._leg_rate_f += 0.5 * (raw_rate - self._leg_rate_f)
        inp.leg_length = leg_m
        inp.leg_rate = self._leg_rate_f
        inp.spring_twist = rd.spring_twist
        inp.motor_angle = rd.motor_angle
        inp.tail_rate = w_rel
        m, mc, mf = self._m, self._m_c, p.foot_mass
        inp.vx = (mc * cvx + mf * fvx) / m
        inp.vz = (mc * cvy + mf * fvy) / m
        return self.controller.step(inp)

    def _control_tick(
        self, a, s, co, w_c, leg_rate, w_rel, cpx, cpy, cvx, cvy, fpx, fpy, fvx, fvy, th_c, tail
    ) -> None:
        """One firmware tick: sample the sensors from the bodies' state the physics loop read
        (chassis angle ``a`` with its sine ``s`` and cosine ``co``, rates, chassis and foot
        positions and velocities, crank angle ``th_c``, tail angle relative to the chassis
        ``tail``) and run the controller."""
        p = self.params
        ctl = self.controller
        t = self._t
        # chassis specific force (accelerometer) from the velocity change since the last tick
        h = self._tick_dt
        prev = self._prev_cv
        ax = (cvx - prev[0]) / h
        az = (cvy - prev[1]) / h + p.gravity
        self._prev_cv = (cvx, cvy)
        # a = -pitch; body x = (cos p, -sin p) = (co, s)
        L = self._loop
        rd = self.sensors.read(t, -w_c, ax * co + az * s, -ax * s + az * co, th_c, L.q, tail)
        mf = p.foot_mass
        m = self._m
        mc = self._m_c
        z = (mc * cpy + mf * fpy) / m
        if z > L.apex and not L.in_contact:
            L.apex = z
        if self._onboard:
            if ctl.fw.mocap and L.nstep % self._mocap_every == 0:
                # chapter 2's motion capture at 100 Hz (the lab's Kalman filter; exact here)
                ctl.on_mocap(
                    (mc * cpx + mf * fpx) / m,
                    z,
                    (mc * cvx + mf * fvx) / m,
                    (mc * cvy + mf * fvy) / m,
                    -a,
                )
            out = ctl.step(rd)
        else:
            out = self._reference_input(rd, a, leg_rate, w_rel, cvx, cvy, fvx, fvy, h)
        L.ut_cmd = out.tail_torque
        L.q_cmd = out.leg_motor_cmd
        L.limp = out.leg_limp
        if out.touchdown:
            self._record_hop(t, a, fpx, fpy)

    def _record_hop(self, t: float, a: float, fpx: float, fpy: float) -> None:
        """The hop record of the touchdown the controller just detected (foot at ``fpx``,
        ``fpy``, m)."""
        p = self.params
        ctl = self.controller
        first = self._first_td
        self._first_td = False
        nan = math.nan
        L = self._loop
        self._records.append(
            HopRecord(
                t=t,
                hop=ctl.hops,
                foot_x=fpx,
                foot_z=fpy - p.foot_radius,
                vx_liftoff=nan if first else L.lo_vx,
                vz_liftoff=nan if first else L.lo_vz,
                td_angle_cmd=ctl.td_angle_cmd,
                td_angle=-a,
                stance_duration=nan if first else L.stance_dur,
                peak_accel=nan if first else L.last_peak_acc,
                apex_z=L.apex,
                liftoff_z=nan if first else L.lo_z,
                slip=nan if first else L.stance_slip,
                **self._onboard_hop_fields(),
            )
        )

    def _onboard_hop_fields(self) -> dict:
        """Target and SHOVE correction of the touchdown just detected (onboard stack only)."""
        nan = math.nan
        if not self._onboard:
            return {"target_x": nan, "target_z": nan, "shove_correction": 0.0}
        infos = self.controller.pop_hop_infos()
        info = infos[-1] if infos else None
        if info is None:
            return {"target_x": nan, "target_z": nan, "shove_correction": 0.0}
        return {
            "target_x": info.target.x if info.target is not None else nan,
            "target_z": info.target.z if info.target is not None else nan,
            "shove_correction": info.shove_correction,
            "vx_liftoff_est": info.v_lo[0],
            "vz_liftoff_est": info.v_lo[1],
            "vx_cmd": info.v_cmd[0],
            "vz_cmd": info.v_cmd[1],
            "td_angle_est": info.td_pitch_est,
            "td_angle_injected": info.attitude_error,
        }
