"""One stance from given touchdown conditions: the map v_o = f_s(v_i, theta, push) of thesis
section 2.2 ("Simulation Model"), run in the full simulator.

The deadbeat controller is fitted to this map (``hopper fit-dfphc``). Each call places the
robot with its toe on flat ground, moving at the touchdown velocity with the touchdown pitch,
sends the leg motor to its push-off angle at once (what the firmware does on touchdown), brakes
the tail (section 2.2), and runs until the toe leaves the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

from onboard.leg_model import motor_angle_at_rest

from ._params import SimParams
from ._simulation import Simulation

__all__ = ["StanceOutcome", "StanceRunner"]


@dataclass(frozen=True)
class StanceOutcome:
    """What one stance did. Velocities of the CG at the toe's liftoff, m/s; ``slip`` the toe's
    largest sliding distance along the ground beyond rolling, m; ``body_impact`` the chassis
    touched the ground; ``completed`` the toe left the ground within the time limit;
    ``duration`` s."""

    vx: float
    vz: float
    slip: float
    body_impact: bool
    completed: bool
    duration: float

    @property
    def valid(self) -> bool:
        """Usable for the fit: completed, no body impact, no slip beyond 2 mm."""
        return self.completed and not self.body_impact and self.slip < 0.002


class _StanceProbe:
    """A controller stand-in with fixed outputs: push-off motor angle, tail brake."""

    def __init__(self, motor_cmd: float, brake: float) -> None:
        from onboard.phase import Phase
        from onboard.raibert import ControllerOutput

        self.out = ControllerOutput(leg_motor_cmd=motor_cmd)
        self.brake = brake
        self.hops = 0
        self.td_angle_cmd = 0.0
        self.phase = Phase.STANCE

    def step(self, inp):
        self.out.tail_torque = self.brake * inp.tail_rate
        return self.out

    def reset(self) -> None:
        pass

    def set_estop(self, on: bool) -> None:
        pass


class StanceRunner:
    """Reuses one simulated world for many stances (building pymunk worlds costs more)."""

    def __init__(self, params: SimParams | None = None, *, brake: float = 1.5e-3) -> None:
        self.params = params if params is not None else SimParams()
        self._probe = _StanceProbe(0.0, brake)
        self.sim = Simulation(self.params, scenario="flat", seed=0)
        self.sim.controller = self._probe
        self._q_td = motor_angle_at_rest(self.params.leg, self.params.td_leg_length)

    def run(
        self,
        vx_td: float,
        vz_td: float,
        pitch: float,
        push: float,
        *,
        leg_length: float | None = None,
        timeout_s: float = 0.4,
    ) -> StanceOutcome:
        """Stance from touchdown velocity (vx_td, vz_td) m/s, touchdown pitch (rad) and a
        push-off of ``push`` rad of motor angle above the relaxed touchdown angle."""
        p = self.params
        sim = self.sim
        leg = p.td_leg_length if leg_length is None else leg_length
        q_td = motor_angle_at_rest(p.leg, leg)
        self._probe.out.leg_motor_cmd = q_td + push
        sim.place(0.0, 0.0, pitch=pitch, leg_length=leg, vx=vx_td, vz=vz_td, motor_angle=q_td)
        sim._loop.q_cmd = q_td + push  # the probe's command applies from the first physics step
        dt = p.dt
        r = p.foot_radius
        foot = sim.robot.foot
        x0, a0 = foot.position.x, foot.angle
        slip = 0.0
        t0 = sim.t
        started = False
        while sim.t - t0 < timeout_s:
            sim.step(dt)
            touching = sim._loop.contacts > 0
            if touching:
                started = True
                # rolling moves the toe centre by -r * (angle change); the rest is sliding
                s = abs((foot.position.x - x0) + r * (foot.angle - a0))
                slip = max(slip, s)
            elif started:
                tr = sim.truth()
                return StanceOutcome(tr.vx, tr.vz, slip, sim.fallen, True, sim.t - t0)
            if sim.fallen:
                break
        tr = sim.truth()
        return StanceOutcome(tr.vx, tr.vz, slip, sim.fallen, False, sim.t - t0)
