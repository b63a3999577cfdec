import numpy as np
import pytest

from trafficsmooth.sim.safety import (
    av_wrapped_accel,
    failsafe_threshold,
    gap_closing_threshold,
    safe_speed,
)


def test_both_at_30_failsafe_holds_30_m():
    # the paper: "if both AV and leader drive at 30 m/s, the failsafe will ensure a minimum gap of 30 m"
    assert failsafe_threshold(30.0, 30.0) == pytest.approx(30.0)
    assert av_wrapped_accel(1.0, 30.0, 30.0, 30.0) == -3.0
    assert av_wrapped_accel(1.0, 30.0, 30.0, 30.01) == 1.0


def test_gap_closing_threshold():
    assert gap_closing_threshold(10.0) == 120.0
    assert gap_closing_threshold(30.0) == pytest.approx(180.0)
    # far behind: forced to +1.5 whatever the command
    assert av_wrapped_accel(-2.0, 10.0, 10.0, 120.0) == 1.5
    assert av_wrapped_accel(-2.0, 10.0, 10.0, 119.9) == -2.0


def test_command_is_clipped_to_action_range():
    assert av_wrapped_accel(5.0, 20.0, 20.0, 50.0) == 1.5
    assert av_wrapped_accel(-9.0, 20.0, 20.0, 50.0) == -3.0


def test_ttc_rule_at_hand_computed_point():
    # v = 15, v_lead = 10: v_diff = 15 * 34/30 + 1 - 10 = 8, h_min = 48
    assert failsafe_threshold(15.0, 10.0) == pytest.approx(48.0)
    assert av_wrapped_accel(0.5, 15.0, 10.0, 47.9) == -3.0
    assert av_wrapped_accel(0.5, 15.0, 10.0, 48.1) == 0.5
    # leader much faster: v_diff < 0, TTC infinite, never the failsafe
    assert av_wrapped_accel(0.5, 5.0, 20.0, 3.0) == 0.5


def test_failsafe_wins_over_gap_closing():
    # h >= h_max but also h <= h_min (v_diff = 35 m/s on a stopped leader, h_min = 210 m): brake
    assert av_wrapped_accel(0.0, 30.0, 0.0, 181.0) == -3.0


def test_safe_speed_bounds():
    dt = 0.1
    # stopped leader 2.5 m ahead + 0.5: stopping bound gives 0 room -> sqrt(bdt^2) - bdt = 0
    assert safe_speed(2.5, 0.0, 0.0, dt) == pytest.approx(0.0, abs=1e-12)
    # hand value: gap 22.5, leader stopped: sqrt(0.09 + 2*3*20) - 0.3
    assert safe_speed(22.5, 5.0, 0.0, dt) == pytest.approx(np.sqrt(0.09 + 120.0) - 0.3)
    # one step may not cross gap - 0.5 m: gap 1.0 at 8 m/s -> 2 * 0.5 / 0.1 - 8 = 2
    assert safe_speed(1.0, 8.0, 30.0, dt) == pytest.approx(2.0)
