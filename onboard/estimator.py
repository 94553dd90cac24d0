"""Which onboard estimator runs (``--estimator`` of every experiment): the thesis' SHOVE as
published (section 3.2), or ours, its improvement for this robot's realistic sensors. Both are
parameter sets of the same code (:mod:`.attitude`, :mod:`.observer`, :mod:`.shove`); the
differences, each against the thesis' equations, are in :meth:`EstimatorParams.ours`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .shove import ShoveParams

__all__ = ["ESTIMATORS", "EstimatorParams", "estimator_params"]


@dataclass(frozen=True)
class EstimatorParams:
    """The estimator's gains (SI); the firmware and brain parameters they go into."""

    shove: ShoveParams = field(default_factory=ShoveParams)
    """SHOVE's attitude corrector (``BrainParams.shove``)."""
    gyro_bias_gain: float = 0.0
    """Integral gain of the gyro bias estimate (``FirmwareParams.gyro_bias_gain``), 1."""
    shock_median: int = 0
    """``FirmwareParams.shock_median``: samples of the running median that takes the landing
    shocks' ringing out of the pitch (0: none)."""
    shock_window: float = 0.03
    """``FirmwareParams.shock_window``, s."""
    align_stance: int = 0
    """The hop whose stance aligns the initial attitude with the leg's axis
    (``FirmwareParams.align_stance``; 0: never)."""
    liftoff_after_correction: bool = False
    """Evaluate the liftoff velocity again with the corrected attitude
    (``FirmwareParams.liftoff_after_correction``)."""

    def firmware_fields(self) -> dict:
        """The ``FirmwareParams`` fields this estimator sets (its ``shove`` goes into
        ``BrainParams``): one place for every process that builds the onboard stack."""
        return {
            "gyro_bias_gain": self.gyro_bias_gain,
            "liftoff_after_correction": self.liftoff_after_correction,
            "align_stance": self.align_stance,
            "shock_median": self.shock_median,
            "shock_window": self.shock_window,
        }

    @classmethod
    def thesis(cls) -> EstimatorParams:
        """As published: theta_s = K_x v_ex - K_e (theta_TD - theta_c) with K_x = 1.5 deg per
        m/s, K_e = 0.5, clamped as on Salto-1P; no bias estimate."""
        return cls()

    @classmethod
    def ours(cls) -> EstimatorParams:
        """Ours: SHOVE's corrector with scheduled gains and an integral term, and three more.

        * The corrector's gains scheduled per stance on the velocity controller's own
          sensitivity, K_x = g K_vx and K_e = g with g = 0.8 (``ShoveParams.deadbeat_fraction``,
          :func:`.shove.scheduled_gains`): the thesis calls K_x = K_vx "approximately
          deadbeat" (section 3.2) and ran K_x = 1.5 deg per m/s; this robot's K_vx falls from
          7.4 to 4.1 deg per m/s as the hop's vz rises from 2.5 to 3.5 m/s (Fig. 2.7A). K_x
          and K_e from the thesis' K_vx (fixed 3 deg per m/s, 2 degree clamp) was ours until
          the shock median (before it the landing shocks' noise made the scheduled gains
          worse) and stays the gains where the controller gives no K_vx (Raibert). The
          clamp of one hop's correction is 2 degrees, so a 5 degree error is not
          rate-limited.
        * On the 3D robot, the roll corrector's K_y = 2 degrees per m/s (the thesis: 1.0; as
          run 1.22), under the same 2 degree clamp: a 5 degree roll error is recovered in 5-8
          hops instead of 10-16, and the roll estimate's error std hopping in place is 0.27
          against 0.30 degrees (seeds 0-7, realistic sensors; 3 degrees per m/s: 0.38, a
          lateral oscillation). The lateral placement is Raibert's (no K_vy to schedule on).
        * An integral term on the corrections learns the gyro bias
          (:func:`.attitude.gyro_bias_from_correction`), which the proportional corrector
          alone leaves as a standing pitch error (the bias walk, the g-sensitivity of every
          stance, the mean of the landing shocks' ringing).
        * The liftoff velocity ``v_LO = R [0, 0, l_dot] + R (omega x [0, 0, l])`` is
          evaluated again with the corrected attitude's R, so that the flight and the dead
          reckoning do not carry the error SHOVE has just found.
        * In a stance's first 30 ms (the ringing decays in 8 ms) the pitch takes out how far
          the gyro stands from its running median over 7 samples
          (``FirmwareParams.shock_median``): the landing shock's ringing, at a chassis mode far
          faster than the body turns, leaves a net angle in the integrated rate that SHOVE
          sees only at the next touchdown (0.41 degrees std a touchdown on realistic sensors;
          0.19 after the median).
        * The initial attitude is aligned with the leg in the second hop's stance, from the
          direction of the accelerometer's specific force there
          (``FirmwareParams.align_stance``), where the thesis stands up on the toe and
          balances (section 3.2, "Initial Attitude Estimate"): the accelerometer's tilt at
          rest carries the IMU's mounting error (1 degree std on realistic sensors), which
          SHOVE would take several hops to remove while dead reckoning integrated it, and
          which the bias integral would read as a drift.
        """
        return cls(
            shove=ShoveParams(
                k_x=math.radians(3.0),
                k_y=math.radians(2.0),
                correction_max=math.radians(2.0),
                deadbeat_fraction=0.8,
            ),
            gyro_bias_gain=0.1,
            liftoff_after_correction=True,
            align_stance=2,
            shock_median=7,
            shock_window=0.03,
        )


ESTIMATORS = {"ours": EstimatorParams.ours, "thesis": EstimatorParams.thesis}
"""Estimator name -> EstimatorParams factory."""


def estimator_params(name: str) -> EstimatorParams:
    """The EstimatorParams of NAME ("ours" or "thesis"); ValueError on any other name."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}: one of {', '.join(ESTIMATORS)}")
    return ESTIMATORS[name]()
