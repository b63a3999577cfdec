"""Sweeps on Ray Tune, the Ray runner of spec files (the grid format, TOML): bad files stop before anything
starts; a 2-trial smoke sweep on a local Ray with 2 CPUs trains, evaluates and writes its table; a second run
trains nothing. The format's own checks and the runners' shared trial list: tests/test_trial_spec.py."""

import pytest

from trafficsmooth.common import cli
from trafficsmooth.studies import sweep, trial_spec

TINY = ("iterations = 2, n_envs = 4, n_steps = 50, batch_size = 100, n_epochs = 1, speed_planner = false, "
        "checkpoint_every = 1")


def _write(tmp_path, body: str):
    path = tmp_path / "s.toml"
    path.write_text(body)
    return path


BAD = [
    ('name = "x"\nseeds = [0]\n[[config]]\nproduct = { no_such_setting = [1] }\n',
     "unknown setting 'no_such_setting'; allowed:"),
    ('name = "x"\nseeds = [0]\n[[config]]\nproduct = { gap_closing_accel = ["fast"] }\n',
     "setting 'gap_closing_accel' must be float"),
    ('name = "x"\nseeds = [0]\n[[config]]\nproduct = { spawn = ["nowhere"] }\n', "setting 'spawn' must be one of"),
    ('name = "x"\nseeds = [0]\n[[config]]\nproduct = { gap_closing_accel = [] }\n', "needs a non-empty list of values"),
    ('name = "x"\nseeds = []\n[[config]]\nproduct = { idm = ["itsc"] }\n', "'seeds' must be a non-empty list"),
    ('name = "x"\nextra = 1\n[[config]]\nproduct = { idm = ["itsc"] }\n', "unknown top-level key(s) ['extra']"),
    ('name = "x"\n[[config]]\nproduct = { seed = [1, 2] }\n', "give the seeds in 'seeds'"),
    ('name = "x"\noverrides = { batch_size = 7 }\n[[config]]\nname = "a"\n', "batch_size (--batch-size) 7 must divide"),
    ('name = ["x"\n', "not valid TOML"),
]


@pytest.mark.parametrize(("body", "words"), BAD, ids=[w[:30] for _, w in BAD])
def test_bad_sweep_files_are_named_before_anything_starts(tmp_path, capsys, body, words):
    path = _write(tmp_path, body)
    with pytest.raises(trial_spec.SpecError) as err:
        trial_spec.load_grid(path)
    assert words in str(err.value) and str(path) in str(err.value)
    assert cli.run(sweep.main, [str(path)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_trials_are_the_product_of_the_values_and_the_seeds(tmp_path):
    g = trial_spec.load_grid(_write(tmp_path, f'''name = "x"
dir = "{tmp_path}/m/{{trial}}"
trial = "{{config}},seed={{seed}}"
first_seeds = 0
seeds = [0, 3]
overrides = {{ {TINY} }}
[[config]]
product = {{ gap_closing_accel = [1, 1.5], spawn = ["authors", "equilibrium"] }}
'''))
    trials = g.trials()
    names = [t.name for t in trials]
    assert len(trials) == 8 and len(set(names)) == 8
    assert names[:2] == ["gap_closing_accel=1.0,spawn=authors,seed=0", "gap_closing_accel=1.0,spawn=authors,seed=3"]
    assert all(t.out_dir == tmp_path / "m" / t.name for t in trials)
    assert {t.settings.iterations for t in trials} == {2} and {t.settings.seed for t in trials} == {0, 3}


@pytest.mark.slow
def test_a_smoke_sweep_on_a_local_ray_and_its_resume(tmp_path):
    pytest.importorskip("ray")
    path = _write(tmp_path, f'''name = "smoke"
dir = "{tmp_path}/models/{{trial}}"
trial = "{{config}},seed={{seed}}"
results = "{tmp_path}/models/results"
seeds = [0]
overrides = {{ {TINY} }}
[[config]]
product = {{ gap_closing_accel = [1.0, 1.5] }}
[evaluation]
n_vehicles = 20
n_steps = 300
drives = [6]
av_every = [25]
lane_changes = ["none"]
''')
    table = sweep.run_sweep(path, cpus=2, verbose=0, storage=tmp_path / "ray")
    assert list(table["trial"]) == ["gap_closing_accel=1.0,seed=0", "gap_closing_accel=1.5,seed=0"]
    assert list(table["gap_closing_accel"]) == [1.0, 1.5]
    assert table["final_reward_per_step"].lt(0).all() and table["6 4% none"].notna().all()
    for name in table["trial"]:
        folder = tmp_path / "models" / name
        assert {"model.zip", "model.json", "progress.csv", "checkpoints"} <= {p.name for p in folder.iterdir()}
    assert (tmp_path / "models" / "results.csv").is_file() and (tmp_path / "models" / "results.json").is_file()
    g = trial_spec.load_grid(path)
    assert trial_spec.pending(g) == []
    assert sweep.train_sweep(g, cpus=2, verbose=0, storage=tmp_path / "ray") == []  # nothing left to train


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
    g = trial_spec.load_grid(_write(tmp_path, f'name = "x"\ndir = "{tmp_path}/m/{{trial}}"\nseeds = [0]\n'
                                              f'[[config]]\nname = "a"\noverrides = {{ {TINY} }}\n'))
    with pytest.raises(Started):  # the sweep's own local Ray goes through init_local_ray
        sweep.train_sweep(g, cpus=2, verbose=0, storage=tmp_path / "ray")
