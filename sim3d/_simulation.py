"""Closed-loop 3D Salto-1P simulation: MuJoCo physics at 2 kHz, firmware at 1 kHz.

Each physics step applies the planar simulator's actuator model, the same functions
(``sim2d._leg_physics``): the series-elastic leg force along the slide joint (equal and
opposite on chassis and foot), the leg motor's step with its rotor's reaction on the chassis
about body y, and the tail motor's torque within its torque-speed line, equal and opposite on
chassis and wheel; the thrusters are the model's actuators. All as ``qfrc_applied`` /
``ctrl`` before ``mj_step``. MuJoCo's contacts give the toe's friction on the floor; the
chassis box touching the floor is a fall (latched until reset).

The firmware tick (every ``control_every`` steps) samples the 3-axis sensors
(:class:`sim3d.Sensors3d`, the planar sensor model on every axis) from the 3D chassis'
body-frame quantities (rates about body x, y, z, specific force along them, crank, motor and
tail encoders), hands the controller that (and, for a truth-fed controller, the true roll,
yaw and lateral speed: :class:`Input3d`), and applies its commands. The hop records are the planar
simulator's (``sim2d.HopRecord``), measured the same way: stance = toe contact (a gap of
up to 2 ms, a bounce of the toe at impact, does not end it), peak
acceleration = the peak leg force over chassis + wheel mass, apex = the CG's highest point
sampled at the ticks.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from onboard.leg_model import crank_angle, motor_angle_at_rest
from sim2d import HopRecord, leg_physics

from ._control import Controller3d, Input3d, SagittalController3d, ThrusterPd, euler_zxy
from ._model import build_model
from ._mujoco import require_mujoco
from ._params import Sim3dParams
from ._sensors import Sensors3d

__all__ = ["Simulation3d", "Truth3d"]

_DEBOUNCE = 4
"""Physics steps (2 ms) the toe may leave the floor and come back within the same stance:
MuJoCo's soft contact can throw the 5 g toe off the floor for a step at a 3 m/s impact,
which is no flight (a real one lasts hundreds of ms)."""
_NEVER = -(10**12)


@dataclass(frozen=True)
class Truth3d:
    """Ground truth at ``t`` (s). ``x``, ``y``, ``z``, ``vx``, ``vy``, ``vz``: the whole
    robot's CG (m, m/s, world, +z up). ``yaw``, ``roll``, ``pitch``: the chassis' ZXY Euler
    angles (rad; pitch as the planar model's, positive puts the foot behind the CG);
    ``rate_x``, ``rate_y``, ``rate_z``: body-frame angular velocity (rad/s). ``leg_length``
    (m), ``tail_angle`` (rad, wheel relative to chassis about +y), ``motor_angle`` (rad),
    ``spring_twist`` (rad); ``foot_x``, ``foot_y``, ``foot_z``: the toe's lowest point (m);
    ``in_stance``: the toe touches the floor; ``fallen``: the chassis did (latched);
    ``thrust_front``, ``thrust_back``: the thrusters' forces in force, N."""

    t: float
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    yaw: float
    roll: float
    pitch: float
    rate_x: float
    rate_y: float
    rate_z: float
    leg_length: float
    tail_angle: float
    motor_angle: float
    spring_twist: float
    foot_x: float
    foot_y: float
    foot_z: float
    in_stance: bool
    fallen: bool
    thrust_front: float
    thrust_back: float


def _rotation(qw: float, qx: float, qy: float, qz: float) -> tuple[tuple[float, ...], ...]:
    """The rotation matrix (rows) of the unit quaternion (w, x, y, z)."""
    return (
        (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)),
        (2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)),
        (2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)),
    )


def _quaternion_zxy(yaw: float, roll: float, pitch: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of Rz(yaw) Rx(roll) Ry(pitch)."""
    cz, sz = math.cos(yaw / 2), math.sin(yaw / 2)
    cx, sx = math.cos(roll / 2), math.sin(roll / 2)
    cy, sy = math.cos(pitch / 2), math.sin(pitch / 2)
    # qz * qx = (cz cx, cz sx, sz sx, sz cx); then * qy
    a = (cz * cx, cz * sx, sz * sx, sz * cx)
    return (
        a[0] * cy - a[2] * sy,
        a[1] * cy - a[3] * sy,
        a[0] * sy + a[2] * cy,
        a[3] * cy + a[1] * sy,
    )


class Simulation3d:
    """The 3D Salto-1P in a MuJoCo world, controller in the loop.

    ``Simulation3d(Sim3dParams(), seed=0)`` drops the robot upright over the origin; it hops
    in place by default (the onboard stack's command vx = 0, vz = 3 m/s) with roll and yaw
    held at zero. Same parameters and seed => the same trajectory.
    """

    def __init__(
        self,
        params: Sim3dParams | None = None,
        seed: int = 0,
        controller: Controller3d | None = None,
    ) -> None:
        self._mj = require_mujoco()
        self.params = params if params is not None else Sim3dParams()
        p = self.params
        q = p.planar
        self.seed = seed
        self._rng = random.Random(seed)
        lateral = random.Random(f"{seed}:lateral")  # what only 3 axes have (Sensors3d)
        self.sensors = Sensors3d(q.sensors, self._rng, q.leg.gear_ratio, lateral)
        if controller is None:
            controller = SagittalController3d(thrusters=ThrusterPd(robot=p))
        self.controller = controller
        self.model = build_model(p)
        self.data = self._mj.MjData(self.model)
        # MjData's arrays are views of its memory: taken once (each property read makes one)
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._qfrc, self._ctrl = self.data.qfrc_applied, self.data.ctrl
        m = self.model
        self._ileg = m.jnt_qposadr[m.joint("leg").id]
        self._dleg = m.jnt_dofadr[m.joint("leg").id]
        self._itail = m.jnt_qposadr[m.joint("tail").id]
        self._dtail = m.jnt_dofadr[m.joint("tail").id]
        self._toe = m.geom("toe").id
        self._chassis_geom = m.geom("chassis").id
        self._floor = m.geom("floor").id
        self._leg_physics = leg_physics(q)
        self._every = q.control_every
        self._tick_dt = q.dt * q.control_every
        self._mocap_every = max(1, int(round(0.01 / q.dt)))  # 100 Hz
        self._m_c = q.chassis_mass + q.wheel_mass
        self._m = q.total_mass
        self._inp = Input3d(self.sensors.reading)
        self.estop = False
        self._nstep = 0
        self._records: list[HopRecord] = []
        self.reset()

    # --- commands ---------------------------------------------------------------------------
    def set_command(self, vx: float, vz: float = 3.0) -> tuple[float, float, bool]:
        """Desired liftoff velocity in the sagittal plane (m/s); the clamped (vx, vz, clamped)."""
        return self.controller.set_command(vx, vz)

    def set_estop(self, on: bool) -> None:
        """E-stop: tail and thrusters off, leg motor limp, until cleared."""
        self.estop = bool(on)
        self.controller.set_estop(self.estop)

    def set_hopping(self, on: bool) -> None:
        self.controller.set_hopping(on)

    def push(self, dvx: float = 0.0, dvy: float = 0.0, dvz: float = 0.0) -> None:
        """Add (dvx, dvy, dvz) m/s to the robot's velocity (world frame)."""
        v = self.data.qvel
        v[0] += dvx
        v[1] += dvy
        v[2] += dvz

    # --- placing ------------------------------------------------------------------------------
    def reset(self, x: float = 0.0, y: float = 0.0, *, roll: float = 0.0, yaw: float = 0.0) -> None:
        """Put the robot back at (``x``, ``y``) with its toe ``drop_height`` above the floor,
        upright in pitch (``roll``, ``yaw`` rad to start tilted or turned), at rest; clears the
        fall flag and the controller (its estimate starts where the robot was put down)."""
        q = self.params.planar
        self.place(x, y, q.drop_height, roll=roll, yaw=yaw)
        ctl = self.controller
        ctl.reset()
        ctl.set_estop(self.estop)
        R = self._frame()[0]  # at rest: the specific force is R^T (0, 0, g)
        g = q.gravity
        rest = (R[2][0] * g, R[2][1] * g, R[2][2] * g)
        rd = self.sensors.read3(self.t, (0.0, 0.0, 0.0), rest, 0.0, 0.0, 0.0)
        cx, _, cz, _, _, _ = self._cg()
        ctl.initialize_at_rest(rd, cx, cz)

    def place(
        self,
        x: float,
        y: float,
        foot_z: float,
        *,
        pitch: float = 0.0,
        roll: float = 0.0,
        yaw: float = 0.0,
        leg_length: float | None = None,
        vx: float = 0.0,
        vy: float = 0.0,
        vz: float = 0.0,
    ) -> None:
        """The toe's lowest point at (``x``, ``y``, ``foot_z``) (m), the chassis at ZXY Euler
        (``yaw``, ``roll``, ``pitch``) (rad), the leg ``leg_length`` (m, default the touchdown
        length) with its spring relaxed, every body moving at (vx, vy, vz) (m/s) without
        rotation. Clears the fall flag and the stance bookkeeping."""
        q = self.params.planar
        leg = q.td_leg_length if leg_length is None else leg_length
        d = self.data
        quat = _quaternion_zxy(yaw, roll, pitch)
        R = _rotation(*quat)
        foot = (x, y, foot_z + q.foot_radius)
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[0:3] = [foot[i] + leg * R[i][2] for i in range(3)]
        d.qpos[3:7] = quat
        d.qpos[self._ileg] = leg
        d.qvel[0:3] = (vx, vy, vz)
        d.qfrc_applied[:] = 0.0
        d.ctrl[:] = 0.0
        d.time = self.t
        self._mj.mj_forward(self.model, d)
        self._q = motor_angle_at_rest(q.leg, leg)
        self._qd = 0.0
        self._q_cmd = self._q
        self._limp = False
        self._ut_cmd = 0.0
        self._fallen = False
        self._in_contact = False
        self._t_contact = math.nan
        self._peak_force = 0.0
        self._last_peak_acc = math.nan
        self._stance_dur = math.nan
        self._contact_foot = (math.nan, math.nan)
        self._stance_slip = math.nan
        self._lo = (math.nan, math.nan, math.nan)  # liftoff CG z, vx, vz
        self._off_step = _NEVER  # the step the toe last left the floor (a pending liftoff)
        self._off = (math.nan,) * 6  # its time, toe x, y, CG z, vx, vz
        self._apex = -math.inf
        self._first_td = True
        self._prev_cv = (vx, vy, vz)

    # --- state ------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulation time, s."""
        return self._nstep * self.params.planar.dt

    @property
    def hop_count(self) -> int:
        return self.controller.hops

    @property
    def fallen(self) -> bool:
        return self._fallen

    @property
    def command(self) -> tuple[float, float]:
        return self.controller.command

    def _frame(self):
        """(R, chassis position, chassis velocity, body rates, leg, leg rate) now."""
        qp = self._qpos.tolist()  # one call for every coordinate (an item costs ~0.2 us)
        qv = self._qvel.tolist()
        R = _rotation(qp[3], qp[4], qp[5], qp[6])
        return R, qp[0:3], qv[0:3], qv[3:6], qp[self._ileg], qv[self._dleg]

    @staticmethod
    def _foot(R, c, v, w, leg, leg_rate):
        """The foot centre's position and velocity (world, m and m/s)."""
        ax, ay, az = R[0][2], R[1][2], R[2][2]  # body z in the world
        rx, ry, rz = -leg * ax, -leg * ay, -leg * az  # chassis CG to foot
        # world angular velocity (R w) x r, plus the slide's own speed along -z_body
        wx = R[0][0] * w[0] + R[0][1] * w[1] + R[0][2] * w[2]
        wy = R[1][0] * w[0] + R[1][1] * w[1] + R[1][2] * w[2]
        wz = R[2][0] * w[0] + R[2][1] * w[1] + R[2][2] * w[2]
        fp = (c[0] + rx, c[1] + ry, c[2] + rz)
        fv = (
            v[0] + wy * rz - wz * ry - leg_rate * ax,
            v[1] + wz * rx - wx * rz - leg_rate * ay,
            v[2] + wx * ry - wy * rx - leg_rate * az,
        )
        return fp, fv

    def _cg(self) -> tuple[float, float, float, float, float, float]:
        """The whole robot's CG (x, y, z) and velocity (vx, vy, vz), m and m/s."""
        R, c, v, w, leg, leg_rate = self._frame()
        fp, fv = self._foot(R, c, v, w, leg, leg_rate)
        mc, mf, m = self._m_c, self.params.planar.foot_mass, self._m
        pos = [(mc * c[i] + mf * fp[i]) / m for i in range(3)]
        vel = [(mc * v[i] + mf * fv[i]) / m for i in range(3)]
        return pos[0], pos[1], pos[2], vel[0], vel[1], vel[2]

    def _contacts(self) -> tuple[bool, bool]:
        """(toe on the floor, chassis on the floor) in the current contact list."""
        d = self.data
        toe = body = False
        for a, b in d.contact.geom.tolist():
            if self._toe in (a, b):
                toe = True
            elif self._chassis_geom in (a, b):
                body = True
        return toe, body

    def truth(self) -> Truth3d:
        """Ground-truth sample (see :class:`Truth3d`)."""
        q = self.params.planar
        R, c, v, w, leg, leg_rate = self._frame()
        fp, _ = self._foot(R, c, v, w, leg, leg_rate)
        x, y, z, vx, vy, vz = self._cg()
        yaw, roll, pitch = euler_zxy(R)
        toe, _ = self._contacts()
        d = self.data
        return Truth3d(
            t=self.t,
            x=x,
            y=y,
            z=z,
            vx=vx,
            vy=vy,
            vz=vz,
            yaw=yaw,
            roll=roll,
            pitch=pitch,
            rate_x=w[0],
            rate_y=w[1],
            rate_z=w[2],
            leg_length=leg,
            tail_angle=d.qpos.item(self._itail),
            motor_angle=self._q,
            spring_twist=self._q / q.leg.gear_ratio - crank_angle(q.leg, leg),
            foot_x=fp[0],
            foot_y=fp[1],
            foot_z=fp[2] - q.foot_radius,
            in_stance=toe,
            fallen=self._fallen,
            thrust_front=d.ctrl.item(0),
            thrust_back=d.ctrl.item(1),
        )

    def pop_hop_records(self) -> list[HopRecord]:
        """Hop records (one per controller touchdown) since the last call."""
        out = self._records
        self._records = []
        return out

    # --- stepping ---------------------------------------------------------------------------
    def run(
        self, seconds: float | None = None, *, hops: int | None = None, timeout_s: float = 120.0
    ) -> None:
        """Advance ``seconds``, or until ``hops`` more touchdowns (at most ``timeout_s``
        simulated seconds, stopping at a fall)."""
        if (seconds is None) == (hops is None):
            raise ValueError("give exactly one of seconds or hops")
        if seconds is not None:
            self.step(seconds)
            return
        target = self.hop_count + int(hops)
        t_end = self.t + timeout_s
        while self.hop_count < target and self.t < t_end and not self._fallen:
            self.step(0.01)

    def step(self, duration_s: float) -> None:  # noqa: C901 - one physics step, read top-down
        """Advance by ``round(duration_s / dt)`` physics steps with the controller inside."""
        q = self.params.planar
        dt = q.dt
        n = int(round(duration_s / dt))
        m, d = self.model, self.data
        mj_step = self._mj.mj_step
        qpos, qvel, qfrc = self._qpos, self._qvel, self._qfrc
        ileg, dleg, dtail = self._ileg, self._dleg, self._dtail
        crank, leg_force, leg_motor, tail_torque = self._leg_physics
        every = self._every
        toe_id, chassis_id = self._toe, self._chassis_geom
        contact = d.contact
        nstep = self._nstep
        qm, qd = self._q, self._qd
        try:
            for _ in range(n):
                leg = float(qpos[ileg])
                leg_rate = float(qvel[dleg])
                w_rel = float(qvel[dtail])  # the wheel's rate relative to the chassis about +y
                ma, th_c = crank(leg)
                if nstep % every == 0:
                    self._nstep, self._q = nstep, qm
                    self._tick(th_c)
                force, tau_s = leg_force(qm, th_c, ma, leg_rate)
                qm, qd, m_react = leg_motor(qm, qd, self._q_cmd, self._limp, tau_s)
                ut = tail_torque(self._ut_cmd, w_rel)
                qfrc[dleg] = force  # foot out along -z_body, the chassis the other way
                qfrc[dtail] = -ut  # the wheel gets -ut about +y, the chassis +ut
                qfrc[4] = m_react  # the rotor's reaction on the chassis about body +y
                mj_step(m, d)
                nstep += 1
                # contacts of the step just taken (found at its start)
                toe = False
                if d.ncon:
                    for a, b in contact.geom.tolist():
                        if a == toe_id or b == toe_id:
                            toe = True
                        elif a == chassis_id or b == chassis_id:
                            self._fallen = True
                if toe:
                    if not self._in_contact:
                        self._in_contact = True
                        if nstep - self._off_step <= _DEBOUNCE:  # a one-step bounce
                            self._off_step = _NEVER
                        else:
                            self._t_contact = nstep * dt
                            self._peak_force = force
                            self._contact_foot = self._toe_xy()
                    elif force > self._peak_force:
                        self._peak_force = force
                elif self._in_contact:
                    # off the floor: a liftoff unless the toe is back within _DEBOUNCE steps
                    self._in_contact = False
                    self._off_step = nstep
                    fx, fy = self._toe_xy()
                    _, _, z, vx, _, vz = self._cg()
                    self._off = (nstep * dt, fx, fy, z, vx, vz)
                elif self._off_step != _NEVER and nstep - self._off_step > _DEBOUNCE:
                    self._off_step = _NEVER
                    t_off, fx, fy, z, vx, vz = self._off
                    self._stance_dur = t_off - self._t_contact
                    c0 = self._contact_foot
                    self._stance_slip = math.hypot(fx - c0[0], fy - c0[1])
                    self._last_peak_acc = self._peak_force / self._m_c
                    self._lo = (z, vx, vz)
                    self._apex = -math.inf
        finally:
            self._nstep, self._q, self._qd = nstep, qm, qd

    def _toe_xy(self) -> tuple[float, float]:
        R, c, v, w, leg, leg_rate = self._frame()
        return c[0] - leg * R[0][2], c[1] - leg * R[1][2]

    def _tick(self, th_c: float) -> None:
        """One firmware tick on the state at the start of the current physics step."""
        q = self.params.planar
        t = self.t
        R, c, v, w, leg, leg_rate = self._frame()
        h = self._tick_dt
        prev = self._prev_cv
        fx = (v[0] - prev[0]) / h
        fy = (v[1] - prev[1]) / h
        fz = (v[2] - prev[2]) / h + q.gravity
        self._prev_cv = v
        # the specific force in the body frame (R^T f)
        bx = R[0][0] * fx + R[1][0] * fy + R[2][0] * fz
        by = R[0][1] * fx + R[1][1] * fy + R[2][1] * fz
        bz = R[0][2] * fx + R[1][2] * fy + R[2][2] * fz
        tail = self._qpos.item(self._itail)
        inp = self._inp
        inp.reading = self.sensors.read3(t, (w[0], w[1], w[2]), (bx, by, bz), th_c, self._q, tail)
        yaw, roll, pitch = euler_zxy(R)
        # ZXY Euler rates from the body rates
        sp, cp = math.sin(pitch), math.cos(pitch)
        inp.t = t
        inp.roll, inp.yaw = roll, yaw
        inp.roll_rate = cp * w[0] + sp * w[2]
        inp.yaw_rate = (-sp * w[0] + cp * w[2]) / max(math.cos(roll), 1e-6)
        fp, fv = self._foot(R, c, v, w, leg, leg_rate)
        mc, mf, m = self._m_c, q.foot_mass, self._m
        z = (mc * c[2] + mf * fp[2]) / m
        # the CG's velocity along the heading's left axis (Rz(yaw) y = (-sin, cos, 0))
        inp.vy = (
            -math.sin(yaw) * (mc * v[0] + mf * fv[0]) + math.cos(yaw) * (mc * v[1] + mf * fv[1])
        ) / m
        if z > self._apex and not self._in_contact:
            self._apex = z
        ctl = self.controller
        sag = getattr(ctl, "sagittal", None)
        if sag is not None and sag.fw.mocap and self._nstep % self._mocap_every == 0:
            sag.on_mocap(
                (mc * c[0] + mf * fp[0]) / m, z, (mc * v[0] + mf * fv[0]) / m,
                (mc * v[2] + mf * fv[2]) / m, pitch,
            )  # fmt: skip
        out = ctl.step(inp)
        self._ut_cmd = out.tail_torque
        self._q_cmd = out.leg_motor_cmd
        self._limp = out.leg_limp
        ctrl = self._ctrl
        ctrl[0] = out.thrust_front
        ctrl[1] = out.thrust_back
        if out.touchdown:
            self._record_hop(t, pitch, fp)

    def _record_hop(self, t: float, pitch: float, fp) -> None:
        q = self.params.planar
        first = self._first_td
        self._first_td = False
        nan = math.nan
        ctl = self.controller
        sag = getattr(ctl, "sagittal", None)
        infos = sag.pop_hop_infos() if sag is not None else []
        info = infos[-1] if infos else None
        lo_z, lo_vx, lo_vz = self._lo
        self._records.append(
            HopRecord(
                t=t,
                hop=ctl.hops,
                foot_x=fp[0],
                foot_z=fp[2] - q.foot_radius,
                vx_liftoff=nan if first else lo_vx,
                vz_liftoff=nan if first else lo_vz,
                td_angle_cmd=getattr(ctl, "td_angle_cmd", nan),
                td_angle=pitch,
                stance_duration=nan if first else self._stance_dur,
                peak_accel=nan if first else self._last_peak_acc,
                apex_z=self._apex,
                liftoff_z=nan if first else lo_z,
                slip=nan if first else self._stance_slip,
                target_x=nan if info is None or info.target is None else info.target.x,
                target_z=nan if info is None or info.target is None else info.target.z,
                shove_correction=0.0 if info is None else info.shove_correction,
            )
        )
