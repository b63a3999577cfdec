"""The beyond-the-paper evaluations: controllers in the evaluation CLI, the gap-closing threshold, the study
runners (serial and in worker processes) and the failsafe share."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from tests.test_classic import constant_drive
from trafficsmooth.common import cli
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.data.drives import eval_drive
from trafficsmooth.evaluation import command
from trafficsmooth.evaluation.metrics import Recorder, av_failsafe_share, av_gap_closing_share
from trafficsmooth.rl.observation import GAP_SCALE, observe_av
from trafficsmooth.sim.safety import GapClosing, av_wrapped_accel, gap_closing_threshold
from trafficsmooth.sim.simulator import LeaderSchedule, Platoon, Simulator
from trafficsmooth.studies import studies

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"


def test_gap_closing_threshold_is_configurable():
    assert gap_closing_threshold(10.0) == 120.0 and gap_closing_threshold(30.0) == 180.0
    short = GapClosing(min_gap=60.0, time_gap=3.0)
    assert gap_closing_threshold(10.0, short) == 60.0 and gap_closing_threshold(30.0, short) == 90.0
    # at 150 m and 10 m/s the paper's h_max (120 m) forces +1.5; with g = 200 m the command passes (clipped)
    assert av_wrapped_accel(-1.0, 10.0, 10.0, 150.0) == 1.5
    assert av_wrapped_accel(-1.0, 10.0, 10.0, 150.0, GapClosing(min_gap=200.0)) == -1.0
    obs = observe_av(np.array([30.0]), np.array([30.0]), np.array([50.0]), np.full((1, 5), 30.0),
                     np.full((1, 4), 30.0), gap_closing=short)
    assert obs[0, 4] == pytest.approx(90.0 / GAP_SCALE)
    with pytest.raises(ValueError, match="g > 0"):
        Simulator(Platoon.build(3, av_every=2), LeaderSchedule.from_drive(constant_drive(20.0, 5.0)),
                  gap_closing=GapClosing(min_gap=0.0))


def test_failsafe_share_by_hand():
    drive = constant_drive(20.0, 5.0)
    sim = Simulator(Platoon.from_spec("1 AV + 1 humans"), LeaderSchedule.from_drive(drive))
    rec = Recorder(sim, 3)
    # h_min = 6 (20 * 34/30 + 1 - 20) = 22 m: a 10 m gap is inside, a 50 m gap outside
    sim.state.x[0, 0] = 200.0  # the AV ahead of the warm-up line x = 0
    for gap in (10.0, 50.0, 50.0):
        sim.state.x[0, 1] = sim.state.x[0, 0] - 5.0 - gap
        rec.record(sim)
    assert av_failsafe_share(rec) == pytest.approx(1 / 3)


def test_gap_closing_share_by_hand():
    drive = constant_drive(20.0, 5.0)
    sim = Simulator(Platoon.from_spec("1 AV + 1 humans"), LeaderSchedule.from_drive(drive))
    rec = Recorder(sim, 4)
    # h_max = max(120, 6 * 20) = 120 m (the paper's); h_min = 22 m (test above): 130 m and 120 m are at or beyond
    # h_max, 119 m and 10 m are not; with g = 200 m none is
    sim.state.x[0, 0] = 300.0
    for gap in (130.0, 120.0, 119.0, 10.0):
        sim.state.x[0, 1] = sim.state.x[0, 0] - 5.0 - gap
        rec.record(sim)
    assert av_gap_closing_share(rec) == pytest.approx(2 / 4)
    assert av_gap_closing_share(rec, GapClosing(min_gap=200.0)) == 0.0
    assert np.isnan(av_gap_closing_share(rec, av_controlled=False))


def test_penetration_av_every():
    assert [studies.penetration_av_every(p) for p in studies.PENETRATIONS_PCT] == [100, 50, 25, 14, 10, 7, 5, 1]
    with pytest.raises(ValueError, match="penetration"):
        studies.penetration_av_every(0)


@pytest.mark.parametrize("name", ["fs", "pi"])
def test_evaluate_cli_runs_the_classic_controllers(capsys, name):
    assert cli.run(command.main, ["--eval-index", "6", "--controller", name, "--vehicles", "30", "--steps", "600",
                                   "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["controller"] == name and np.isfinite(row["mpg_gain_pct"]) and row["collisions"] == 0


def test_evaluate_cli_onnx_needs_a_model(capsys):
    assert cli.run(command.main, ["--eval-index", "1", "--controller", "onnx"]) == 2
    assert "needs --model" in capsys.readouterr().err


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_study_runs_are_the_same_in_worker_processes():
    jobs = [studies.Job(name, spec, 10, 30, 400, tags=(("i", i),))
            for i, name in enumerate(["2021-04-22-12-47-13_2T3MWRFVXLW056972_masterArray_0_7050"])
            for spec in [studies.ControllerSpec("rl", str(MODEL), 0), studies.ControllerSpec("fs")]]
    serial = studies.study_runs(jobs, workers=1, progress=False)
    parallel = studies.study_runs(jobs, workers=2, progress=False)
    assert list(serial["controller"]) == ["rl", "fs"]
    cols = ["mpg_gain_pct", "throughput_change_pct", "av_failsafe_share"]
    np.testing.assert_array_equal(serial[cols].to_numpy(), parallel[cols].to_numpy())
    assert (serial["n_avs"] == 3).all() and serial["penetration_pct"].iloc[0] == pytest.approx(10.0)


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_gap_threshold_changes_what_the_policy_does():
    runs = studies.gap_threshold_runs({0: str(MODEL)}, thresholds=[(120.0, 6.0), (30.0, 1.0)], drives=[6],
                                      n_vehicles=30, n_steps=1500, progress=False)
    assert list(runs["gap_closing_min_m"]) == [120.0, 30.0]
    assert runs["mpg_gain_pct"].iloc[0] != runs["mpg_gain_pct"].iloc[1]


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_a_gap_threshold_keeps_the_policys_own_gap_closing_acceleration(tmp_path):
    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    record = json.loads(MODEL.with_suffix(".json").read_text())
    record["parameters"]["gap_closing_accel"] = 1.0
    model.with_suffix(".json").write_text(json.dumps(record))
    runs = studies.gap_threshold_runs({0: str(model)}, thresholds=[(30.0, 1.0)], drives=[6], n_vehicles=30,
                                      n_steps=1500, progress=False)

    def direct(accel):
        job = studies.Job(eval_drive(6), studies.ControllerSpec("rl", str(model), 0), 25, 30, 1500,
                          gap_closing=GapClosing(accel=accel, min_gap=30.0, time_gap=1.0))
        return studies.study_runs([job], progress=False)["mpg_gain_pct"].iloc[0]

    assert runs["mpg_gain_pct"].iloc[0] == direct(1.0) != direct(1.5)


def test_weakest_drives_table():
    runs = studies.pd.DataFrame(dict(
        drive=["a", "a", "b", "b", "c", "c", "d", "d"], direction="east", role="unseen",
        waviness_m_s_per_s=[0.01, 0.01, 0.5, 0.5, 0.4, 0.4, 0.3, 0.3], mean_speed_m_s=30.0, has_inrix=False,
        mpg_gain_pct=[-1.0, -2.0, 5.0, 6.0, -0.5, -0.1, 2.0, 2.0], throughput_change_pct=0.0,
        distance_change_pct=0.0))
    weak = studies.weakest_drives(runs, n=1)
    assert list(weak["drive"]) == ["a", "c"] and weak["negative"].all()
    reasons = list(weak["likely_reason"])
    assert reasons[0].startswith("free flow") and not reasons[1].startswith("free")
    weak3 = studies.weakest_drives(runs, n=3)
    assert list(weak3["drive"]) == ["a", "c", "d"] and list(weak3["negative"]) == [True, True, False]


TINY_TOML = ("gap_closing_min = 60.0, gap_closing_time = 3.0, iterations = 1, n_envs = 4, n_steps = 50, "
             "batch_size = 100, n_epochs = 1, speed_planner = false")


def test_retrained_policies_are_evaluated_under_their_own_threshold(tmp_path):
    from trafficsmooth.rl.train import train
    from trafficsmooth.studies.grid import load_grid

    grid_file = tmp_path / "g.toml"
    grid_file.write_text(f'''name = "t"
dir = "{tmp_path}/{{config}}/seed{{seed}}"
[[config]]
name = "g60_tau3"
overrides = {{ {TINY_TOML} }}
seeds = [0]
''')
    assert studies.retrained_threshold_runs(grid_file, drives=[6], progress=False).empty  # nothing trained yet
    cfg = load_grid(grid_file).configs[0]
    train(cfg.settings(0), cfg.out_dir(0))
    runs = studies.retrained_threshold_runs(grid_file, drives=[6], n_vehicles=30, n_steps=300, progress=False)
    assert list(runs["trained_for"]) == ["g60_tau3"]
    assert runs["gap_closing_min_m"].iloc[0] == 60.0 and runs["gap_closing_time_s"].iloc[0] == 3.0


def test_planner_ablation_ci_by_hand():
    from trafficsmooth.studies.studies import PLANNER_CI_COLUMNS, planner_ablation_ci

    # drive 6 at 4 %: with 20, 21, 22, 23 and without 18, 18, 20, 21 -> differences 2, 3, 2, 2 (seed 4: one arm only)
    rows = [dict(drive_index=6, av_every=25, model_seed=s, speed_planner=True, mpg_gain_pct=20.0 + s) for s in range(5)]
    rows += [dict(drive_index=6, av_every=25, model_seed=s, speed_planner=False, mpg_gain_pct=g)
             for s, g in enumerate([18.0, 18.0, 20.0, 21.0])]
    rows += [dict(drive_index=1, av_every=25, model_seed=0, speed_planner=True, mpg_gain_pct=5.0),
             dict(drive_index=1, av_every=25, model_seed=0, speed_planner=False, mpg_gain_pct=4.0)]
    out = planner_ablation_ci(pd.DataFrame(rows))
    assert list(out.columns) == list(PLANNER_CI_COLUMNS) and list(out["index"]) == [1, 6]
    r = out.iloc[1]
    assert (r.penetration_pct, r.n_pairs) == (4.0, 4)
    assert r.mean_diff_pp == pytest.approx(2.25) and r.std_diff_pp == pytest.approx(0.5)
    half = 3.182446305284263 * 0.5 / 2  # t_{0.975, 3} s / sqrt(4)
    assert (r.ci_low_pp, r.ci_high_pp) == (pytest.approx(2.25 - half), pytest.approx(2.25 + half))
    assert (r.mean_with_pct, r.mean_without_pct) == (pytest.approx(21.5), pytest.approx(19.25))
    one = out.iloc[0]  # a single pair: a difference, no interval
    assert one.n_pairs == 1 and one.mean_diff_pp == pytest.approx(1.0) and np.isnan(one.ci_low_pp)
