"""The station's plot buffers: what the lean plot shows (no browser needed)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest


def test_lean_plot_momentum_is_eq_4_2():
    import math

    from groundstation._plots import MOMENTUM, TelemetryPlots
    from onboard.leaning import (
        LeaningParams,
        toppling_time_constant,
        wheel_velocity_gain,
    )
    from robot_link import RobotState

    link = SimpleNamespace(listeners={"state": [], "truth": [], "hop": []})
    plots = TelemetryPlots(link)
    plots._on_state(RobotState(t=1.0, leg_length=0.1, pitch_rate=0.5, tail_angle=0.0))
    plots._on_state(RobotState(t=1.01, leg_length=0.1, pitch_rate=0.5, tail_angle=0.2))
    p = LeaningParams()
    t_t, g_w = toppling_time_constant(p, 0.1), wheel_velocity_gain(p, 0.1)
    expect = t_t * t_t * (0.5 - g_w * 0.2 / 0.01) * 1000.0  # mrad s
    got = plots.states.last(1)[MOMENTUM, 0]
    assert got == pytest.approx(expect, rel=1e-4)
    assert math.isnan(plots.states.last(2)[MOMENTUM, 0])  # no rate from a single sample


def test_the_per_hop_plots_show_no_error_for_a_hop_without_target():
    import math

    from groundstation._plots import TelemetryPlots
    from robot_link import HopEvent

    link = SimpleNamespace(listeners={"state": [], "truth": [], "hop": []})
    plots = TelemetryPlots(link)
    plots._on_hop(HopEvent(hop=1, has_target=True, error_x=-0.012, shove_correction=0.01))
    plots._on_hop(HopEvent(hop=2, has_target=False, error_x=0.0))
    data = plots.series(30.0)
    hop, error_cm = data["foot_error"]
    assert list(hop) == [1.0, 2.0]
    assert error_cm[0] == pytest.approx(-1.2, abs=1e-5)
    assert math.isnan(error_cm[1])  # a gap, not a 0 cm error
    assert data["shove"][1][0] == pytest.approx(math.degrees(0.01), rel=1e-5)
