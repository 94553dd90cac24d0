"""The simulator process: sim2d physics + onboard stack behind the robot's Zenoh API.

Publishes RobotState and Truth every control tick (200 Hz by default) and a HopEvent per
touchdown. Everything else a robot owes the bus (the Acks, the pilot lease, the command
inboxes, ``info``, the liveliness token ``alive``) is the robot side's core,
:class:`robot_link.robot_side.core.RobotSide`, which this node runs on the simulation
thread, so a slow callback never delays the session.
"""

from __future__ import annotations

import math
import secrets
import sys
import threading
import time
from dataclasses import dataclass

import zenoh

from onboard import BrainParams, FirmwareParams, OnboardController, Phase, Target
from onboard.estimator import ESTIMATORS, estimator_params
from onboard.leap_envelope import choose_leap, refusal
from onboard.parameters import PARAMETERS, values_of, with_values
from robot_link import (
    FootholdPlan,
    HopEvent,
    MessageError,
    Mode,
    ModeCommand,
    ModeRequest,
    RobotState,
    Topics,
    Truth,
)
from robot_link.robot_side.core import CommandHandlers, RobotSide
from robot_link.robot_side.info import LeaseTiming, RobotInfo, limits_of
from robot_link.robot_side.lease import PilotLease
from robot_link.robot_side.params import ParamBinding
from robot_link.robot_side.supervisor import SafetyParams, Supervisor
from sim2d import SENSOR_MODELS, SimParams, Simulation, terrain_geometry

CONTROLLERS = ("dfphc", "raibert", "reference")
"""dfphc / raibert: the onboard stack with that velocity controller; reference: the
truth-fed Raibert controller the fidelity figures use (no footholds)."""
ESTIMATION = ("mocap", "onboard")
"""mocap: chapter 2's lab (motion capture streams position, velocity, attitude); onboard:
chapter 3's SHOVE from the robot's own sensors."""


def _or_zero(value: float) -> float:
    return value if math.isfinite(value) else 0.0


@dataclass(frozen=True)
class NodeOptions:
    """How the simulator process runs."""

    robot: str = "salto"
    scenario: str = "flat"
    seed: int = 0
    rate_hz: float = 200.0
    """State/Truth publish rate and command-handling rate, Hz."""
    realtime: bool = True
    """False (``--fast``): run as fast as the CPU allows."""
    controller: str = "dfphc"
    """One of CONTROLLERS."""
    estimation: str = "mocap"
    """One of ESTIMATION."""
    sensors: str = "realistic"
    """Sensor model (``sim2d._sensors.SENSOR_MODELS``): "realistic", as imperfect as
    Salto-1P's (docs/robot.md), or "ideal"."""
    estimator: str = "ours"
    """Onboard estimator (``onboard.estimator.ESTIMATORS``): "ours" or "thesis"."""


class SimNode:
    """One simulated robot on one Zenoh session. ``run()`` until ``stop()``."""

    def __init__(self, session: zenoh.Session, options: NodeOptions) -> None:
        self.options = options
        self.topics = Topics(options.robot)
        if options.controller not in CONTROLLERS or options.estimation not in ESTIMATION:
            raise ValueError(
                f"controller must be one of {CONTROLLERS} and estimation one of {ESTIMATION}"
            )
        if options.sensors not in SENSOR_MODELS or options.estimator not in ESTIMATORS:
            raise ValueError(
                f"sensors must be one of {tuple(SENSOR_MODELS)} and estimator one of "
                f"{tuple(ESTIMATORS)}"
            )
        controller = None
        if options.controller != "reference":
            est = estimator_params(options.estimator)
            controller = OnboardController(
                FirmwareParams(mocap=options.estimation == "mocap", **est.firmware_fields()),
                BrainParams(controller=options.controller, shove=est.shove),
            )
        params = SimParams(sensors=SENSOR_MODELS[options.sensors]())
        self.sim = Simulation(
            params, scenario=options.scenario, seed=options.seed, controller=controller
        )
        self._footholds: list[Target] = []
        limits = self.sim.controller.params  # one source for the robot's command limits
        self.supervisor = Supervisor(
            SafetyParams(vx_max=limits.vx_max, vz_min=limits.vz_min, vz_max=limits.vz_max),
            lease=PilotLease(first_token=secrets.randbits(32)),
        )
        self._setpoint_clamped = False
        self._publish_errors = 0
        self._stop = threading.Event()
        self.side = RobotSide(
            session,
            options.robot,
            info=self.describe,
            publishes=("state", "truth", "hop"),
            clock=lambda: self.sim.t,
            name="sim",
            supervisor=self.supervisor,
            commands=CommandHandlers(
                on_mode=self._on_mode,
                on_footholds=self._on_footholds,
                on_holder_change=self._drop_plan,
            ),
            params=self._param_binding(controller),
        )

    def _param_binding(self, controller: OnboardController | None) -> ParamBinding | None:
        """The onboard brain's tunable parameters (the reference controller has none)."""
        if controller is None:
            return None
        brain = controller.brain

        def apply(changes: dict[str, float]) -> None:
            brain.params = with_values(brain.params, changes)

        def safe_now() -> bool:  # in flight, or not hopping: never mid-stance
            hopping = self.supervisor.mode in (Mode.HOP, Mode.FOOTHOLDS, Mode.LEAP)
            return controller.phase is Phase.FLIGHT or not hopping

        return ParamBinding(
            specs=PARAMETERS, read=lambda: values_of(brain.params), apply=apply, safe_now=safe_now
        )

    @property
    def lease(self):
        """The lease desk (``robot_link.robot_side.lease_desk.LeaseDesk``)."""
        return self.side.lease

    @property
    def bad_messages(self) -> int:
        """Commands that did not decode plus messages that could not be published."""
        return self.side.bad_messages + self._publish_errors

    def describe(self) -> RobotInfo:
        """The robot description served on ``hopper/{robot}/info``."""
        p = self.supervisor.params
        o = self.options
        return RobotInfo(
            robot=o.robot,
            kind="simulator",
            planar=True,
            scenario=o.scenario,
            terrain=tuple(terrain_geometry(o.scenario)),
            limits=limits_of(p),
            vz_nominal=p.vz_nominal,
            rate_hz=o.rate_hz,
            has_truth=True,
            controller=o.controller,
            estimation=o.estimation,
            sensors=o.sensors,
            estimator=o.estimator if o.controller != "reference" else None,
            footholds=o.controller != "reference",
            friction_mu=self.sim.params.foot_friction * self.sim.params.ground_friction,
            lease=LeaseTiming.of(self.supervisor.lease.params),
            t=self.sim.t,
        )

    # -- the simulation thread --------------------------------------------------------------

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration: float | None = None) -> None:
        """Step, handle commands and publish until ``stop()`` (or ``duration`` sim seconds)."""
        dt = 1.0 / self.options.rate_hz
        start_wall = time.perf_counter()
        start_sim = self.sim.t
        while not self._stop.is_set():
            if duration is not None and self.sim.t - start_sim >= duration:
                break
            self.side.drain()
            self.side.tick()
            self._apply_setpoint()
            self.sim.step(dt)
            try:
                self._publish()
            except MessageError as exc:  # a bug upstream must not stop the robot
                self._publish_errors += 1
                print(f"sim: could not publish: {exc}", file=sys.stderr, flush=True)
            if self.options.realtime:
                lag = (self.sim.t - start_sim) - (time.perf_counter() - start_wall)
                if lag > 0:
                    self._stop.wait(lag)
                elif lag < -0.5:  # fell far behind (machine busy): do not try to catch up
                    start_wall = time.perf_counter() - (self.sim.t - start_sim)

    def _on_footholds(self, plan: FootholdPlan) -> None:
        """Keep the latest plan (the lease holder's only); follow it at once when already in
        foothold mode."""
        if not self.supervisor.authorize(plan):
            return
        self._footholds = [Target(f.x, f.z, f.vz) for f in plan.footholds]
        if self.supervisor.mode is Mode.FOOTHOLDS and self._onboard:
            self.sim.controller.set_footholds(self._footholds)

    def _drop_plan(self) -> None:
        """A new pilot (or none): the old one's footholds are not followed (the robot holds
        the spot until the new pilot commands)."""
        self._footholds = []
        if self._onboard:
            self.sim.controller.set_footholds([])

    @property
    def _onboard(self) -> bool:
        return self.options.controller != "reference"

    def _on_mode(self, cmd: ModeCommand, arrived: float) -> None:
        n = len(self._footholds) if self._onboard else 0
        previous = self.supervisor.mode
        decision = self.supervisor.on_mode(cmd, footholds=n)
        if (
            cmd.mode is ModeRequest.FOOTHOLDS
            and not self._onboard
            and not self.supervisor.estop
            and not decision.unauthorized
        ):
            decision = type(decision)(
                False,
                self.supervisor.mode,
                "the reference controller follows no footholds (run with --controller dfphc)",
            )
        if decision.accepted and cmd.mode is ModeRequest.LEAP:
            decision = self._leap(decision, previous)
        if decision.accepted:
            self.sim.set_estop(self.supervisor.estop)
            if cmd.mode is ModeRequest.LAND and self._onboard:
                self.sim.controller.set_landing(True)
            following = self.supervisor.mode is Mode.FOOTHOLDS
            if self._onboard:
                self.sim.controller.set_footholds(self._footholds if following else [])
            hopping = self.supervisor.mode in (Mode.HOP, Mode.FOOTHOLDS)
            truth = self.sim.truth()
            if hopping and truth.fallen:
                # A simulator convenience, like a handler picking the robot up.
                self.sim.reset(x=truth.x)
            self.sim.set_hopping(hopping)
        self._ack(
            command_seq=cmd.seq,
            accepted=decision.accepted,
            mode=decision.mode,
            reason=decision.reason,
            client=cmd.sender,
        )

    def _ack(self, **fields) -> None:
        self.side.ack(**fields)

    def _leap(self, decision, previous: Mode):
        """LEAP: from standing, to the plan's first foothold (chapter 4), at the liftoff vz
        the robot chooses (``leap_envelope.choose_leap``); refused (mode unchanged) unless the
        robot stands and the leap is within the measured envelope."""
        ctl = self.sim.controller
        if not self._onboard or not ctl.standing:
            why = (
                "the reference controller cannot leap"
                if not self._onboard
                else "the robot must stand first (mode stand or land)"
            )
            self.supervisor.mode = previous
            return type(decision)(False, previous, why)
        f = self._footholds[0]
        # The measured envelope, whoever asks: a leap beyond it is refused, not tried.
        why = refusal(ctl.foot, (f.x, f.z), fw=ctl.fw)
        if why:
            self.supervisor.mode = previous
            return type(decision)(False, previous, f"leap refused: {why}")
        choice = choose_leap(ctl.fw, ctl.foot, (f.x, f.z))  # its own vz, not the foothold's
        if not ctl.leap_to(f.x, f.z, choice.vz):
            self.supervisor.mode = previous
            return type(decision)(False, previous, "leap refused by the robot")
        reason = f"leaps {f.x - ctl.foot[0]:+.2f} m at vz {choice.vz:.2f} m/s, lands balanced"
        return type(decision)(True, decision.mode, reason)

    def _apply_setpoint(self) -> None:
        if self.supervisor.mode is Mode.FOOTHOLDS:
            return  # the footholds set the velocity
        sp = self.side.setpoint()
        if self._onboard and self.supervisor.mode is Mode.HOP:
            # Idle means station-keeping: with no fresh command the robot holds the spot
            # where commands stopped instead of hopping at vx = 0, which drifts.
            ctl = self.sim.controller
            if not sp.fresh and ctl.holding is None:
                ctl.hold_position(sp.vz)
            elif sp.fresh and ctl.holding is not None:
                ctl.set_footholds([])
        self._setpoint_clamped = sp.clamped or self.sim.set_command(vx=sp.vx, vz=sp.vz)[2]

    def _next(self, name: str) -> int:
        return self.side.next_seq(name)

    def _publish(self) -> None:
        truth = self.sim.truth()
        est = self.sim.estimate()
        cmd_vx, cmd_vz = self.sim.command
        sup = self.supervisor
        state = RobotState(
            seq=self._next("state"),
            t=est.t,
            mode=sup.mode,
            phase=est.phase,
            x=est.x,
            z=est.z,
            pitch=est.pitch,
            pitch_rate=truth.pitch_rate,
            vx=est.vx,
            vz=est.vz,
            leg_length=est.leg_length,
            tail_angle=truth.tail_angle,
            cmd_vx=cmd_vx,
            cmd_vz=cmd_vz,
            clamped=self._setpoint_clamped,
            estop=sup.estop,
            hops=est.hops,
            cmd_seq=sup.echo_seq,
            estop_epoch=sup.estop_epoch,
        )
        self.side.put("state", state)
        self.side.put(
            "truth",
            Truth(
                seq=self._next("truth"),
                t=truth.t,
                x=truth.x,
                z=truth.z,
                pitch=truth.pitch,
                pitch_rate=truth.pitch_rate,
                vx=truth.vx,
                vz=truth.vz,
                leg_length=truth.leg_length,
                tail_angle=truth.tail_angle,
                foot_x=truth.foot_x,
                foot_z=truth.foot_z,
                in_stance=truth.in_stance,
                fallen=truth.fallen,
            ),
        )
        for rec in self.sim.pop_hop_records():
            has_target = math.isfinite(rec.target_x)
            event = HopEvent(
                seq=self._next("hop"),
                t=rec.t,
                hop=rec.hop,
                has_target=has_target,
                target_x=rec.target_x if has_target else 0.0,
                target_z=rec.target_z if has_target else 0.0,
                error_x=rec.foot_x - rec.target_x if has_target else 0.0,
                shove_correction=rec.shove_correction,
                foot_x=rec.foot_x,
                foot_z=rec.foot_z,
                # The first touchdown has no previous liftoff: NaN there, 0 on the wire.
                vx_lo=_or_zero(rec.vx_liftoff),
                vz_lo=_or_zero(rec.vz_liftoff),
                td_angle_cmd=rec.td_angle_cmd,
                td_angle=rec.td_angle,
                vx_cmd=_or_zero(rec.vx_cmd),
                vz_cmd=_or_zero(rec.vz_cmd),
                stance_time=_or_zero(rec.stance_duration),
                slip=_or_zero(rec.slip),
                params_version=self.side.params.version if self.side.params else 0,
            )
            self.side.put("hop", event)

    def close(self) -> None:
        """Undeclare everything (the session itself is closed by its owner)."""
        self.side.close()
