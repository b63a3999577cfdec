"""Spec files, the one format of grids and sweeps (studies/trial_spec): each committed file expands to the
trials it gave before the format was one (names, seeds, settings, folders, in order); bad files are named
before anything runs, by the loader and by both commands; the local runner and the Ray runner get the same
trial list from the same file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from trafficsmooth.common import cli
from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.rl.train import TrainSettings
from trafficsmooth.studies import grid, sweep, trial_spec
from trafficsmooth.studies.trial_spec import SpecError, load_grid

# The expansion of every committed file by the code before the one format (grid.py for grids/*.toml,
# sweep.py for sweeps/gap_closing.yaml, now grids/gap_closing.toml): trial name, seed and folder, in run order.
EXPECTED_TRIALS = {
    "grids/fidelity.toml": """
control/seed0                        0  models/fidelity/control/seed0
control+noplanner/seed0              0  models/fidelity/control+noplanner/seed0
spawn_authors/seed0                  0  models/planner_seed0
spawn_authors+noplanner/seed0        0  models/noplanner_seed0
spawn_authors+idm_itsc/seed0         0  models/fidelity/spawn_authors+idm_itsc/seed0
spawn_authors+reward_authors/seed0   0  models/fidelity/spawn_authors+reward_authors/seed0
spawn_authors+continuing/seed0       0  models/fidelity/spawn_authors+continuing/seed0
spawn_authors+gap_closing_1/seed0    0  models/fidelity/spawn_authors+gap_closing_1/seed0
authors_itsc_full/seed0              0  models/fidelity/authors_itsc_full/seed0
spawn_authors+idm_paper18/seed0      0  models/fidelity/spawn_authors+idm_paper18/seed0
control/seed1                        1  models/fidelity/control/seed1
control/seed2                        2  models/fidelity/control/seed2
control/seed3                        3  models/fidelity/control/seed3
spawn_authors/seed1                  1  models/planner_seed1
spawn_authors/seed2                  2  models/planner_seed2
spawn_authors/seed3                  3  models/planner_seed3
spawn_authors+noplanner/seed1        1  models/noplanner_seed1
spawn_authors+noplanner/seed2        2  models/noplanner_seed2
spawn_authors+idm_itsc/seed1         1  models/fidelity/spawn_authors+idm_itsc/seed1
spawn_authors+reward_authors/seed1   1  models/fidelity/spawn_authors+reward_authors/seed1
spawn_authors+continuing/seed1       1  models/fidelity/spawn_authors+continuing/seed1
spawn_authors+gap_closing_1/seed1    1  models/fidelity/spawn_authors+gap_closing_1/seed1
spawn_authors+gap_closing_1/seed2    2  models/fidelity/spawn_authors+gap_closing_1/seed2
spawn_authors+gap_closing_1/seed3    3  models/fidelity/spawn_authors+gap_closing_1/seed3
authors_itsc_full/seed1              1  models/fidelity/authors_itsc_full/seed1
spawn_authors+idm_paper18/seed1      1  models/fidelity/spawn_authors+idm_paper18/seed1
""",
    "grids/acc.toml": """
set_speed_planner/seed0              0  models/acc/set_speed_planner/seed0
set_speed_planner/seed1              1  models/acc/set_speed_planner/seed1
set_speed_planner_gap/seed0          0  models/acc/set_speed_planner_gap/seed0
set_speed_planner_gap/seed1          1  models/acc/set_speed_planner_gap/seed1
set_speed_planner_tanh/seed0         0  models/acc/set_speed_planner_tanh/seed0
set_speed_planner_tanh/seed1         1  models/acc/set_speed_planner_tanh/seed1
set_speed_planner_wide/seed0         0  models/acc/set_speed_planner_wide/seed0
set_speed_planner/seed2              2  models/acc/set_speed_planner/seed2
set_speed_planner/seed3              3  models/acc/set_speed_planner/seed3
set_speed_planner_gap/seed2          2  models/acc/set_speed_planner_gap/seed2
set_speed_planner_gap/seed3          3  models/acc/set_speed_planner_gap/seed3
""",
    "grids/gap_threshold.toml": """
g60_tau3/seed0                       0  models/gap_threshold/g60_tau3/seed0
g240_tau12/seed0                     0  models/gap_threshold/g240_tau12/seed0
""",
    "grids/multiagent.toml": """
sub_platoon/seed0                    0  models/multiagent/sub_platoon/seed0
sub_platoon/seed1                    1  models/multiagent/sub_platoon/seed1
whole_platoon/seed0                  0  models/multiagent/whole_platoon/seed0
whole_platoon/seed1                  1  models/multiagent/whole_platoon/seed1
sub_platoon_long/seed0               0  models/multiagent/sub_platoon_long/seed0
sub_platoon_chained/seed0            0  models/multiagent/sub_platoon_chained/seed0
sub_platoon_central/seed0            0  models/multiagent/sub_platoon_central/seed0
sub_platoon/seed2                    2  models/multiagent/sub_platoon/seed2
sub_platoon/seed3                    3  models/multiagent/sub_platoon/seed3
""",
    "grids/gap_closing.toml": """
gap_closing_accel=0.5,seed=0         0  models/gap_closing_sweep/gap_closing_accel=0.5,seed=0
gap_closing_accel=0.5,seed=1         1  models/gap_closing_sweep/gap_closing_accel=0.5,seed=1
gap_closing_accel=0.5,seed=2         2  models/gap_closing_sweep/gap_closing_accel=0.5,seed=2
gap_closing_accel=0.5,seed=3         3  models/gap_closing_sweep/gap_closing_accel=0.5,seed=3
gap_closing_accel=1.0,seed=0         0  models/gap_closing_sweep/gap_closing_accel=1.0,seed=0
gap_closing_accel=1.0,seed=1         1  models/gap_closing_sweep/gap_closing_accel=1.0,seed=1
gap_closing_accel=1.0,seed=2         2  models/gap_closing_sweep/gap_closing_accel=1.0,seed=2
gap_closing_accel=1.0,seed=3         3  models/gap_closing_sweep/gap_closing_accel=1.0,seed=3
gap_closing_accel=1.5,seed=0         0  models/gap_closing_sweep/gap_closing_accel=1.5,seed=0
gap_closing_accel=1.5,seed=1         1  models/gap_closing_sweep/gap_closing_accel=1.5,seed=1
gap_closing_accel=1.5,seed=2         2  models/gap_closing_sweep/gap_closing_accel=1.5,seed=2
gap_closing_accel=1.5,seed=3         3  models/gap_closing_sweep/gap_closing_accel=1.5,seed=3
""",
}

# Per configuration: its overrides (the fidelity evaluation's cache key holds them) and, of the old expansion,
# the settings that differ from TrainSettings' defaults (the seed aside).
EXPECTED_CONFIGS = {
    "grids/fidelity.toml": {
        "control": ({"spawn": "equilibrium"}, {"spawn": "equilibrium"}),
        "control+noplanner": ({"spawn": "equilibrium", "speed_planner": False},
                              {"spawn": "equilibrium", "speed_planner": False}),
        "spawn_authors": ({"spawn": "authors"}, {}),
        "spawn_authors+noplanner": ({"spawn": "authors", "speed_planner": False}, {"speed_planner": False}),
        "spawn_authors+idm_itsc": ({"spawn": "authors", "idm": "itsc"}, {"idm": "itsc"}),
        "spawn_authors+reward_authors": ({"spawn": "authors", "reward": "authors_itsc"}, {"reward": "authors_itsc"}),
        "spawn_authors+continuing": ({"spawn": "authors", "episode_end": "continuing"},
                                     {"episode_end": "continuing"}),
        "spawn_authors+gap_closing_1": ({"spawn": "authors", "gap_closing_accel": 1.0}, {"gap_closing_accel": 1.0}),
        "authors_itsc_full": ({"spawn": "authors", "idm": "itsc", "reward": "authors_itsc", "episode_end": "continuing",
                               "gap_closing_accel": 1.0, "failsafe_decel": -4.0, "human_accel": "authors"},
                              {"idm": "itsc", "reward": "authors_itsc", "episode_end": "continuing",
                               "gap_closing_accel": 1.0, "failsafe_decel": -4.0, "human_accel": "authors"}),
        "spawn_authors+idm_paper18": ({"spawn": "authors", "idm": "paper18"}, {"idm": "paper18"}),
    },
    "grids/acc.toml": {  # a new file: the settings that differ from the defaults
        "set_speed_planner": ({"action": "acc_set_speed_planner", "acc_time_gap": 1.1},
                              {"action": "acc_set_speed_planner"}),
        "set_speed_planner_gap": ({"action": "acc_set_speed_planner_gap"},) * 2,
        "set_speed_planner_tanh": ({"action": "acc_set_speed_planner", "acc_time_gap": 1.1, "action_mean": "tanh"},
                                   {"action": "acc_set_speed_planner", "action_mean": "tanh"}),
        "set_speed_planner_wide": ({"action": "acc_set_speed_planner", "acc_time_gap": 1.1, "action_mean": "tanh",
                                    "acc_set_speed_span": 10.0},
                                   {"action": "acc_set_speed_planner", "action_mean": "tanh",
                                    "acc_set_speed_span": 10.0}),
    },
    "grids/gap_threshold.toml": {
        "g60_tau3": ({"gap_closing_min": 60.0, "gap_closing_time": 3.0},) * 2,
        "g240_tau12": ({"gap_closing_min": 240.0, "gap_closing_time": 12.0},) * 2,
    },
    "grids/multiagent.toml": {  # a new file: the settings that differ from the defaults
        "sub_platoon": ({"agents": "multi", "n_envs": 14, "batch_size": 2940, "iterations": 2500},
                        {"agents": "multi", "n_envs": 14, "batch_size": 2940}),
        "whole_platoon": ({"agents": "multi", "n_envs": 14, "batch_size": 2940, "iterations": 2500,
                           "ma_energy_scope": "whole_platoon"},
                          {"agents": "multi", "n_envs": 14, "batch_size": 2940, "ma_energy_scope": "whole_platoon"}),
        "sub_platoon_long": ({"agents": "multi", "n_envs": 14, "batch_size": 2940, "iterations": 2500, "horizon": 300},
                             {"agents": "multi", "n_envs": 14, "batch_size": 2940, "horizon": 300}),
        "sub_platoon_chained": ({"agents": "multi", "n_envs": 14, "batch_size": 2940, "iterations": 2500,
                                 "ma_chained_episodes": 6},
                                {"agents": "multi", "n_envs": 14, "batch_size": 2940, "ma_chained_episodes": 6}),
        "sub_platoon_central": ({"agents": "multi", "n_envs": 14, "batch_size": 2940, "iterations": 2500,
                                 "ma_critic": "centralised"},
                                {"agents": "multi", "n_envs": 14, "batch_size": 2940, "ma_critic": "centralised"}),
    },
    "grids/gap_closing.toml": {
        "gap_closing_accel=0.5": ({"gap_closing_accel": 0.5},) * 2,
        "gap_closing_accel=1.0": ({"gap_closing_accel": 1.0},) * 2,
        "gap_closing_accel=1.5": ({"gap_closing_accel": 1.5}, {}),
    },
}


def test_every_committed_spec_file_is_pinned():
    assert sorted(str(p.relative_to(REPO_ROOT)) for p in (REPO_ROOT / "grids").glob("*")) == sorted(EXPECTED_TRIALS)
    assert not (REPO_ROOT / "sweeps").exists()  # converted into grids/


@pytest.mark.parametrize("name", sorted(EXPECTED_TRIALS))
def test_a_committed_file_expands_to_its_former_trials(name):
    g = load_grid(REPO_ROOT / name)
    rows = [line.split() for line in EXPECTED_TRIALS[name].strip().splitlines()]
    trials = g.trials()
    assert [(t.label, t.seed, str(t.out_dir.relative_to(REPO_ROOT))) for t in trials] == [
        (label, int(seed), folder) for label, seed, folder in rows]
    configs = EXPECTED_CONFIGS[name]
    assert [c.name for c in g.configs] == list(configs)
    for c in g.configs:
        assert c.overrides == configs[c.name][0]
    for t in trials:
        assert t.settings == TrainSettings(seed=t.seed, **configs[t.config][1]), t.label
        assert t.settings == g.config(t.config).settings(t.seed) and t.out_dir == g.config(t.config).out_dir(t.seed)


def test_the_converted_sweep_keeps_its_name_evaluation_and_results_table():
    g = load_grid(REPO_ROOT / "grids" / "gap_closing.toml")
    assert g.name == "gap_closing_sweep" and g.evaluation == {"n_vehicles": 200}  # n_steps absent: whole drives
    assert g.results == REPO_ROOT / "models" / "gap_closing_sweep" / "results"
    assert [t.axes for t in g.trials()][::4] == [{"gap_closing_accel": v} for v in (0.5, 1.0, 1.5)]


def _write(tmp_path, body: str, name: str = "g.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def test_a_product_with_shared_overrides_and_seeds(tmp_path):
    g = load_grid(_write(tmp_path, f'''name = "p"
dir = "{tmp_path}/m/{{trial}}"
seeds = [0, 3]
overrides = {{ iterations = 2 }}
[[config]]
product = {{ spawn = ["authors", "equilibrium"], gap_closing_accel = [1, 1.5] }}
[[config]]
name = "lr"
overrides = {{ speed_planner = false }}
product = {{ learning_rate = [0.001] }}
seeds = [5]
'''))
    assert [c.name for c in g.configs] == ["gap_closing_accel=1.0,spawn=authors", "gap_closing_accel=1.5,spawn=authors",
                                           "gap_closing_accel=1.0,spawn=equilibrium",
                                           "gap_closing_accel=1.5,spawn=equilibrium", "lr,learning_rate=0.001"]
    trials = g.trials()
    assert [t.label for t in trials] == ([f"{c.name}/seed{s}" for c in g.configs[:4] for s in (0, 3)]
                                         + ["lr,learning_rate=0.001/seed5"])  # first_seeds 2: both seeds first
    assert len(trials) == 9 and all(t.out_dir == tmp_path / "m" / t.label for t in trials)
    assert {t.settings.iterations for t in trials} == {2} and trials[0].settings.gap_closing_accel == 1.0
    lr = g.config("lr,learning_rate=0.001")
    assert lr.overrides == {"iterations": 2, "speed_planner": False, "learning_rate": 0.001} and lr.seeds == (5,)
    assert lr.axes == {"learning_rate": 0.001}


BAD = [
    ('[[config]]\nname = "a"\nextra = 1\n', "unknown key(s) ['extra']; allowed: name, description"),
    ('colour = "red"\n[[config]]\nname = "a"\n', "unknown top-level key(s) ['colour']; allowed:"),
    ('[[config]]\nname = "a"\n[evaluation]\nvehicles = 3\n', "unknown evaluation key(s) ['vehicles']"),
    ('[[config]]\nname = "a"\n[evaluation]\nn_vehicles = "many"\n', "evaluation 'n_vehicles' must be an integer"),
    ('[[config]]\nname = "a"\n[evaluation]\ndrives = []\n', "evaluation 'drives' must be a non-empty list"),
    ('[[config]]\nname = "a"\noverrides = { spwan = "authors" }\n', "unknown setting 'spwan'; allowed:"),
    ('overrides = { iterations = "many" }\n[[config]]\nname = "a"\n', "setting 'iterations' must be int"),
    ('[[config]]\nname = "a"\noverrides = { spawn = "nearest" }\n', "setting 'spawn' must be one of"),
    ('[[config]]\nproduct = { gap_closing_accel = ["fast"] }\n', "setting 'gap_closing_accel' must be float"),
    ('[[config]]\nproduct = { gap_closing_accel = [] }\n', "needs a non-empty list of values"),
    ('[[config]]\nname = "a"\noverrides = { batch_size = 7 }\n', "batch_size (--batch-size) 7 must divide"),
    ('[[config]]\nname = "a"\noverrides = { gap_closing_accel = -1 }\n', "gap_closing_accel (--gap-closing-accel)"),
    ('[[config]]\nname = "a"\nseeds = []\n', "'seeds' must be a non-empty list of integers >= 0"),
    ('seeds = [0, 0]\n[[config]]\nname = "a"\n', "'seeds' must be distinct"),
    ('[[config]]\nname = "a"\nseeds = [true]\n', "'seeds' must be a non-empty list"),
    ('[[config]]\nname = "a"\noverrides = { seed = 3 }\n', "give the seeds in 'seeds'"),
    ('[[config]]\nname = "a"\n[[config]]\nname = "a"\n', "configuration names repeat: ['a']"),
    ('[[config]]\nproduct = { gap_closing_accel = [1, 1.0] }\n', "configuration names repeat"),
    ('trial = "{config}"\n[[config]]\nname = "a"\n', "trial names repeat"),
    ('dir = "models/x/{config}"\n[[config]]\nname = "a"\n', "trial folders repeat"),
    ('dir = "models/{nowhere}"\n[[config]]\nname = "a"\n', "'dir' = 'models/{nowhere}': bad placeholder"),
    ('[[config]]\nname = "a"\noverrides = { idm = "itsc" }\nproduct = { idm = ["itsc"] }\n',
     "both in 'overrides' and in 'product'"),
    ('[[config]]\noverrides = { idm = "itsc" }\n', "has no name (only a config with a 'product' may go without)"),
    ('first_seeds = -1\n[[config]]\nname = "a"\n', "'first_seeds' must be an integer >= 0"),
    ('name = "a b"\n[[config]]\nname = "a"\n', "'name' must be a non-empty string without spaces"),
    ('evaluation = "none"\n[[config]]\nname = "a"\n', "'evaluation' must be a table of"),
    ('name = "empty"\n', "the file has no [[config]] entry"),
    ("[[config]\n", "not valid TOML"),
]


@pytest.mark.parametrize(("body", "words"), BAD, ids=[w[:40] for _, w in BAD])
def test_bad_spec_files_are_named_before_anything_runs(tmp_path, capsys, body, words):
    path = _write(tmp_path, body)
    with pytest.raises(SpecError) as err:
        load_grid(path)
    assert words in str(err.value) and str(path) in str(err.value)
    for main, argv in ((grid.main, ["train", str(path)]), (grid.main, ["status", str(path)]),
                       (sweep.main, [str(path)])):
        assert cli.run(main, argv) == 2
        err_lines = capsys.readouterr().err.strip().splitlines()
        assert len(err_lines) == 1 and err_lines[0].startswith("error: ") and words in err_lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]


def test_a_yaml_sweep_file_is_refused_with_the_converted_file_named(tmp_path, capsys):
    path = _write(tmp_path, "name: x\ngrid: {gap_closing_accel: [1.0]}\nseeds: [0]\n", "s.yaml")
    assert cli.run(sweep.main, [str(path)]) == 2
    assert "sweep files are TOML now" in capsys.readouterr().err
    with pytest.raises(SpecError, match=r"grids/gap_closing\.toml"):
        load_grid(path)


TINY = "iterations = 2, n_envs = 4, n_steps = 50, batch_size = 100, n_epochs = 1, speed_planner = false"


def _two_configs(tmp_path) -> Path:
    return _write(tmp_path, f'''name = "both"
dir = "{tmp_path}/m/{{trial}}"
first_seeds = 1
overrides = {{ {TINY} }}
[[config]]
name = "a"
seeds = [0, 1]
[[config]]
product = {{ gap_closing_accel = [1.0, 1.5] }}
seeds = [2, 3]
''')


def _local_runner_starts(monkeypatch, g, only=None) -> list[Path]:
    """The trial folders the local runner starts, in order (every process fails at once, so none reruns)."""
    started = []

    class FailedAtOnce:
        returncode = 1

        def __init__(self, cmd, **kw):
            started.append(Path(cmd[cmd.index("--out") + 1]))
            self.pid = 999_999_999

        def poll(self):
            return self.returncode

    monkeypatch.setattr(grid.subprocess, "Popen", FailedAtOnce)
    monkeypatch.setattr(grid.time, "sleep", lambda s: None)
    grid.train_grid(g, jobs=3, only=only)
    return started


def _ray_runner_trials(monkeypatch, g, only=None) -> list[Path]:
    """The trial folders the Ray runner hands to Ray Tune, in order (Ray itself stubbed out)."""
    given = []

    class FakeRay:
        @staticmethod
        def is_initialized():
            return True

    monkeypatch.setattr(sweep, "_import_ray", lambda: (FakeRay, None))
    monkeypatch.setattr(sweep, "_fit", lambda tune, name, todo, *a: given.extend(t.out_dir for t in todo))
    ran = sweep.train_sweep(g, cpus=2, verbose=0, only=only)
    assert [t.out_dir for t in ran] == given
    return given


@pytest.mark.parametrize("only", [None, ["a"], ["gap_closing_accel=1.5"]])
def test_both_runners_train_the_same_trials_in_the_same_order(tmp_path, monkeypatch, only):
    g = load_grid(_two_configs(tmp_path))
    expected = [t.out_dir for t in g.trials() if only is None or t.config in only]
    assert expected and (only is not None or [p.name for p in expected] == ["seed0", "seed2", "seed2", "seed1",
                                                                             "seed3", "seed3"])  # first_seeds 1
    assert _ray_runner_trials(monkeypatch, g, only) == expected
    assert _local_runner_starts(monkeypatch, g, only) == expected


def test_both_runners_skip_the_finished_trials(tmp_path, monkeypatch):
    g = load_grid(_two_configs(tmp_path))
    first = g.trials()[0]
    monkeypatch.setattr(trial_spec, "cached_model", lambda settings, out_dir, data_root=None:
                        out_dir / "model.zip" if out_dir == first.out_dir else None)
    rest = [t.out_dir for t in g.trials()[1:]]
    assert _ray_runner_trials(monkeypatch, g) == rest
    assert _local_runner_starts(monkeypatch, g) == rest
    assert [t.out_dir for t in trial_spec.pending(g)] == rest


def test_the_ray_runner_without_ray_is_one_error_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    path = _two_configs(tmp_path)
    assert cli.run(grid.main, ["train", str(path), "--runner", "ray", "--cpus", "2"]) == 2
    assert capsys.readouterr().err.strip() == f"error: {sweep.RAY_MISSING}"
    assert cli.run(grid.main, ["train", str(path), "--cpus", "2"]) == 2  # a Ray flag without the Ray runner
    assert capsys.readouterr().err.strip() == "error: --cpus: only with train --runner ray"
    assert cli.run(grid.main, ["train", str(path), "--runner", "ray", "--only", "b"]) == 2
    assert "error: --only: " in capsys.readouterr().err
    assert not (tmp_path / "m").exists()


def test_a_trial_is_its_configs_settings_and_folder(tmp_path):
    g = load_grid(_two_configs(tmp_path))
    t = g.trials()[1]
    assert t == g.config(t.config).trial(t.seed) and t.name == t.label == "gap_closing_accel=1.0/seed2"


def test_grid_train_with_the_ray_runner_and_the_sweeps_status(tmp_path, monkeypatch, capsys):
    path = _two_configs(tmp_path)
    g = load_grid(path)
    given = []
    monkeypatch.setattr(sweep, "_import_ray", lambda: (type("FakeRay", (), {"is_initialized": lambda: True}), None))
    monkeypatch.setattr(sweep, "_fit", lambda tune, name, todo, *a: given.extend(t.label for t in todo))
    assert cli.run(grid.main, ["train", str(path), "--runner", "ray", "--cpus", "2", "--only", "a"]) == 0
    assert given == ["a/seed0", "a/seed1"]
    assert "grid both: 2 trial(s) trained on Ray Tune" in capsys.readouterr().out
    for main, argv in ((sweep.main, [str(path), "--status"]), (grid.main, ["status", str(path)])):
        assert cli.run(main, argv) == 0  # folders outside the repository too
        lines = capsys.readouterr().out.splitlines()
        assert [line.split() for line in lines] == [["todo", t.label, str(t.out_dir)] for t in g.trials()]


def test_a_trial_built_by_hand_has_the_default_name(tmp_path):
    t = trial_spec.Trial("a", 3, TrainSettings(seed=3), tmp_path)
    assert t.label == "a/seed3" and t.axes == {}


def test_the_local_runner_goes_on_with_the_last_readable_grid_when_an_edit_breaks_it(monkeypatch, tmp_path, capsys):
    """The file is edited into one this version cannot read (an unknown setting) after the first start: the
    runner says so once on stderr and starts the remaining trials of the file as last read."""
    path = _two_configs(tmp_path)
    good, n_trials = path.read_text(), len(load_grid(path).trials())
    started = []

    class BreaksTheFile:
        returncode = 1

        def __init__(self, cmd, **kw):
            started.append(Path(cmd[cmd.index("--out") + 1]))
            path.write_text(good.replace('name = "a"', 'name = "a"\noverrides = { warp_drive = 9 }'))
            self.pid = 999_999_999

        def poll(self):
            return self.returncode

    monkeypatch.setattr(grid.subprocess, "Popen", BreaksTheFile)
    monkeypatch.setattr(grid.time, "sleep", lambda s: None)
    grid.train_grid(load_grid(path), jobs=1)
    assert len(started) == n_trials == 6 and len(set(started)) == 6
    err = capsys.readouterr().err
    assert err.count("unknown setting 'warp_drive'") == 1 and "going on with the grid file as last read" in err
