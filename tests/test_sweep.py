"""Sweeps on Ray Tune: bad sweep files stop before anything starts; a 2-trial smoke sweep on a local Ray with
2 CPUs trains, evaluates and writes its table; a second run trains nothing."""

import pytest

from trafficsmooth.common import cli
from trafficsmooth.studies import sweep

TINY = ("{iterations: 2, n_envs: 4, n_steps: 50, batch_size: 100, n_epochs: 1, speed_planner: false, "
        "checkpoint_every: 1}")


def _write(tmp_path, body: str):
    path = tmp_path / "s.yaml"
    path.write_text(body)
    return path


BAD = [
    ("name: x\ngrid: {no_such_setting: [1]}\nseeds: [0]\n", "unknown setting 'no_such_setting'; allowed:"),
    ("name: x\ngrid: {gap_closing_accel: ['fast']}\nseeds: [0]\n", "setting 'gap_closing_accel' must be float"),
    ("name: x\ngrid: {spawn: [nowhere]}\nseeds: [0]\n", "setting 'spawn' must be one of"),
    ("name: x\ngrid: {gap_closing_accel: []}\nseeds: [0]\n", "needs a non-empty list of values"),
    ("name: x\ngrid: {gap_closing_accel: [1.0]}\nseeds: []\n", "'seeds' must be a non-empty list"),
    ("name: x\ngrid: {gap_closing_accel: [1.0]}\nseeds: [0]\nextra: 1\n", "unknown key(s) ['extra']"),
    ("name: x\ngrid: {seed: [1, 2]}\nseeds: [0]\n", "set the seeds with the top-level 'seeds' list"),
    ("name: x\nfixed: {batch_size: 7}\nseeds: [0]\n", "batch_size (--batch-size) 7 must divide"),
    ("name: [x\n", "not valid YAML"),
]


@pytest.mark.parametrize(("body", "words"), BAD, ids=[w[:30] for _, w in BAD])
def test_bad_sweep_files_are_named_before_anything_starts(tmp_path, capsys, body, words):
    path = _write(tmp_path, body)
    with pytest.raises(sweep.SweepError) as err:
        sweep.load_sweep(path)
    assert words in str(err.value) and str(path) in str(err.value)
    assert cli.run(sweep.main, [str(path)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_trials_are_the_product_of_the_grid_and_the_seeds(tmp_path):
    s = sweep.load_sweep(_write(tmp_path, f"name: x\ndir: {tmp_path}/m\ngrid: {{gap_closing_accel: [1, 1.5], "
                                          f"spawn: [authors, equilibrium]}}\nfixed: {TINY}\nseeds: [0, 3]\n"))
    assert len(s.trials) == 8
    names = [t.name for t in s.trials]
    assert names[0] == "gap_closing_accel=1.0,spawn=authors,seed=0" and len(set(names)) == 8
    assert all(t.out_dir == tmp_path / "m" / t.name for t in s.trials)
    assert {t.settings.iterations for t in s.trials} == {2} and {t.settings.seed for t in s.trials} == {0, 3}


@pytest.mark.slow
def test_a_smoke_sweep_on_a_local_ray_and_its_resume(tmp_path):
    pytest.importorskip("ray")
    path = _write(tmp_path, f"name: smoke\ndir: {tmp_path}/models\ngrid: {{gap_closing_accel: [1.0, 1.5]}}\n"
                            f"fixed: {TINY}\nseeds: [0]\nevaluation: {{n_vehicles: 20, n_steps: 300, drives: [6], "
                            f"av_every: [25], lane_changes: [none]}}\n")
    table = sweep.run_sweep(path, cpus=2, verbose=0, storage=tmp_path / "ray")
    assert list(table["trial"]) == ["gap_closing_accel=1.0,seed=0", "gap_closing_accel=1.5,seed=0"]
    assert table["final_reward_per_step"].lt(0).all() and table["6 4% none"].notna().all()
    for name in table["trial"]:
        folder = tmp_path / "models" / name
        assert {"model.zip", "model.json", "progress.csv", "checkpoints"} <= {p.name for p in folder.iterdir()}
    assert (tmp_path / "models" / "results.csv").is_file() and (tmp_path / "models" / "results.json").is_file()
    s = sweep.load_sweep(path)
    assert sweep.pending(s) == []
    assert sweep.train_sweep(s, cpus=2, verbose=0, storage=tmp_path / "ray") == []  # nothing left to train


def test_the_local_ray_starts_with_its_memory_monitor_off(tmp_path, monkeypatch):
    """Ray's memory monitor would kill a trial when another process fills the machine's memory: the local Ray
    starts with it off (the raylet reads the environment at its start); a value the user set wins."""
    import os

    ray = pytest.importorskip("ray")
    seen = []
    monkeypatch.delenv("RAY_memory_monitor_refresh_ms", raising=False)
    monkeypatch.setattr(ray, "init", lambda **kw: seen.append((os.environ.get("RAY_memory_monitor_refresh_ms"), kw)))
    sweep.init_local_ray(cpus=2, verbose=0)
    assert seen[-1][0] == "0" and seen[-1][1]["num_cpus"] == 2
    assert "RAY_memory_monitor_refresh_ms" not in os.environ  # restored once Ray has started
    monkeypatch.setenv("RAY_memory_monitor_refresh_ms", "500")
    sweep.init_local_ray(cpus=2, verbose=0)
    assert seen[-1][0] == "500"

    class Started(Exception):
        pass

    def fake_init(cpus=None, verbose=1):
        raise Started(cpus)

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "shutdown", lambda: None)
    monkeypatch.setattr(sweep, "init_local_ray", fake_init)
    s = sweep.load_sweep(_write(tmp_path, f"name: x\ndir: {tmp_path}/m\nfixed: {TINY}\nseeds: [0]\n"))
    with pytest.raises(Started):  # the sweep's own local Ray goes through init_local_ray
        sweep.train_sweep(s, cpus=2, verbose=0, storage=tmp_path / "ray")
