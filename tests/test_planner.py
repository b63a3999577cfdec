"""The speed planner (trafficsmooth.controllers.planner): profile, window mean, cut-off, timing, vectorisation."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from trafficsmooth.controllers.planner import (
    OBSERVATION_OFFSETS,
    PlannerParams,
    SpeedPlanner,
    planner_for_drive,
    target_table,
)
from trafficsmooth.data.drives import DataNotFoundError, list_drives, load_splits
from trafficsmooth.data.inrix import SegmentSpeeds, has_inrix, load_inrix


def seg(starts, speeds, times=(0.0,), road_end=None) -> SegmentSpeeds:
    speeds = np.atleast_2d(np.asarray(speeds, dtype=float))
    return SegmentSpeeds(np.asarray(starts, float), np.asarray(times, float), speeds, road_end=road_end)


# Two segments [0, 1000) and [1000, 2000) at 10 and 30 m/s: nodes at the centres 500 and 1500 m, so the
# profile is 10 on [0, 500], 10 -> 30 linearly on [500, 1500], 30 on [1500, 2000].
TWO = seg([0.0, 1000.0], [10.0, 30.0], road_end=2000.0)
GRID5 = PlannerParams(n_points=5)  # grid 0, 500, 1000, 1500, 2000 m


def test_two_segment_profile_window_mean_by_hand():
    p = SpeedPlanner.from_segments(TWO, GRID5)
    np.testing.assert_allclose(p.grid[0], [0, 500, 1000, 1500, 2000])
    # x = 0: window cut at the road end 2000 m: (10*500 + 20*1000 + 30*500) / 2000 = 20.
    # x = 500: (20*1000 + 30*500) / 1500 = 23.33; x = 1000: (25*500 + 30*500) / 1000 = 27.5;
    # x = 1500 and 2000 (empty window): 30.
    np.testing.assert_allclose(p.tables[0, 0], [20, 70 / 3, 27.5, 30, 30])
    # Between grid points the target is interpolated linearly.
    out = p.targets(5.0, np.array([0.0, 250.0, 1000.0]), offsets=(0.0,))
    np.testing.assert_allclose(out[:, 0], [20, (20 + 70 / 3) / 2, 27.5])
    # Offsets read the same table further downstream; beyond the grid the end value holds.
    np.testing.assert_allclose(p.targets(5.0, 0.0, offsets=(0, 500, 1000, 5000)), [20, 70 / 3, 27.5, 30])
    np.testing.assert_allclose(p.targets(5.0, -300.0, offsets=(0.0,)), [20])


def test_window_length_is_respected():
    params = PlannerParams(window=1000.0, n_points=5)
    _, table = target_table(TWO, params)
    # x = 0: (10*500 + 15*500) / 1000 = 12.5; x = 500: mean of 10 -> 30 over [500, 1500] = 20.
    np.testing.assert_allclose(table[0, :2], [12.5, 20.0])


def test_congestion_cutoff():
    four = seg([0.0, 1000.0, 2000.0, 3000.0], [10.0, 10.0, 30.0, 30.0], road_end=4000.0)
    # Nodes 500, 1500, 2500, 3500 m. At x = 0 the running mean of nodes 0-1 is 10 and node 2 (30 m/s)
    # exceeds it by 20 > 15: the window ends at node 2 (2500 m): (10*1500 + 20*1000) / 2500 = 14.
    _, table = target_table(four, PlannerParams(n_points=5))
    assert table[0, 0] == pytest.approx(14.0)
    # With a cutoff of 25 m/s nothing is cut: (10*1500 + 20*1000 + 30*1500) / 4000 = 20.
    _, table = target_table(four, PlannerParams(n_points=5, cutoff=25.0))
    assert table[0, 0] == pytest.approx(20.0)
    # Only a node >= 2 places after the first node ahead is tested (the running mean has >= 2 values):
    # [10, 30, 30, 30]: node 1 would exceed 10 by 20 but is not tested; node 2: 30 - mean(10, 30) = 10.
    jump = seg([0.0, 1000.0, 2000.0, 3000.0], [10.0, 30.0, 30.0, 30.0], road_end=4000.0)
    _, table = target_table(jump, PlannerParams(n_points=5))
    assert table[0, 0] == pytest.approx((10 * 500 + 20 * 1000 + 30 * 2500) / 4000)
    # A boundary beyond the window does not cut: window 2000 m ends before node 2 is reached.
    _, table = target_table(four, PlannerParams(n_points=5, window=2000.0))
    assert table[0, 0] == pytest.approx((10 * 1500 + 15 * 500) / 2000)


def test_matches_brute_force_on_real_inrix():
    try:
        names = load_splits()["eval"]
        s = load_inrix(names[5]) if has_inrix(names[5]) else None
    except DataNotFoundError:
        s = None
    if s is None:
        pytest.skip("I-24 INRIX data not available")
    params = PlannerParams()
    grid, table = target_table(s, params)
    c = s.segment_centres
    nodes = np.concatenate([[s.segment_starts[0]], c, [s.segment_ends[-1]]])
    fine = np.arange(nodes[0], nodes[-1] + 0.5, 1.0)
    for k in range(0, s.n_updates, 5):
        z = s.speeds[k]
        prof = np.interp(fine, c, z)  # constant beyond the first / last centre
        for m in range(0, grid.size, 7):
            x0 = grid[m]
            i0 = int(np.searchsorted(c, x0, side="left"))
            end = min(x0 + params.window, nodes[-1])
            for j in range(i0 + 2, c.size):  # Fu et al.'s loop
                if c[j] >= x0 + params.window:
                    break
                if z[j] - np.mean(z[i0:j]) > params.cutoff:
                    end = min(end, c[j])
                    break
            sel = (fine >= x0) & (fine <= end)
            expected = np.trapezoid(prof[sel], fine[sel]) / (fine[sel][-1] - fine[sel][0]) if sel.sum() > 1 \
                else np.interp(x0, c, z)
            assert table[k, m] == pytest.approx(expected, abs=0.05), (k, m)


def close(a, value) -> bool:
    return bool(np.allclose(a, value, rtol=0, atol=1e-9))


def test_update_timing_and_default():
    s = seg([0.0, 1000.0], [[10.0, 10.0], [30.0, 30.0]], times=(-60.0, 8.3), road_end=2000.0)
    p = SpeedPlanner.from_segments(s)
    assert close(p.targets(-60.001, 500.0), 33.0)          # before the first update: default
    assert close(p.targets(-60.0, 500.0), 10.0)            # the first update from its time on
    assert close(p.targets(8.3 - 1e-3, 500.0), 10.0)        # a change at u = 8.3 s is not seen before
    assert close(p.targets(8.3, 500.0), 30.0)               # ... and is seen exactly at t = u
    assert close(p.targets(83 * 0.1, 500.0), 30.0)          # also on a clock of 0.1 s steps
    assert close(p.targets(sum([0.1] * 83), 500.0), 30.0)   # (accumulated: 8.299999999999985)
    assert np.all(SpeedPlanner.empty().targets(100.0, [0.0, 5.0]) == 33.0)
    custom = SpeedPlanner.from_segments(s, PlannerParams(default_speed=25.0))
    assert np.all(custom.targets(-100.0, 0.0) == 25.0)


def test_shapes_and_vectorisation_agree_with_scalar_calls():
    rng = np.random.default_rng(0)
    starts = np.cumsum(rng.uniform(300, 1200, 20)) - 3000
    times = -300 + 60.0 * np.arange(12)
    s = seg(starts, rng.uniform(5, 33, (12, 20)), times=times)
    p = SpeedPlanner.from_segments(s)
    t = rng.uniform(-400, 500, 7)
    x = rng.uniform(-3000, 15000, (7, 3))
    out = p.targets(t, x)
    assert out.shape == (7, 3, 4)
    for e in range(7):
        for a in range(3):
            np.testing.assert_array_equal(out[e, a], p.targets(float(t[e]), float(x[e, a])))
    assert p.targets(0.0, x).shape == (7, 3, 4)
    assert p.targets(t[0], x[:, 0]).shape == (7, 4)
    assert p.targets(t, x[:, 0], offsets=(0.0, 100.0)).shape == (7, 2)
    assert p.targets(0.0, 100.0).shape == (4,)
    with pytest.raises(ValueError, match="t has shape"):
        p.targets(np.zeros(3), x)


def test_stacked_planners_index_by_drive():
    a = SpeedPlanner.from_segments(TWO)
    b = SpeedPlanner.from_segments(seg([-500.0, 0.0, 700.0], [[20.0, 5.0, 25.0], [30, 30, 30]],
                                       times=(-10.0, 50.0)))
    both = SpeedPlanner.stack([a, SpeedPlanner.empty(), b])
    assert both.n_drives == 3
    t = np.array([10.0, 10.0, 10.0, 60.0])
    x = np.array([[0.0, 400.0], [0.0, 400.0], [0.0, 400.0], [0.0, 400.0]])
    d = np.array([0, 1, 2, 2])
    out = both.targets(t, x, drive=d)
    np.testing.assert_array_equal(out[0], a.targets(10.0, x[0]))
    np.testing.assert_array_equal(out[1], np.full((2, 4), 33.0))
    np.testing.assert_array_equal(out[2], b.targets(10.0, x[2]))
    np.testing.assert_array_equal(out[3], b.targets(60.0, x[3]))
    with pytest.raises(ValueError, match="drive index"):
        both.targets(0.0, 0.0, drive=3)
    with pytest.raises(ValueError, match="params"):
        SpeedPlanner.stack([a, SpeedPlanner.empty(PlannerParams(window=100.0))])


def test_field_shift_advances_the_plan_position():
    starts = np.arange(0.0, 20000.0, 500.0)
    speeds = np.where(starts < 8000, 30.0, 10.0)[None, :]
    s = seg(starts, speeds, times=(0.0,))
    plain = SpeedPlanner.from_segments(s)
    shifted = SpeedPlanner.from_segments(s, dataclasses.replace(PlannerParams(), field_shift=True))
    assert PlannerParams().field_shift is False
    x = np.array([1000.0, 4000.0, 7000.0])
    np.testing.assert_allclose(shifted.targets(0.0, x), plain.targets(0.0, x))   # age 0
    np.testing.assert_allclose(shifted.targets(100.0, x), plain.targets(100.0, x + 420.0))
    assert np.all(shifted.targets(100.0, 4000.0) <= plain.targets(100.0, 4000.0))


def test_params_are_validated():
    with pytest.raises(ValueError, match=r"PlannerParams\.window must be > 0 m"):
        PlannerParams(window=0.0)
    with pytest.raises(ValueError, match=r"PlannerParams\.n_points"):
        PlannerParams(n_points=1)
    p = PlannerParams()
    assert (p.window, p.cutoff, p.default_speed, p.n_points, p.shift_speed) == (5000.0, 15.0, 33.0, 100, 4.2)
    assert OBSERVATION_OFFSETS == (0.0, 200.0, 500.0, 1000.0)


def test_planner_for_drive_real_and_synthetic_and_speed():
    try:
        names = load_splits()["eval"]
        real = planner_for_drive(names[2])
    except DataNotFoundError:
        pytest.skip("I-24 data not available")
    assert real.sources[0].startswith("INRIX")
    without = next(n for n in list_drives("west") if not has_inrix(n))
    synthetic = planner_for_drive(without, seed=3)
    assert synthetic.sources[0].startswith("synthetic INRIX") and "seed 3" in synthetic.sources[0]
    assert 5.0 < synthetic.targets(300.0, 5000.0).min() and synthetic.targets(300.0, 5000.0).max() < 40.0
    none = planner_for_drive(without, synthetic_if_missing=False)
    assert none.sources == ("",) and np.all(none.targets(300.0, [0.0, 5000.0]) == 33.0)
    # CPU time of the hot path (loosely bounded; about 30 us on one core): 100 envs x 1 AV.
    stacked = SpeedPlanner.stack([real] * 4)
    rng = np.random.default_rng(1)
    t, x, d = rng.uniform(0, 500, 100), rng.uniform(0, 13000, (100, 1)), rng.integers(0, 4, 100)
    stacked.targets(t, x, drive=d)
    start = time.process_time()
    for _ in range(100):
        stacked.targets(t, x, drive=d)
    assert (time.process_time() - start) / 100 < 5e-3
