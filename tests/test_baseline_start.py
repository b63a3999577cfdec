"""The all-IDM baseline starts where the controlled platoon starts, under every spawn rule (issue 24, item 1):
under the authors' rule an AV slot starts at 3 s headway, so a baseline built without AV slots would start
shorter; the baseline keeps its humans but takes the controlled platoon's start gaps."""

import numpy as np
import pytest

from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.evaluation import evaluate
from trafficsmooth.sim.simulator import AV, HUMAN, SPAWN_RULES, LeaderSchedule, Platoon, Simulator


@pytest.mark.parametrize("spawn", SPAWN_RULES)
def test_the_baseline_platoon_starts_at_the_controlled_platoons_positions(spawn):
    drive = load_drive(eval_drive(3))
    leader = LeaderSchedule.from_drive(drive, 0, 10)
    controlled = Platoon.build(60, av_every=10)
    baseline = Platoon.build(60).start_from(controlled)
    assert set(baseline.kinds[1:]) == {HUMAN} and controlled.n_avs == 6
    a = Simulator(controlled, leader, idm="authors", spawn=spawn).state.x
    b = Simulator(baseline, leader, idm="authors", spawn=spawn).state.x
    np.testing.assert_array_equal(a, b)


def test_under_the_authors_rule_an_av_slot_starts_at_three_seconds_headway():
    drive = load_drive(eval_drive(3))
    leader = LeaderSchedule.from_drive(drive, 0, 10)
    controlled = Platoon.build(30, av_every=10)
    x = Simulator(Platoon.build(30).start_from(controlled), leader, spawn="authors").state.x[0]
    gaps = x[:-1] - x[1:] - 5.0
    v0 = float(drive.v[0])
    kinds = np.array(controlled.kinds[1:])
    np.testing.assert_allclose(gaps[kinds == AV], max(3.0 * v0, 5.0))
    np.testing.assert_allclose(gaps[kinds == HUMAN], max(1.1 * v0, 5.0))


def test_baseline_metrics_run_from_the_controlled_start_and_share_the_cache_under_equilibrium():
    drive = load_drive(eval_drive(3))
    evaluate._BASELINES.clear()
    eq10 = evaluate.baseline_metrics(drive, 20, 10, n_steps=50)
    eq25 = evaluate.baseline_metrics(drive, 20, 25, n_steps=50)
    assert eq10 is eq25  # one baseline: under equilibrium every slot starts at the same gap
    au10 = evaluate.baseline_metrics(drive, 20, 10, n_steps=50, spawn="authors")
    au_none = evaluate.baseline_metrics(drive, 20, None, n_steps=50, spawn="authors")
    assert au10.metrics["system_mpg"] != au_none.metrics["system_mpg"]


def test_a_platoon_cannot_start_as_one_of_another_size():
    with pytest.raises(ValueError, match="cannot start as one of"):
        Platoon.build(10).start_from(Platoon.build(11, av_every=5))
