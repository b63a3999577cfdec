"""Smoothing over lag-shifted windows (:mod:`trafficsmooth.evaluation.smoothing`): the lags of delayed copies of
a trace are found, a delayed copy measures the same as its leader on its window (though not over one time
window), the AV-to-AV ratios pick the right reference, and the Fig. 2 table carries the measure."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from trafficsmooth.evaluation.smoothing import (
    LAGGED_COLUMNS,
    common_span,
    lagged_smoothing,
    previous_av_values,
    run_lags,
    speed_lags,
)


def delayed_copies(delays_s, dt=0.1, seconds=600.0):
    """A recorder-like run whose vehicle j drives the leader's speed trace delays_s[j] seconds later."""
    t = np.arange(round(seconds / dt) + 1) * dt
    rng = np.random.default_rng(0)
    bumps = np.convolve(rng.normal(0.0, 1.0, len(t)), np.ones(300) / 300, mode="same") * 40.0
    v_lead = 20.0 + 5.0 * np.sin(2 * np.pi * t / 67.0) * (t > 120.0) + bumps
    cols = [np.r_[np.full(round(d / dt), v_lead[0]), v_lead[: len(t) - round(d / dt)]] for d in delays_s]
    v = np.stack(cols, axis=1)
    return SimpleNamespace(v=v, a=np.gradient(v, dt, axis=0), n=len(t), dt=dt)


def test_the_lags_of_delayed_copies_are_found():
    rec = delayed_copies([0.0, 1.5, 3.0, 4.2])
    np.testing.assert_allclose(speed_lags(rec.v[1500:], rec.dt), [0.0, 1.5, 3.0, 4.2], atol=1e-9)


def test_a_delayed_copy_measures_the_same_on_its_lagged_window_but_not_over_one_window():
    rec = delayed_copies([0.0, 20.0, 40.0])  # each vehicle 20 s behind the one ahead, the last one an AV
    window = (100.0, 600.0)
    lags = run_lags(rec, window, rec.v - rec.v.mean(axis=0))
    assert lags.tolist() == pytest.approx([0.0, 20.0, 40.0])
    span = common_span([rec], window, [lags])
    assert span == pytest.approx(500.0 - 40.0)
    out = lagged_smoothing(rec, window, rec.v, rec.a, rec.v, lags, span, np.array([0, 0, 1]))
    assert list(out.columns) == list(LAGGED_COLUMNS)
    assert out["speed_std_lagged_m_s"].to_numpy() == pytest.approx([out["speed_std_lagged_m_s"].iloc[0]] * 3,
                                                                   rel=1e-12)
    assert out["speed_std_lagged_vs_ahead"].iloc[1:].to_numpy() == pytest.approx([1.0, 1.0], rel=1e-12)
    assert out["speed_std_lagged_vs_av_ahead"].iloc[2] == pytest.approx(1.0, rel=1e-12)  # against the leader
    assert np.isnan(out["speed_std_lagged_vs_ahead"].iloc[0]) and np.isnan(out["speed_std_lagged_vs_av_ahead"][1])
    one_window = rec.v[1000:6001]  # the last vehicle has 40 s less of the leader's waves in it
    assert abs(one_window[:, 2].std() / one_window[:, 0].std() - 1.0) > 0.01


def test_a_span_too_short_gives_nan():
    rec = delayed_copies([0.0, 40.0], seconds=150.0)
    out = lagged_smoothing(rec, (100.0, 150.0), rec.v, rec.a, rec.v, np.array([0.0, 40.0]), 0.1, np.array([0, 1]))
    assert np.isnan(out["speed_std_lagged_m_s"]).all()


def test_the_av_ratio_refers_to_the_av_ahead_or_the_leader():
    values = np.array([10.0, 9.0, 8.0, 7.0, 6.0, 5.0])
    is_av = np.array([False, True, False, False, True, False])
    ref = previous_av_values(values, is_av)
    np.testing.assert_array_equal(ref[[1, 4]], [10.0, 9.0])
    assert np.isnan(ref[[0, 2, 3, 5]]).all()


def test_the_fig2_table_reports_the_lagged_measure():
    from trafficsmooth.studies.fidelity import av_table

    rows = []
    for controller, seed in (("rl", 0), ("rl", 1), ("idm", -1)):
        for slot, kind, number in ((0, "leader", 0), (1, "av", 1), (2, "human", 0)):
            rows.append(dict(controller=controller, model_seed=seed, drive_index=6, av_every=25, slot=slot,
                             kind=kind if controller == "rl" else ("leader" if slot == 0 else "human"),
                             av_number=number if controller == "rl" else 0, speed_std_m_s=1.0 + slot + seed,
                             accel_rms_m_s2=0.1, wave_std_m_s=0.5, speed_std_lagged_m_s=2.0 + seed,
                             speed_std_lagged_vs_ahead=0.9 + 0.02 * seed))
    table = av_table(pd.DataFrame(rows), 6, 25)
    assert table["speed_std_lagged_m_s_mean"].tolist() == [2.5, 2.5]
    assert table["speed_std_lagged_vs_ahead_mean"].iloc[1] == pytest.approx(0.91)
    assert table["speed_std_lagged_m_s_all_idm"].iloc[1] == 1.0


def test_a_run_too_short_for_every_av_to_be_controlled_gives_empty_smoothing():
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.studies import fidelity

    model = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
    runs, smoothing = fidelity.evaluate_models({0: model}, drives=[1], av_every=[25], lane_changes=[None],
                                               n_vehicles=100, n_steps=200, progress=False)
    assert len(runs) == 1 and smoothing.empty  # before, the lags of an infinite window raised OverflowError


def test_evaluate_models_gives_the_same_rows_in_worker_processes():
    """Issue 37: evaluate_models takes workers like every other study; two processes give the rows of one."""
    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.studies import fidelity

    model = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
    kw = dict(drives=[1, 2], av_every=[25], lane_changes=[None, "paper"], n_vehicles=30, n_steps=600, progress=False)
    one, smooth_one = fidelity.evaluate_models({0: model}, **kw)
    two, smooth_two = fidelity.evaluate_models({0: model}, workers=2, **kw)
    assert len(one) == 4
    pd.testing.assert_frame_equal(one, two)
    pd.testing.assert_frame_equal(smooth_one, smooth_two)
