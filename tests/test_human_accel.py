"""Bounds of every follower's acceleration (issue 24, item 3): the authors' simulator clips every vehicle's
acceleration to [-4, 1.5] m/s^2 after its failsafe; ours can, as a named setting, and a collision it causes is
counted, not hidden."""

import numpy as np
import pytest

from trafficsmooth.evaluation.metrics import Recorder, score
from trafficsmooth.sim.idm import idm_accel, idm_params
from trafficsmooth.sim.safety import HUMAN_ACCEL_BOUNDS, human_accel_bounds, safe_speed
from trafficsmooth.sim.simulator import LeaderSchedule, Platoon, Simulator

DT = 0.1


def stopping_leader(v0: float, decel: float, n: int) -> LeaderSchedule:
    """A leader at ``v0`` m/s that brakes at ``decel`` m/s^2 from the first step to a stop."""
    v = np.maximum(v0 - decel * DT * np.arange(n + 1), 0.0)
    x = np.concatenate([[0.0], np.cumsum((v[:-1] + v[1:]) * 0.5 * DT)])
    return LeaderSchedule(x[None, :], v[None, :], np.diff(v, append=v[-1])[None, :] / DT)


def test_the_named_bounds_and_pairs_are_read_and_bad_ones_named():
    assert human_accel_bounds("none") is None and human_accel_bounds(None) is None
    assert human_accel_bounds("authors") == (-4.0, 1.5) == HUMAN_ACCEL_BOUNDS["authors"]
    assert human_accel_bounds("-3,2") == (-3.0, 2.0) and human_accel_bounds((-5, 1)) == (-5.0, 1.0)
    with pytest.raises(ValueError, match="expected one of"):
        human_accel_bounds("tight")
    with pytest.raises(ValueError, match="lower < 0 < upper"):
        human_accel_bounds("1,2")


def test_a_hard_braking_follower_is_held_at_the_lower_bound():
    """A follower at 20 m/s, 15 m behind a leader at 10 m/s: IDM wants far below -4 m/s^2 (computed here), the
    safe-speed bound too; with the authors' bounds its first step is exactly 20 - 4 * 0.1 = 19.6 m/s."""
    p = idm_params("authors")
    leader = LeaderSchedule(np.array([[20.0, 21.0]]), np.array([[10.0, 10.0]]), np.zeros((1, 2)))
    free = Simulator(Platoon.build(1), leader, idm=p)
    free.state.x[0, 1], free.state.v[0, 1] = 20.0 - 20.0, 20.0  # gap 15 m (vehicle length 5 m)
    want = float(idm_accel(np.array(20.0), np.array(10.0), np.array(15.0), p))
    cap = float(safe_speed(np.array(15.0), np.array(20.0), np.array(10.0), DT))
    assert want < -4.0 and cap < 19.6
    bounded = Simulator(Platoon.build(1), leader, idm=p, human_accel="authors")
    bounded.state.x[0, 1], bounded.state.v[0, 1] = 0.0, 20.0
    free.step()
    bounded.step()
    assert free.state.v[0, 1] == pytest.approx(max(min(20.0 + want * DT, cap), 0.0))
    assert bounded.state.v[0, 1] == pytest.approx(19.6, abs=1e-12)
    assert bounded.state.a[0, 1] == pytest.approx(-4.0, abs=1e-9)


def test_a_collision_the_bound_causes_is_counted():
    leader = stopping_leader(25.0, 8.0, 120)  # an emergency stop at 8 m/s^2
    runs = {}
    for setting in ("none", "authors"):
        sim = Simulator(Platoon.build(3), leader, idm="authors", human_accel=setting)
        rec = Recorder(sim, leader.n_steps)
        for _ in range(leader.n_steps):
            sim.step()
            rec.record(sim)
        runs[setting] = score(rec, av_controlled=False)
    assert runs["none"]["collisions"] == 0 and runs["none"]["min_gap_m"] > 0
    assert runs["authors"]["collisions"] > 0 and runs["authors"]["min_gap_m"] <= 0


def test_the_default_changes_nothing():
    from trafficsmooth.data.drives import eval_drive, load_drive

    leader = LeaderSchedule.from_drive(load_drive(eval_drive(6)), 0, 300)
    a = Simulator(Platoon.build(30), leader)
    b = Simulator(Platoon.build(30), leader, human_accel="none")
    for _ in range(300):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.state.x, b.state.x)
