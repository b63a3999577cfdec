"""The evaluation command's outputs: one emissions file per drive, each run simulated once, and the all-IDM
baseline cached across arguments that cannot change it."""

import json

import pandas as pd

from trafficsmooth.data.drives import load_drive
from trafficsmooth.evaluation import evaluate, jobs
from trafficsmooth.evaluation.command import main
from trafficsmooth.evaluation.evaluate import baseline_metrics, emissions_path
from trafficsmooth.sim.safety import GapClosing


def test_every_drive_gets_its_own_emissions_file_and_is_simulated_once(tmp_path, capsys, monkeypatch):
    calls = []
    original = evaluate.simulate

    def counted(drive, platoon, controller, **kwargs):
        calls.append((drive.name, controller.name))
        return original(drive, platoon, controller, **kwargs)

    monkeypatch.setattr(evaluate, "simulate", counted)  # the all-IDM baselines
    monkeypatch.setattr(jobs, "simulate", counted)  # the command's runs: jobs of the evaluation engine
    evaluate._BASELINES.clear()
    out = tmp_path / "em.csv"
    assert main(["--eval-index", "all", "--vehicles", "6", "--av-every", "3", "--steps", "40", "--controller", "fs",
                 "--json", "--emissions", str(out)]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    files = sorted(tmp_path.iterdir())
    assert len(records) == 6 and len(files) == 6 and not out.exists()
    for rec in records:
        table = pd.read_csv(emissions_path(out, rec["drive"], 6))
        assert table["time_s"].max() > 0 and set(table["kind"]) == {"leader", "human", "av"} and "mpg_gain_pct" in rec
    # each drive: the baseline once and the controlled run once (not a second time for its emissions)
    assert sorted(calls) == sorted([(r["drive"], n) for r in records for n in ("fs", "idm")])


def test_the_baseline_cache_ignores_gap_closing_arguments():
    drive = load_drive(evaluate.eval_drive(1))
    evaluate._BASELINES.clear()
    a = baseline_metrics(drive, 5, n_steps=30, gap_closing=GapClosing())
    b = baseline_metrics(drive, 5, n_steps=30, gap_closing=GapClosing(1.0, 60.0, 3.0))
    assert a is b and len(evaluate._BASELINES) == 1
    fresh = evaluate.simulate(drive, evaluate.Platoon.build(5), evaluate.IDMController(), n_steps=30,
                              gap_closing=GapClosing(1.0, 60.0, 3.0))
    assert fresh.metrics["system_mpg"] == a.metrics["system_mpg"]
