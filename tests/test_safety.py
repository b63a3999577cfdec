import re

import numpy as np
import pytest

from trafficsmooth.sim.safety import (
    GAP_CLOSING_PARAMS,
    PAPER_GAP_CLOSING,
    GapClosing,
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


@pytest.mark.parametrize("g, tau", [(0.0, 6.0), (120.0, 0.0), (-1.0, 6.0), (120.0, -2.0), (float("nan"), 6.0)])
def test_gap_closing_needs_a_positive_g_and_tau(g, tau):
    with pytest.raises(ValueError, match=re.escape(f"h_max = max(g, τ v) needs g > 0 m and τ > 0 s, got g={g}, "
                                                   f"τ={tau}")):
        GapClosing(min_gap=g, time_gap=tau)
    with pytest.raises(ValueError, match="needs g > 0 m"):
        GapClosing.from_params({"gap_closing_min": g, "gap_closing_time": tau})


def test_gap_closing_settings_by_their_written_names_round_trip():
    g = GapClosing(accel=1.0, min_gap=60.0, time_gap=3.0)
    params = g.to_params()
    assert params == {"gap_closing_accel": 1.0, "gap_closing_min": 60.0, "gap_closing_time": 3.0,
                      "failsafe_decel": -3.0}
    assert tuple(params) == GAP_CLOSING_PARAMS
    assert GapClosing.from_params(params) == g
    # other keys of a sidecar's parameters are ignored; integers (a grid file's 60) become floats
    back = GapClosing.from_params({"seed": 3, "gap_closing_accel": 1, "gap_closing_min": 60, "gap_closing_time": 3})
    assert back == g and all(type(x) is float for x in (back.accel, back.min_gap, back.time_gap))
    # a record without them (a model trained before they were settings): the paper's
    assert GapClosing.from_params({}) == GapClosing() == PAPER_GAP_CLOSING
    assert GapClosing.from_params({"gap_closing_min": 240.0}) == GapClosing(1.5, 240.0, 6.0)
    assert PAPER_GAP_CLOSING.to_params() == {"gap_closing_accel": 1.5, "gap_closing_min": 120.0,
                                             "gap_closing_time": 6.0, "failsafe_decel": -3.0}
    authors = GapClosing.from_params({"gap_closing_accel": 1, "failsafe_decel": -4})
    assert authors == GapClosing(1.0, 120.0, 6.0, -4.0) and type(authors.failsafe_decel) is float


@pytest.mark.parametrize("decel", [0.0, 1.0, float("nan"), float("-inf")])
def test_the_failsafe_must_brake(decel):
    with pytest.raises(ValueError, match="failsafe_decel must be a finite number < 0 m/s"):
        GapClosing(failsafe_decel=decel)


def test_the_failsafe_brakes_at_its_setting():
    # 10 m/s towards a stopped leader 20 m ahead: h_min = 6 (10 x 34/30 + 1) = 74 m, so the failsafe fires
    assert av_wrapped_accel(1.0, 10.0, 0.0, 20.0) == -3.0
    assert av_wrapped_accel(1.0, 10.0, 0.0, 20.0, GapClosing(failsafe_decel=-4.0)) == -4.0
    # outside h_min the command passes whatever the setting
    assert av_wrapped_accel(-1.0, 10.0, 10.0, 100.0, GapClosing(failsafe_decel=-4.0)) == -1.0


def test_the_wrapper_takes_every_setting_from_its_gap_closing():
    # at 10 m/s and 100 m (below the paper's h_max of 120 m): the command passes; with g = 90 m the forced accel
    assert av_wrapped_accel(-1.0, 10.0, 10.0, 100.0) == -1.0
    assert av_wrapped_accel(-1.0, 10.0, 10.0, 100.0, GapClosing(accel=0.7, min_gap=90.0)) == 0.7
    # τ: at 30 m/s h_max = max(90, 2 x 30) = 90 m
    assert gap_closing_threshold(30.0, GapClosing(min_gap=90.0, time_gap=2.0)) == 90.0
    assert gap_closing_threshold(30.0, GapClosing(min_gap=90.0, time_gap=4.0)) == 120.0
