"""Smoothing on one stretch of road (:mod:`trafficsmooth.evaluation.smoothing`): a follower that replays its
leader's drive later measures the same as the leader there, though not over one time window; the AV-to-AV
ratios pick the right reference; the Fig. 2 table carries the measure."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.evaluation.smoothing import ROAD_COLUMNS, previous_av_values, road_smoothing


def delayed_copies(delays_s, dt=0.1, seconds=600.0):
    """A recorder whose vehicle j drives the leader's trace delays_s[j] seconds later."""
    t = np.arange(int(seconds / dt) + 1) * dt
    v_lead = 20.0 + 5.0 * np.sin(2 * np.pi * t / 60.0) * (t > 120.0)
    x_lead = np.concatenate([[0.0], np.cumsum(v_lead[:-1] * dt)])
    cols = []
    for d in delays_s:
        k = round(d / dt)
        v = np.r_[np.full(k, v_lead[0]), v_lead[: len(t) - k]]
        x = np.r_[x_lead[0] - v_lead[0] * dt * np.arange(k, 0, -1), x_lead[: len(t) - k]]
        cols.append((x, v))
    x = np.stack([c[0] for c in cols], axis=1)
    v = np.stack([c[1] for c in cols], axis=1)
    a = np.gradient(v, dt, axis=0)
    return SimpleNamespace(x=x, v=v, a=a, n=len(t), dt=dt)


def test_a_delayed_replay_measures_the_same_on_the_road_but_not_over_one_window():
    rec = delayed_copies([0.0, 40.0])
    trend = np.zeros_like(rec.v)
    window = (100.0, 600.0)
    out = road_smoothing(rec, window, trend, np.arange(2), np.array([0, 1]))
    assert list(out.columns) == list(ROAD_COLUMNS)
    assert out["speed_std_road_m_s"].iloc[1] == pytest.approx(out["speed_std_road_m_s"].iloc[0], rel=1e-9)
    assert out["speed_std_road_vs_ahead"].iloc[1] == pytest.approx(1.0, rel=1e-9)
    assert out["speed_std_road_vs_av_ahead"].iloc[1] == pytest.approx(1.0, rel=1e-9)
    sel = slice(1000, 6001)  # one time window: the follower has 40 s less of the waves in it
    assert rec.v[sel, 1].std() < 0.99 * rec.v[sel, 0].std()
    assert np.isnan(out["speed_std_road_vs_ahead"].iloc[0])


def test_the_av_ratio_refers_to_the_av_ahead_or_the_leader():
    values = np.array([10.0, 9.0, 8.0, 7.0, 6.0, 5.0])
    is_av = np.array([False, True, False, False, True, False])
    ref = previous_av_values(values, is_av)
    np.testing.assert_array_equal(ref[[1, 4]], [10.0, 9.0])
    assert np.isnan(ref[[0, 2, 3, 5]]).all()


def test_a_stretch_the_last_vehicle_never_reaches_gives_nan():
    rec = delayed_copies([0.0, 400.0], seconds=450.0)
    out = road_smoothing(rec, (300.0, 450.0), np.zeros_like(rec.v), np.arange(2), np.array([0, 0]))
    assert np.isnan(out["speed_std_road_m_s"]).all()


def test_the_fig2_table_reports_the_road_measure():
    from trafficsmooth.studies.fidelity import av_table

    rows = []
    for controller, seed in (("rl", 0), ("rl", 1), ("idm", -1)):
        for slot, kind, number in ((0, "leader", 0), (1, "av", 1), (2, "human", 0)):
            rows.append(dict(controller=controller, model_seed=seed, drive_index=6, av_every=25, slot=slot,
                             kind=kind if controller == "rl" else ("leader" if slot == 0 else "human"),
                             av_number=number if controller == "rl" else 0, speed_std_m_s=1.0 + slot + seed,
                             accel_rms_m_s2=0.1, wave_std_m_s=0.5, speed_std_road_m_s=2.0 + seed,
                             speed_std_road_vs_ahead=0.9 + 0.02 * seed))
    table = av_table(pd.DataFrame(rows), 6, 25)
    assert table["speed_std_road_m_s_mean"].tolist() == [2.5, 2.5]
    assert table["speed_std_road_vs_ahead_mean"].iloc[1] == pytest.approx(0.91)
    assert table["speed_std_road_m_s_all_idm"].iloc[1] == 1.0


def test_the_common_stretch_is_what_every_run_drives():
    from trafficsmooth.evaluation.smoothing import road_stretch

    near, far = delayed_copies([0.0, 40.0]), delayed_copies([0.0, 80.0])
    x0, x1 = road_stretch([near, far], (100.0, 600.0))
    assert x0 == near.x[1000, 0] == far.x[1000, 0]  # the leader drives the same in both
    assert x1 == min(near.x[6000, 1], far.x[6000, 1]) == far.x[6000, 1]  # the later last vehicle
    shared = road_smoothing(near, (100.0, 600.0), np.zeros_like(near.v), np.arange(2), np.array([0, 1]), (x0, x1))
    assert (shared["road_to_m"] == x1).all()
