"""The adaptive cruise control (:mod:`trafficsmooth.controllers.acc`): each mode against hand-computed values,
its hysteresis, the set-speed cap, the car's limits, the string-stability boundary, a run behind a constant
leader and the errors of bad settings."""

import json
import math

import numpy as np
import pytest

from tests.test_classic import constant_drive
from trafficsmooth.common import cli
from trafficsmooth.controllers.acc import (
    ACC_PARAMS,
    MAX_SET_SPEED,
    ACCController,
    ACCParams,
    acc_accel,
    acc_laws,
    acc_stability_boundary,
    gap_control_accel,
    linear_law_stability,
)
from trafficsmooth.evaluation import command
from trafficsmooth.evaluation.evaluate import simulate
from trafficsmooth.sim.simulator import Platoon


def one(v, v_lead, gap, set_speed=35.0, time_gap=1.1, gap_mode=False):
    a, mode = acc_accel(np.array([v]), np.array([v_lead]), np.array([gap]), set_speed, time_gap,
                        np.array([gap_mode]))
    return float(a[0]), bool(mode[0])


def test_speed_control_far_from_the_leader():
    assert one(34.0, 30.0, 200.0) == (pytest.approx(0.4 * 1.0), False)  # k1 (v_set - v)
    assert one(30.0, 30.0, 200.0) == (1.5, False)  # 0.4 x 5 = 2.0, clipped to the car's +1.5
    assert one(30.0, 30.0, 200.0, set_speed=25.0) == (pytest.approx(-2.0), False)


def test_gap_regulation_inside_its_band():
    # v = 20, t_h = 1.1: desired gap 22 m; e = 0.1 m, dv = 0.05 m/s -> 0.07 x 0.05 + 0.23 x 0.1
    a, mode = one(20.0, 20.05, 22.1)
    assert mode and a == pytest.approx(0.07 * 0.05 + 0.23 * 0.1)


def test_collision_avoidance_below_the_desired_gap():
    # e = 20 - 22 = -2 m, dv = -1 m/s -> 0.23 x (-1) + 0.8 x (-2) = -1.83
    assert one(20.0, 19.0, 20.0) == (pytest.approx(-1.83), True)
    assert one(20.0, 15.0, 15.0)[0] == -3.0  # 0.23 x (-5) + 0.8 x (-7) = -6.75, clipped to -3


def test_gap_closing_above_the_desired_gap():
    # e = 40 - 22 = 18 m, dv = 0 -> 0.04 x 18 = 0.72 (the speed law's 6.0 is larger, so the min keeps 0.72)
    assert one(20.0, 20.0, 40.0) == (pytest.approx(0.72), True)


def test_the_set_speed_caps_gap_control():
    # leader faster: the gap-closing law asks 0.8 x 3 + 0.04 x 27 = 3.48; the set speed 30.5 allows 0.2
    assert gap_control_accel(30.0, 33.0, 60.0, 1.1) == pytest.approx(3.48)
    assert one(30.0, 33.0, 60.0, set_speed=30.5) == (pytest.approx(0.2), True)


@pytest.mark.parametrize(("gap", "previous", "expected"), [(130.0, True, False), (90.0, False, True),
                                                          (110.0, False, False), (110.0, True, True)])
def test_the_mode_switches_with_hysteresis_between_100_and_120_m(gap, previous, expected):
    a, mode = one(25.0, 25.0, gap, set_speed=30.0, gap_mode=previous)
    assert mode is expected
    speed_law = 0.4 * 5.0
    gap_law = 0.04 * (gap - 1.1 * 25.0)
    assert a == pytest.approx(min(speed_law, 1.5) if not expected else min(gap_law, speed_law, 1.5))


def test_string_stability_boundaries_by_hand():
    laws = acc_laws()
    expected = {"gap regulation": (math.sqrt(0.07 ** 2 + 0.46) - 0.07) / 0.23,  # 2.660 s
                "gap closing": (math.sqrt(0.64 + 0.08) - 0.8) / 0.04,  # 1.213 s
                "collision avoidance": (math.sqrt(0.23 ** 2 + 1.6) - 0.23) / 0.8}  # 1.320 s
    for name, (k_dv, k_e) in laws.items():
        t = acc_stability_boundary(k_dv, k_e)
        assert t == pytest.approx(expected[name], rel=1e-12)
        assert linear_law_stability(t, k_dv, k_e) == pytest.approx(0.0, abs=1e-12)
        assert linear_law_stability(t + 0.1, k_dv, k_e) > 0 > linear_law_stability(t - 0.1, k_dv, k_e)
    assert expected["gap regulation"] == pytest.approx(2.660, abs=1e-3)


def test_the_criterion_is_wilson_and_wards_on_the_regulation_law():
    """f_v^2 - 2 f_v f_dv - 2 f_s from finite differences of the regulation law at an equilibrium."""
    t, v, h = 1.6, 20.0, 1e-5
    s = t * v

    def f(gap, speed, dv):
        return float(gap_control_accel(speed, speed + dv, gap, t))

    f_s = (f(s + h, v, 0.0) - f(s - h, v, 0.0)) / (2 * h)
    f_v = (f(s, v + h, 0.0) - f(s, v - h, 0.0)) / (2 * h)
    f_dv = (f(s, v, h) - f(s, v, -h)) / (2 * h)
    assert f_s == pytest.approx(0.23) and f_dv == pytest.approx(0.07) and f_v == pytest.approx(-0.23 * t)
    assert f_v ** 2 - 2 * f_v * f_dv - 2 * f_s == pytest.approx(linear_law_stability(t, 0.07, 0.23), rel=1e-6)


def test_the_acc_settles_at_its_time_gap_behind_a_constant_leader():
    run = simulate(constant_drive(20.0, 600.0), Platoon.build(2, av_every=2), ACCController(20.5, time_gap=2.2))
    rec = run.recorder
    n = rec.n
    assert run.metrics["collisions"] == 0
    assert rec.v[n - 1, 1] == pytest.approx(20.0, abs=0.05)
    assert rec.x[n - 1, 0] - rec.x[n - 1, 1] - 5.0 == pytest.approx(2.2 * 20.0, abs=0.5)  # 5 m car length
    assert run.metrics["av_failsafe_share"] == 0.0


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(speed_gain=-0.4), "speed_gain must be a positive"),
    (dict(closing_gap_gain=float("nan")), "closing_gap_gain"),
    (dict(gap_mode_below=130.0), "gap_mode_below"),
])
def test_bad_acc_parameters_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ACCParams(**kwargs)


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match=r"set_speed must lie in \[0, 35.76\]"):
        ACCController(MAX_SET_SPEED + 1.0)
    with pytest.raises(ValueError, match="gap settings"):
        ACCController(time_gap=1.5)
    with pytest.raises(ValueError, match="'limit', 'planner'"):
        ACCController("fast")
    assert ACC_PARAMS == ACCParams()


def test_the_evaluate_cli_runs_the_acc_and_refuses_its_flags_elsewhere(capsys):
    assert cli.run(command.main, ["--eval-index", "6", "--controller", "acc", "--set-speed", "30", "--time-gap",
                                   "2.2", "--vehicles", "30", "--steps", "600", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["controller"] == "acc" and row["collisions"] == 0 and math.isfinite(row["mpg_gain_pct"])
    for argv, message in ((["--controller", "acc", "--set-speed", "50"], "argument --set-speed: expected"),
                          (["--controller", "fs", "--time-gap", "1.1"], "setting of --controller acc")):
        with pytest.raises(SystemExit) as stop:  # argparse's usage error
            cli.run(command.main, ["--eval-index", "6", *argv])
        assert stop.value.code == 2 and message in capsys.readouterr().err
