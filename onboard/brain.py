"""The per-hop layer ("brain") of the onboard stack: what to aim for, and which touchdown
conditions get there (thesis chapters 2-3). Pure code: the firmware calls it at touchdown, at
liftoff and during flight, with its estimates.

* Velocity-command mode: the commanded liftoff velocity, with the joystick limits of section 3.3
  (horizontal speed limited when the commanded vz is low, so the robot does not stumble).
* Foothold mode: a queue of targets; at each touchdown the next one becomes the target of the
  flight after this stance (section 2.2, "Physical experiments"); the velocity planner
  (:func:`onboard.dfphc.planned_takeoff_velocity`) turns it into a takeoff velocity.
* Velocity controller: DFPHC (the fitted polynomials, re-evaluated through flight as the
  estimated vz changes, section 3.2 "Velocity Control") or the Raibert baseline (section 2.3:
  foot offset ``v Ts/2 + K (v - v_des)``; the push-off looked up from the target takeoff vz
  in a linearly interpolated table of six measured (push, steady-state hopping vz) pairs, and
  Ts in a second one of (steady-state vz, stance duration); no feedback on the thrust).
* SHOVE attitude correction at liftoff (:mod:`onboard.shove`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from .dfphc import DfphcModel, flight_time, load_default_model
from .limits import COMMAND_LIMITS
from .shove import ShoveParams, pitch_correction

__all__ = ["Brain", "BrainParams", "Target", "horizontal_speed_limit", "interpolate"]


RAIBERT_PUSH_TABLE: tuple[tuple[float, float], ...] = (
    (15.0, 1.875),
    (19.0, 2.426),
    (23.0, 2.96),
    (27.0, 3.476),
    (31.0, 3.945),
    (35.0, 4.425),
)
"""(push-off motor angle above the touchdown angle, rad; steady-state takeoff vz, m/s) of
in-place hopping with the onboard stack (motion capture, seed 0), measured by ``hopper
fit-raibert`` (:mod:`sim2d.fit_raibert`)."""

RAIBERT_STANCE_TABLE: tuple[tuple[float, float], ...] = (
    (1.875, 0.057),
    (2.426, 0.0609),
    (2.96, 0.066),
    (3.476, 0.072),
    (3.945, 0.0788),
    (4.425, 0.0883),
)
"""(steady-state takeoff vz, m/s; stance duration, s, touchdown to liftoff as the firmware
detects them) of the same hopping as :data:`RAIBERT_PUSH_TABLE`, measured by ``hopper
fit-raibert``."""


def interpolate(pairs, x: float) -> float:
    """Linear interpolation in a table of (x, y) pairs with x strictly increasing, held at the
    end pairs' y beyond them (the lookup tables of section 2.3)."""
    if len(pairs) < 2 or any(b[0] <= a[0] for a, b in zip(pairs, pairs[1:], strict=False)):
        raise ValueError(f"need two or more pairs with x strictly increasing, got {pairs!r}")
    if x <= pairs[0][0]:
        return float(pairs[0][1])
    for (x0, y0), (x1, y1) in zip(pairs, pairs[1:], strict=False):
        if x <= x1:
            return float(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    return float(pairs[-1][1])


@dataclass(frozen=True)
class Target:
    """A foothold: position (m, world x and z of the terrain top) and the takeoff vz toward it
    (m/s)."""

    x: float
    z: float
    vz: float = 3.0


@dataclass(frozen=True)
class BrainParams:
    """Per-hop planning and control parameters (SI)."""

    controller: str = "dfphc"
    """"dfphc" or "raibert"."""
    gravity: float = 9.81
    """g, m/s^2."""
    vx_max: float = COMMAND_LIMITS.vx_max
    """Largest commanded |vx| in velocity mode, m/s (docs/architecture.md, "Safety rules")."""
    vx_per_vz: float = 0.5
    """Section 3.3 joystick limit: |vx| <= vx_per_vz * vz, 1 (low hops, slow hops)."""
    vz_min: float = COMMAND_LIMITS.vz_min
    """Smallest takeoff vz, m/s."""
    vz_max: float = COMMAND_LIMITS.vz_max
    """Largest takeoff vz, m/s."""
    td_pitch_max: float = math.radians(25.0)
    """Clamp of the commanded touchdown pitch, rad (the fit's range; the lab clamped at 45)."""
    td_leg_length: float = 0.2275
    """Leg length at touchdown, m (operating length)."""
    # --- Raibert baseline (section 2.3) -------------------------------------------------------
    raibert_k: float = 0.018
    """K, s: foot offset per m/s of velocity error. ``hopper experiment random-walk`` picks
    its own K by a sweep (0.011 s on seed 0, 0.017 s on seeds 1-2); this default serves the
    velocity-command mode."""
    raibert_push_table: tuple[tuple[float, float], ...] = RAIBERT_PUSH_TABLE
    """Raibert thrust: (push-off motor angle above the touchdown angle, rad; steady-state
    in-place hopping takeoff vz, m/s) pairs, vz increasing. The push is looked up from the
    target takeoff vz by linear interpolation (held at the end pairs beyond them); the
    thesis' table of leg length l against vz (section 2.3). Measured by ``hopper
    fit-raibert``."""
    raibert_stance_table: tuple[tuple[float, float], ...] = RAIBERT_STANCE_TABLE
    """Raibert neutral point: (steady-state hopping takeoff vz, m/s; stance duration Ts, s)
    pairs, vz increasing; Ts for ``v Ts / 2`` is looked up from the target takeoff vz
    (section 2.3's second table). Measured by ``hopper fit-raibert``."""
    push_max: float = 36.0
    """Largest push-off motor angle above the touchdown angle, rad (motor range)."""
    shove: ShoveParams = field(default_factory=ShoveParams)
    """SHOVE gains and clamps."""
    shove_enabled: bool = True
    """False: no attitude correction (gyro integration alone; Fig. 3.6's control run)."""
    plan_stance_time: float = 0.068
    """Stance duration the planner accounts for, s; 0 gives the thesis' planner, which treats
    the foot placements as the CG's flight end points (see :meth:`Brain.takeoff_velocity`)."""


def horizontal_speed_limit(p: BrainParams, vz: float) -> float:
    """Largest commanded |vx| (m/s) at takeoff vz (m/s): ``min(vx_max, vx_per_vz * vz)``
    (section 3.3: "limited when the commanded vertical velocity is low")."""
    return max(0.0, min(p.vx_max, p.vx_per_vz * vz))


class Brain:
    """Per-hop decisions. State in, commands out; the caller owns time and I/O."""

    def __init__(self, params: BrainParams | None = None, model: DfphcModel | None = None):
        self.params = params if params is not None else BrainParams()
        if self.params.controller not in ("dfphc", "raibert"):
            raise ValueError(f"unknown controller {self.params.controller!r}")
        self.model = model if model is not None else load_default_model()
        self.vx_cmd = 0.0
        self.vz_cmd = 3.0
        self.queue: deque[Target] = deque()
        self.launched_toward: Target | None = None
        """The foothold the current flight (or the coming one) was launched toward."""
        self.last_target: Target | None = None
        self._vz_push = tuple((vz, q) for q, vz in self.params.raibert_push_table)
        """The Raibert push table keyed by vz: (vz, push) pairs."""
        if self.params.controller == "raibert":  # bad tables fail here, not at a touchdown
            interpolate(self._vz_push, 3.0)
            interpolate(self.params.raibert_stance_table, 3.0)
        self.planned = (0.0, 3.0)
        """The takeoff velocity (vx, vz) the coming stance aims for, m/s."""
        self.td_pitch_cmd = 0.0
        self.predicted_vi = (0.0, -3.0)
        """Touchdown velocity (vx, vz) the last flight plan predicted, m/s."""
        self.last_correction = 0.0
        """SHOVE correction of the last liftoff, rad."""
        self.wheel_td = 0.0
        """DFPHC: tail wheel speed predicted for the coming touchdown, rad/s (the angular
        momentum the last stance left; :meth:`DfphcModel.next_wheel_speed`)."""
        self._stance_in: tuple[float, float, float, float] | None = None
        """(v_ix, v_iz, v_tz, wheel) of the last hopping stance, for :attr:`wheel_td`."""
        self._wheel_key: tuple | None = None
        self._wheel_next = 0.0
        """:attr:`wheel_td` for the inputs ``_wheel_key`` (f_spin, memoised)."""

    # --- commands ---------------------------------------------------------------------------
    def set_velocity(self, vx: float, vz: float) -> tuple[float, float, bool]:
        """Velocity-command mode (m/s); returns the limited (vx, vz, clamped). NaN raises."""
        if not (math.isfinite(vx) and math.isfinite(vz)):
            raise ValueError(f"velocity command must be finite numbers, got vx={vx!r}, vz={vz!r}")
        p = self.params
        cvz = min(max(vz, p.vz_min), p.vz_max)
        lim = horizontal_speed_limit(p, cvz)
        cvx = min(max(vx, -lim), lim)
        self.vx_cmd, self.vz_cmd = cvx, cvz
        return cvx, cvz, (cvx != vx or cvz != vz)

    def set_footholds(self, targets: list[Target]) -> None:
        """Replace the foothold queue (empty: back to velocity mode)."""
        self.queue = deque(targets)
        if not targets:
            self.launched_toward = None

    @property
    def following_footholds(self) -> bool:
        return bool(self.queue) or self.launched_toward is not None

    # --- planning ----------------------------------------------------------------------------
    def takeoff_velocity(
        self, foot_x: float, foot_z: float, x: float, vx: float, vz: float
    ) -> tuple[float, float]:
        """The takeoff velocity (m/s) the stance at the coming touchdown should produce.

        ``foot_x, foot_z``: predicted foot placement p_l (m); ``x``, ``vx``, ``vz``: CG
        estimate now (m, m/s). Foothold mode aims at the queue's head (or holds the last
        foothold once the queue is empty); velocity mode returns the command.

        The thesis' planner (``plan_stance_time = 0``) sets ``v_tx = (p_tx - p_lx) / t_f``. The
        CG is not over the foot at either end of the flight, though: it touches down
        ``l sin(theta_c)`` from the foot and moves ~``(v_ix + v_tx) Ts / 2`` during the stance,
        and the next touchdown has it ~``v_tx Ts / 2`` behind that foot. Balancing the CG's
        path gives ``v_tx = (p_tx - p_lx - l sin(theta_c) - v_ix Ts / 2) / (t_f + Ts)``, with
        ``theta_c`` the latest touchdown command (the plan is re-evaluated through flight).

        The foot at the target is placed by the stance after it, though, which launches toward
        the foothold after the target (or holds the target when it is the last): ``-l
        sin(theta_n)``, with ``theta_n`` the touchdown angle the controller will command there
        (:meth:`next_touchdown_pitch`), in place of ``v_tx Ts / 2`` (0.018 m std in the random
        walk); two fixed-point passes, since theta_n depends on v_tx.
        """
        p = self.params
        target = self.queue[0] if self.queue else self.launched_toward
        if target is None:
            return self.vx_cmd, self.vz_cmd
        vz_t = self._takeoff_vz(target, foot_z)
        t_f = self._flight_time(vz_t, target.z, foot_z)
        ts = p.plan_stance_time
        dx = target.x - foot_x
        lim = self.model.vx_max
        if ts <= 0.0:
            return min(max(dx / t_f, -lim), lim), vz_t
        dx -= p.td_leg_length * math.sin(self.td_pitch_cmd) + vx * ts / 2.0
        vx_t = min(max(dx / (t_f + ts), -lim), lim)
        nxt = self.queue[1] if len(self.queue) > 1 else target
        vz_n = self._takeoff_vz(nxt, target.z)
        t_n = self._flight_time(vz_n, nxt.z, target.z)
        disc = vz_t * vz_t - 2.0 * p.gravity * (target.z - foot_z)
        vz_arrive = -math.sqrt(disc) if disc > 0.0 else -vz_t
        for _ in range(2):
            dx_n = nxt.x - target.x - vx_t * ts / 2.0  # the same balance, one stance on
            v_n = (min(max(dx_n / (t_n + ts), -lim), lim), vz_n)
            th_n = self.next_touchdown_pitch((vx_t, vz_arrive), v_n, (vx, vz_t))
            vx_t = (dx + p.td_leg_length * math.sin(th_n)) / (t_f + ts / 2.0)
            vx_t = min(max(vx_t, -lim), lim)
        return vx_t, vz_t

    def _takeoff_vz(self, target: Target, foot_z: float) -> float:
        """Takeoff vz toward ``target`` from a foot at height ``foot_z`` (m/s): the
        foothold's, within the limits and enough to clear a higher foothold."""
        p = self.params
        vz_t = min(max(target.vz, p.vz_min), p.vz_max)
        need = math.sqrt(max(0.0, 2.0 * p.gravity * (target.z - foot_z))) + 0.3
        return min(max(vz_t, need), p.vz_max)

    def _flight_time(self, vz_t: float, p_tz: float, p_lz: float) -> float:
        try:
            return flight_time(vz_t, p_tz, p_lz, self.params.gravity)
        except ValueError:
            return vz_t / self.params.gravity

    def next_touchdown_pitch(
        self, v_i: tuple[float, float], v_t: tuple[float, float], v_o_prev: tuple[float, float]
    ) -> float:
        """The touchdown pitch (rad) the controller will command at the touchdown after the
        coming stance: touchdown velocity ``v_i``, takeoff velocity planned there ``v_t``
        (m/s); ``v_o_prev`` (m/s), the coming stance's takeoff velocity, and its touchdown
        give the wheel speed then (DFPHC). No side effects."""
        p = self.params
        if p.controller == "dfphc":
            vi_now = (v_o_prev[0], self.predicted_vi[1])
            w = self.model.next_wheel_speed(*vi_now, v_i[0], v_o_prev[1], self.wheel_td)
            th = self.model.touchdown_pitch(v_i[0], min(v_i[1], -p.vz_min), *v_t, w)
        else:
            th = self._raibert_pitch(v_i[0], v_t)
        return min(max(th, -p.td_pitch_max), p.td_pitch_max)

    def raibert_stance_time(self, vz_t: float) -> float:
        """Raibert: the stance duration Ts (s) for takeoff vz ``vz_t`` (m/s), looked up in
        :attr:`BrainParams.raibert_stance_table`."""
        return interpolate(self.params.raibert_stance_table, vz_t)

    def raibert_push(self, vz_t: float) -> float:
        """Raibert: the push-off motor angle (rad above the touchdown angle) for takeoff vz
        ``vz_t`` (m/s), looked up in :attr:`BrainParams.raibert_push_table`."""
        return interpolate(self._vz_push, vz_t)

    def _raibert_pitch(self, vx: float, v_t: tuple[float, float]) -> float:
        """Raibert touchdown pitch (rad) for flight vx (m/s) and takeoff velocity ``v_t``: foot
        offset ``x_f = vx Ts/2 + K (vx - v_tx)``, Ts from the table at ``v_tz``."""
        p = self.params
        xf = vx * 0.5 * self.raibert_stance_time(v_t[1]) + p.raibert_k * (vx - v_t[0])
        return -math.asin(min(max(xf / p.td_leg_length, -1.0), 1.0))

    def touchdown_pitch(self, vx: float, vz: float, v_t: tuple[float, float]) -> float:
        """Commanded touchdown pitch (rad) for flight velocity estimate (vx, vz) (m/s) and
        planned takeoff velocity ``v_t``; vz is the current estimate (the command follows it
        through flight)."""
        p = self.params
        self.planned = v_t
        self.predicted_vi = (vx, vz)
        if p.controller == "dfphc":
            th = self.model.touchdown_pitch(vx, min(vz, -p.vz_min), v_t[0], v_t[1], self.wheel_td)
        else:
            th = self._raibert_pitch(vx, v_t)
        th = min(max(th, -p.td_pitch_max), p.td_pitch_max)
        self.td_pitch_cmd = th
        return th

    def angle_per_velocity(self) -> float | None:
        """K_vx of the stance just ended, rad per m/s: ``d f_theta / d v_tx`` of the DFPHC fit
        at its touchdown and planned takeoff velocities (the inverse of section 2.3's
        sensitivity of v_ox to theta); None for the Raibert baseline."""
        if self.params.controller != "dfphc":
            return None
        (vx, vz), (vtx, vtz) = self.predicted_vi, self.planned
        vz = min(vz, -self.params.vz_min)
        h = 0.05
        up = self.model.touchdown_pitch(vx, vz, vtx + h, vtz)
        return (up - self.model.touchdown_pitch(vx, vz, vtx - h, vtz)) / (2.0 * h)

    def push_angle(self, vx_td: float, vz_td: float) -> float:
        """Push-off motor angle above the touchdown angle (rad) for the stance starting now
        with touchdown velocity (vx_td, vz_td) (m/s), aiming at :attr:`planned`. Raibert: the
        table's push for the planned takeoff vz alone (section 2.3: "looking up l based on
        v_tz"), whatever the touchdown velocity."""
        p = self.params
        vx_t, vz_t = self.planned
        if p.controller == "dfphc":
            q = self.model.push_angle(vx_td, vz_td, vx_t, vz_t)
        else:
            q = self.raibert_push(vz_t)
        return min(max(q, -10.0), p.push_max)

    def predicted_touchdown(
        self, x: float, z: float, vx: float, vz: float, last_foot_z: float
    ) -> tuple[float, float, float]:
        """The coming touchdown from the CG estimate (m, m/s) in flight: the ballistic path
        reaching the height of the foothold it was launched toward (or of the last foot
        placement, ``last_foot_z``) with the leg at the commanded angle. Returns foot x, foot
        z (m) and the vertical velocity then (m/s)."""
        p = self.params
        target = self.launched_toward
        z_ground = target.z if target is not None else last_foot_z
        th = self.td_pitch_cmd  # the leg will be at this angle: foot = CG - l b_z
        h = z - (z_ground + p.td_leg_length * math.cos(th))
        disc = vz * vz + 2.0 * p.gravity * h
        t_land = (vz + math.sqrt(disc)) / p.gravity if disc > 0.0 else 0.0
        foot_x = x + vx * t_land - p.td_leg_length * math.sin(th)
        return foot_x, z_ground, vz - p.gravity * t_land

    def plan_flight(
        self, x: float, z: float, vx: float, vz: float, last_foot_z: float, hopping: bool
    ) -> float:
        """One flight-phase evaluation (the firmware calls it at 200 Hz; a brain on the
        ground at each telemetry frame): plans the takeoff velocity of the coming stance and
        returns the touchdown pitch command (rad). Uses the predicted touchdown vz, not the
        current one, so the command holds still through the flight instead of ramping (which
        the tail's PD would lag); the thesis re-evaluated with the current vz (3.2)."""
        foot_x, foot_z, vz_td = self.predicted_touchdown(x, z, vx, vz, last_foot_z)
        if self._stance_in is not None:  # the wheel keeps what the last stance left
            # its inputs hold still through a flight (vx is ballistic): evaluated once a hop
            key = (self._stance_in, vx)
            if key != self._wheel_key:
                vix0, viz0, vtz0, w0 = self._stance_in
                self._wheel_key = key
                self._wheel_next = self.model.next_wheel_speed(vix0, viz0, vx, vtz0, w0)
            self.wheel_td = self._wheel_next
        else:
            self.wheel_td = 0.0
        v_t = self.takeoff_velocity(foot_x, foot_z, x, vx, vz)
        if not hopping:
            v_t = (0.0, v_t[1])
        return self.touchdown_pitch(vx, vz_td, v_t)

    def touchdown_push(self) -> float:
        """Push-off motor angle (rad above the touchdown angle) for the touchdown now, from
        the velocity the flight plan predicted for the impact (the estimate at detection is
        already 1-2 ms into the stance)."""
        self._stance_in = (*self.predicted_vi, self.planned[1], self.wheel_td)
        return self.push_angle(*self.predicted_vi)

    # --- events ---------------------------------------------------------------------------------
    def on_touchdown(self) -> Target | None:
        """Touchdown: returns the foothold the ending flight was aimed at; the queue's head
        becomes the target of the flight after this stance."""
        arrived = self.launched_toward
        self._stance_in = None  # set again by touchdown_push() if this stance hops
        if self.queue:
            self.launched_toward = self.queue.popleft()
        self.last_target = arrived
        return arrived

    def on_liftoff(
        self, v_lo: tuple[float, float], theta_td: float, *, first: bool = False
    ) -> float:
        """Liftoff with estimated velocity ``v_lo`` (m/s) and estimated touchdown pitch
        (rad): returns the SHOVE pitch correction (rad) to add to the estimate (0 when
        disabled, or on the first liftoff)."""
        p = self.params
        if first:
            self.last_correction = 0.0
            return 0.0
        corr = 0.0
        if p.shove_enabled:
            corr = pitch_correction(
                p.shove,
                v_lo[0],
                self.planned[0],
                theta_td,
                self.td_pitch_cmd,
                k_vx=self.angle_per_velocity() if p.shove.deadbeat_fraction > 0.0 else None,
            )
        self.last_correction = corr
        return corr
