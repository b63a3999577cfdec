"""The evaluation engine (:mod:`trafficsmooth.evaluation.jobs`): one job gives what a direct comparison gives,
the record hook sees the controlled run, the IDM set of a list of models is inferred one way, and Table I's
unavailable lane-change sets keep their rows in order."""

import json

import numpy as np
import pytest

from tests.helpers import compare
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.controllers.base import IDMController
from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.evaluation import evaluate, jobs
from trafficsmooth.sim.idm import DEFAULT_IDM
from trafficsmooth.sim.safety import GapClosing
from trafficsmooth.sim.simulator import AV, Platoon
from trafficsmooth.studies import table1

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"


def test_a_job_gives_what_a_direct_comparison_gives():
    drive = load_drive(eval_drive(6))
    job = jobs.Job(eval_drive(6), jobs.ControllerSpec("fs"), av_every=10, n_vehicles=20, n_steps=600,
                   lane_changes="paper", lc_seed=3)
    result = jobs.run_job(job)
    direct = compare(drive, 20, 10, evaluate.make_controller("fs"), n_steps=600, lane_changes="paper", seed=3)
    assert result.drive == drive.name and result.n_steps == 600
    assert result.gap_closing == GapClosing()  # FS has the paper's gap closing
    for key in ("system_mpg", "baseline_system_mpg", "mpg_gain_pct", "throughput_change_pct", "cut_ins"):
        assert result.metrics[key] == direct[key]
    other_seed = jobs.run_job(jobs.Job(eval_drive(6), jobs.ControllerSpec("fs"), 10, 20, 600, lane_changes="paper",
                                       lc_seed=4))
    assert other_seed.metrics["system_mpg"] != result.metrics["system_mpg"]


def _av_count(rec):
    return int((rec.kind[0] == AV).sum())


def test_the_record_hook_sees_the_controlled_run_and_what_it_returns_comes_back():
    job = jobs.Job(eval_drive(1), jobs.ControllerSpec("pi"), av_every=5, n_vehicles=20, n_steps=50,
                   record_hook=_av_count)
    serial, parallel = (jobs.run_jobs([job, job], workers=w, progress=False) for w in (1, 2))
    assert [r.extra for r in serial] == [4, 4] == [r.extra for r in parallel]
    assert jobs.run_job(jobs.Job(eval_drive(1), jobs.ControllerSpec("pi"), 5, 20, 50)).extra is None
    kept = jobs.run_job(jobs.Job(eval_drive(1), jobs.ControllerSpec("pi"), 5, 20, 50, record_hook=jobs.keep_record))
    assert kept.extra.n == 51


def test_run_jobs_refuses_no_workers():
    with pytest.raises(ValueError, match="workers must be >= 1"):
        jobs.run_jobs([], workers=0)


def _model_with_idm(tmp_path, name, idm):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "model.zip").write_bytes(b"")
    (folder / "model.json").write_text(json.dumps({"parameters": {"idm": idm}}))
    return folder / "model.zip"


def test_the_idm_set_of_models_is_inferred_one_way(tmp_path):
    assert jobs.models_idm_set({}) == DEFAULT_IDM
    a, b = _model_with_idm(tmp_path, "a", "itsc"), _model_with_idm(tmp_path, "b", "itsc")
    assert jobs.models_idm_set({0: a, 1: b}) == "itsc"
    c = _model_with_idm(tmp_path, "c", DEFAULT_IDM)
    with pytest.raises(ValueError, match="different IDM sets"):
        jobs.models_idm_set({0: a, 2: c})


@pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")
def test_table1_keeps_the_rows_of_an_unavailable_lane_change_set_in_place():
    with pytest.warns(UserWarning, match="unavailable"):
        runs = table1.table1({0: MODEL}, drives=[1], av_every=[10], lane_changes=[None, "no_such_set", "paper"],
                             n_vehicles=20, n_steps=300, progress=False)
    assert list(runs["lane_changes"]) == ["none", "no_such_set", "paper"]
    assert np.isfinite(runs["mpg_gain_pct"].iloc[[0, 2]]).all() and np.isnan(runs["mpg_gain_pct"].iloc[1])
    assert "unavailable" in runs["note"].iloc[1] and runs["note"].iloc[0] == "" and runs["n_steps"].iloc[1] == 300


def test_an_idm_job_is_the_baseline_itself():
    job = jobs.Job(eval_drive(2), jobs.ControllerSpec("idm"), av_every=10, n_vehicles=20, n_steps=400)
    result = jobs.run_job(job)
    assert result.metrics["mpg_gain_pct"] == 0.0
    alone = evaluate.simulate(load_drive(eval_drive(2)), Platoon.build(20), IDMController(), n_steps=400)
    assert result.metrics["baseline_system_mpg"] == alone.metrics["system_mpg"]


def test_a_controller_spec_carries_the_controllers_options():
    slow = jobs.ControllerSpec("acc", options=(("set_speed", 15.0), ("time_gap", 2.2)))
    assert jobs.controller_of(slow, None).set_speed == 15.0
    runs = jobs.run_jobs([jobs.Job(eval_drive(1), spec, 10, 20, 600)
                          for spec in (slow, jobs.ControllerSpec("acc", options=(("set_speed", 30.0),)))],
                         progress=False)
    assert runs[0].metrics["system_mpg"] != runs[1].metrics["system_mpg"]


def test_the_followers_bounds_of_a_set_of_models_come_from_their_sidecars(tmp_path):
    import json

    from trafficsmooth.evaluation.jobs import models_human_accel

    paths = {}
    for seed, params in enumerate([{"human_accel": "authors"}, {"human_accel": "authors"}, {}]):
        folder = tmp_path / f"seed{seed}"
        folder.mkdir()
        (folder / "model.json").write_text(json.dumps({"parameters": params}))
        paths[seed] = folder / "model.zip"
    assert models_human_accel({0: paths[0], 1: paths[1]}) == "authors"
    assert models_human_accel({2: paths[2]}) == "none"  # a sidecar from before the setting: no bounds
    assert models_human_accel({}) == "none"
    with pytest.raises(ValueError, match=r"different human_accel bounds \['authors', 'none'\]; pass human_accel="):
        models_human_accel(paths)


def test_grid_eval_idm_items_are_parsed_and_checked():
    from trafficsmooth.studies.grid import _eval_idm

    assert _eval_idm(["spawn_authors=paper18", "control=itsc"]) == {"spawn_authors": "paper18", "control": "itsc"}
    for bad in ("spawn_authors", "=paper18", "spawn_authors=nope"):
        with pytest.raises(ValueError, match=f"--eval-idm '{bad}': expected CONFIG=IDM_SET"):
            _eval_idm([bad])


def test_the_evaluate_command_is_a_job_of_the_engine(capsys):
    """Issue 37: ``trafficsmooth evaluate`` runs the engine's job, so its numbers are the studies' to the last bit;
    an all-IDM run is its own baseline (no gains)."""
    from trafficsmooth.evaluation.command import main

    assert main(["--eval-index", "6", "--vehicles", "20", "--av-every", "10", "--steps", "600", "--controller", "fs",
                 "--lane-changes", "paper", "--seed", "3", "--json"]) == 0
    record = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    job = jobs.run_job(jobs.Job(eval_drive(6), jobs.ControllerSpec("fs"), 10, 20, 600, lane_changes="paper",
                                lc_seed=3))
    for key in ("system_mpg", "baseline_system_mpg", "mpg_gain_pct", "throughput_change_pct", "cut_ins"):
        assert record[key] == job.metrics[key], key
    assert main(["--eval-index", "6", "--vehicles", "20", "--steps", "600", "--controller", "idm", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert "mpg_gain_pct" not in alone
    own = jobs.run_job(jobs.Job(eval_drive(6), jobs.ControllerSpec("idm"), 25, 20, 600, baseline=False))
    assert alone["system_mpg"] == own.metrics["system_mpg"] and "mpg_gain_pct" not in own.metrics
