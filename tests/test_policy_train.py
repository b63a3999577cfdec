import json

import numpy as np
import pytest
import torch as th

from trafficsmooth.rl.env import EnvConfig, TrafficSmoothingVecEnv
from trafficsmooth.rl.observation import N_POLICY_OBS
from trafficsmooth.rl.policy import load_ppo
from trafficsmooth.rl.sidecars import cached_model
from trafficsmooth.rl.train import TrainSettings, build_model, latest_checkpoint, train

CFG = EnvConfig(speed_planner=False)
TINY = dict(n_envs=4, n_steps=50, batch_size=100, n_epochs=1, speed_planner=False, checkpoint_every=1)


def test_action_ignores_value_only_observations():
    env = TrafficSmoothingVecEnv(2, CFG, seed=0)
    model = build_model(TrainSettings(**TINY, iterations=1), env)
    obs = th.as_tensor(env.reset())
    changed = obs.clone()
    changed[:, N_POLICY_OBS:] = th.rand_like(changed[:, N_POLICY_OBS:])
    with th.no_grad():
        a1 = model.policy._predict(obs, deterministic=True)
        a2 = model.policy._predict(changed, deterministic=True)
        v1, v2 = model.policy.predict_values(obs), model.policy.predict_values(changed)
    th.testing.assert_close(a1, a2)
    assert not th.allclose(v1, v2)
    changed_policy = obs.clone()
    changed_policy[:, 0] += 0.3
    with th.no_grad():
        assert not th.allclose(model.policy._predict(changed_policy, deterministic=True), a1)


def test_network_shapes_are_the_papers():
    env = TrafficSmoothingVecEnv(2, CFG, seed=0)
    ext = build_model(TrainSettings(**TINY, iterations=1), env).policy.mlp_extractor
    pi = [m for m in ext.policy_net if isinstance(m, th.nn.Linear)]
    vf = [m for m in ext.value_net if isinstance(m, th.nn.Linear)]
    assert [m.out_features for m in pi] == [64] * 4 and [m.out_features for m in vf] == [64] * 4
    assert pi[0].in_features == N_POLICY_OBS and vf[0].in_features == env.observation_space.shape[0]
    assert all(isinstance(m, th.nn.Tanh) for m in ext.policy_net[1::2])


def test_distribution_checks_are_off_only_inside_training():
    from trafficsmooth.rl.train import _fast_torch

    before = th.distributions.Distribution._validate_args
    with _fast_torch():
        assert th.distributions.Distribution._validate_args is False
        th.distributions.Normal(th.zeros(1), -th.ones(1))  # an invalid std passes unchecked
    assert th.distributions.Distribution._validate_args == before
    if before:
        with pytest.raises(ValueError):
            th.distributions.Normal(th.zeros(1), -th.ones(1))


def test_every_setting_is_documented_once_and_the_environment_gets_it():
    from dataclasses import fields

    from trafficsmooth.common.cli import field_docs
    from trafficsmooth.rl.env import EnvConfig, EpisodeSettings
    from trafficsmooth.rl.observation import N_POLICY_OBS
    from trafficsmooth.rl.reward import REWARD_SETS
    from trafficsmooth.sim.safety import GAP_CLOSING_PARAMS, GapClosing

    for cls in (TrainSettings, EnvConfig):
        docs = field_docs(cls)
        undocumented = [f.name for f in fields(cls) if not docs.get(f.name)]
        assert not undocumented, f"{cls.__name__} fields without a docstring: {undocumented}"
    # one declaration: the episode settings are the fields both classes inherit, and neither re-declares one
    episode = {f.name for f in fields(EpisodeSettings)}
    for cls in (TrainSettings, EnvConfig):
        assert episode <= {f.name for f in fields(cls)}
        assert not episode & set(cls.__annotations__), f"{cls.__name__} re-declares an episode setting"
    assert {f.name for f in fields(TrainSettings)} & {f.name for f in fields(EnvConfig)} == episode | {"reward"}
    # every environment setting of a run reaches its EnvConfig, whatever its value
    s = TrainSettings(n_humans=7, horizon=11, action_repeat=3, speed_planner=False, augmented_value=False,
                      episode_end="continuing", idm="itsc", spawn="equilibrium", reward="authors_itsc",
                      gap_closing_accel=1.0, gap_closing_min=60.0, gap_closing_time=3.0, action="acc_set_speed",
                      acc_time_gap=2.2, failsafe_decel=-4.0, human_accel="authors", acc_set_speed_span=8.0)
    assert all(getattr(s, k) != getattr(TrainSettings(), k) for k in episode | set(GAP_CLOSING_PARAMS)), \
        "a setting is left at its default"
    cfg = s.env_config("/some/data")
    assert {k: getattr(cfg, k) for k in episode} == {k: getattr(s, k) for k in episode}
    # the AV wrappers' four flat settings of a run (its sidecar, flags, grid keys) are one value in the environment
    assert cfg.gap_closing == s.gap_closing == GapClosing(accel=1.0, min_gap=60.0, time_gap=3.0, failsafe_decel=-4.0)
    assert not set(GAP_CLOSING_PARAMS) & {f.name for f in fields(EnvConfig)}
    assert cfg.reward == REWARD_SETS["authors_itsc"] and cfg.data_root == "/some/data"
    assert cfg.n_obs == N_POLICY_OBS < TrainSettings().env_config().n_obs


def test_a_diverged_training_stops_with_an_error(tmp_path, monkeypatch):
    """torch.distributions' checks are off inside learn(): the progress logger stops a run whose reward
    turned NaN instead of letting it train on."""
    original = TrafficSmoothingVecEnv.step_wait

    def nan_rewards(self):
        obs, reward, dones, infos = original(self)
        return obs, reward * np.float32("nan"), dones, infos

    monkeypatch.setattr(TrafficSmoothingVecEnv, "step_wait", nan_rewards)
    with pytest.raises(FloatingPointError, match="iteration 1 has reward nan"):
        train(TrainSettings(**TINY, iterations=2), tmp_path)


def test_settings_validation_names_the_parameter():
    with pytest.raises(ValueError, match=r"batch_size \(--batch-size\) 7 must divide"):
        TrainSettings(batch_size=7).validate()


@pytest.mark.slow
def test_smoke_training_checkpoints_and_resumes(tmp_path):
    s2 = TrainSettings(**TINY, iterations=2)
    train(s2, tmp_path)
    assert latest_checkpoint(tmp_path)[1] == 2
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("iteration,timesteps,wall_s,reward_per_step,penalty_energy")
    # a longer run in the same folder (allowed to replace the 2-iteration model) resumes from iteration 2
    s3 = TrainSettings(**TINY, iterations=3)
    path = train(s3, tmp_path, overwrite=True)
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3]
    record = json.loads(path.with_suffix(".json").read_text())
    assert record["resumed_from_iteration"] == 2 and record["parameters"]["iterations"] == 3
    assert set(record["data_sha256"]) and record["packages"]["stable_baselines3"] != "absent"
    assert cached_model(s3, tmp_path) == path and cached_model(s2, tmp_path) is None
    # the trained policy drives a platoon without collisions, and the CLI reports the gain
    import contextlib
    import io

    from trafficsmooth.evaluation.command import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(["--eval-index", "6", "--vehicles", "30", "--av-every", "10", "--steps", "1500", "--controller", "rl",
              "--model", str(path), "--json"])
    last = json.loads(buf.getvalue().strip().splitlines()[-1])
    assert last["collisions"] == 0 and np.isfinite(last["mpg_gain_pct"]) and "throughput_change_pct" in last


@pytest.mark.slow
@pytest.mark.parametrize("kill_after_s", [1.5, 2.5, 3.5])
def test_a_training_killed_anywhere_resumes_without_a_lost_or_repeated_iteration(tmp_path, kill_after_s):
    """SIGKILL at a moment that falls inside iterations and checkpoint writes, then the same command again."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "trafficsmooth.train", "--out", str(tmp_path), "--iterations", "12",
           "--n-envs", "4", "--n-steps", "50", "--batch-size", "100", "--n-epochs", "1", "--speed-planner", "false",
           "--checkpoint-every", "1"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(kill_after_s)
    p.send_signal(signal.SIGKILL)
    p.wait()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = (tmp_path / "progress.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, 13))
    record = json.loads((tmp_path / "model.json").read_text())
    assert record["final"]["iteration"] == 12
    assert (tmp_path / "checkpoints" / "iter_00012.zip").is_file()
    # and bit for bit what an uninterrupted run gives (every progress column but the wall time, the weights)
    straight = tmp_path / "straight"
    subprocess.run([*cmd[:4], str(straight), *cmd[5:]], capture_output=True, check=True, timeout=300)

    def without_wall(folder):
        return [r.split(",")[:2] + r.split(",")[3:] for r in (folder / "progress.csv").read_text().splitlines()]

    assert without_wall(tmp_path) == without_wall(straight)
    assert _policy_tensors(tmp_path / "model.zip") == _policy_tensors(straight / "model.zip")


def _policy_tensors(path) -> dict[str, list]:

    return {k: v.tolist() for k, v in load_ppo(path).policy.state_dict().items()}


def test_a_training_killed_after_its_last_checkpoint_still_records_the_final_iteration(tmp_path):
    """Killed between the last checkpoint and the model save: the rerun trains nothing and reports iteration N."""
    settings = TrainSettings(**TINY, iterations=2)
    train(settings, tmp_path)
    (tmp_path / "model.zip").unlink()
    (tmp_path / "model.json").unlink()
    train(settings, tmp_path)
    record = json.loads((tmp_path / "model.json").read_text())
    assert record["final"]["iteration"] == 2 and record["resumed_from_iteration"] == 2
    assert record["final"]["reward_per_step"] < 0


# ---- no command loses work (issue 19) ------------------------------------------------------------------------
FAST = dict(n_envs=4, n_steps=30, batch_size=60, n_epochs=1, speed_planner=False, checkpoint_every=2, horizon=20)


def _snapshot(folder):
    """Bytes and modification times of the finished run's files."""
    return {n: ((folder / n).read_bytes(), (folder / n).stat().st_mtime_ns)
            for n in ("model.zip", "model.json", "progress.csv")}


def _cli(args, capsys):
    from trafficsmooth.common import cli
    from trafficsmooth.rl.train import main

    code = cli.run(main, args)
    out = capsys.readouterr()
    return code, out.out, out.err


def _flags(settings: dict) -> list[str]:
    return [a for k, v in settings.items() for a in (f"--{k.replace('_', '-')}", str(v).lower())]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 3-iteration run (settings, folder); tests copy the folder before touching it."""
    folder = tmp_path_factory.mktemp("finished")
    settings = TrainSettings(**FAST, iterations=3)
    train(settings, folder)
    return settings, folder


def _copy(folder, tmp_path):
    import shutil

    shutil.copytree(folder, tmp_path / "run")
    shutil.rmtree(tmp_path / "run" / "checkpoints")  # as in a fresh clone (checkpoints/ is gitignored)
    return tmp_path / "run"


def test_a_rerun_of_a_finished_training_changes_nothing(finished, tmp_path, capsys):
    settings, folder = finished
    run = _copy(folder, tmp_path)
    before = _snapshot(run)
    code, out, _ = _cli(["--out", str(run), *_flags({**FAST, "iterations": 3})], capsys)
    assert code == 0 and "up to date" in out
    assert train(settings, run) == run / "model.zip"
    assert _snapshot(run) == before and not (run / "checkpoints").exists()


def test_a_folder_holding_a_model_of_other_settings_is_refused_naming_the_keys(finished, tmp_path, capsys):
    _, folder = finished
    run = _copy(folder, tmp_path)
    before = _snapshot(run)
    code, _, err = _cli(["--out", str(run), *_flags({**FAST, "iterations": 4, "learning_rate": 0.001})], capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: ")
    assert "iterations (3 there, 4 requested)" in err and "learning_rate" in err and "--overwrite" in err
    assert _snapshot(run) == before and sorted(p.name for p in run.iterdir()) == sorted(before)


def test_an_overwrite_replaces_the_old_model_only_when_it_has_finished(finished, tmp_path):

    from trafficsmooth.rl.sidecars import read_sidecar
    from trafficsmooth.rl.train import PROGRESS_PARTIAL

    _, folder = finished
    run = _copy(folder, tmp_path)
    before = _snapshot(run)
    other = TrainSettings(**{**FAST, "iterations": 4, "seed": 1})

    def stop_at_3(row):
        if row["iteration"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(other, run, overwrite=True, report=stop_at_3)
    assert _snapshot(run) == before  # the old model, its sidecar and its log, untouched
    assert len((run / PROGRESS_PARTIAL).read_text().splitlines()) == 1 + 3
    path = train(other, run, overwrite=True)
    record = read_sidecar(path)
    assert record["parameters"]["seed"] == 1 and record["resumed_from_iteration"] == 2
    from trafficsmooth.common.outputs import git_commit

    # the code the (resumed) run started with, beside the checkout's at the end (the same here)
    assert record["git_commit_at_start"] == record["git_commit"] == git_commit()
    assert [int(r.split(",")[0]) for r in (run / "progress.csv").read_text().splitlines()[1:]] == [1, 2, 3, 4]
    assert not (run / PROGRESS_PARTIAL).exists() and cached_model(other, run) == path
    load_ppo(path)


def test_checkpoints_of_other_settings_are_not_resumed(finished, tmp_path, capsys):
    import shutil

    _, folder = finished
    run = tmp_path / "run"
    shutil.copytree(folder / "checkpoints", run / "checkpoints")
    code, _, err = _cli(["--out", str(run), *_flags({**FAST, "iterations": 3, "seed": 5})], capsys)
    assert code == 2 and "seed (0 there, 5 requested)" in err and "--fresh" in err
    assert not (run / "model.zip").exists()


def test_a_killed_and_resumed_training_is_bit_identical_to_an_uninterrupted_one(finished, tmp_path, capsys):
    """Every tensor of the policy and the optimiser, and every progress row except the wall time."""
    import csv


    settings, straight = finished

    def stop_at_3(row):
        if row["iteration"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path, report=stop_at_3)
    assert latest_checkpoint(tmp_path)[1] == 2 and not (tmp_path / "model.zip").exists()
    capsys.readouterr()
    train(settings, tmp_path)
    assert "resuming from iteration 2 of 3" in capsys.readouterr().err

    def rows(folder):
        with open(folder / "progress.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    assert rows(tmp_path) == rows(straight)
    a, b = load_ppo(straight / "model.zip"), load_ppo(tmp_path / "model.zip")
    for name, tensor in a.policy.state_dict().items():
        assert th.equal(tensor, b.policy.state_dict()[name]), name
    opt_a, opt_b = a.policy.optimizer.state_dict()["state"], b.policy.optimizer.state_dict()["state"]
    for k in opt_a:
        for name in opt_a[k]:
            assert th.equal(th.as_tensor(opt_a[k][name]), th.as_tensor(opt_b[k][name])), (k, name)


@pytest.mark.parametrize(("flag", "value", "words"), [
    ("--checkpoint-every", "0", "checkpoint_every (--checkpoint-every) must be an integer >= 1"),
    ("--torch-threads", "0", "torch_threads (--torch-threads) must be an integer >= 1"),
    ("--learning-rate", "-1", "learning_rate (--learning-rate) must be a finite number > 0"),
    ("--learning-rate", "nan", "learning_rate (--learning-rate) must be a finite number > 0"),
    ("--seed", "-1", "seed (--seed) must be an integer >= 0"),
    ("--gap-closing-min", "inf", "gap_closing_min (--gap-closing-min) must be a finite number > 0 m"),
])
def test_a_bad_training_setting_is_one_error_naming_its_flag_and_nothing_is_written(tmp_path, capsys, flag, value,
                                                                                      words):
    code, _, err = _cli(["--out", str(tmp_path / "run"), flag, value], capsys)
    assert code == 2 and err == f"error: {words}, got {float(value) if 'rate' in flag or 'min' in flag else value}\n"
    assert not (tmp_path / "run").exists()


def _rows_without_wall(folder):
    import csv

    with open(folder / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _stop_at(iteration):
    def report(row):
        if row["iteration"] == iteration:
            raise KeyboardInterrupt
    return report


@pytest.mark.parametrize("fast", ["1", "0"], ids=["numba", "numpy"])
def test_a_resume_mid_episode_under_another_gap_closing_threshold_is_bit_identical(tmp_path, monkeypatch, fast):
    """The numba kernel's gap-closing constants are episode state: a checkpoint between two resets of a run
    with h_max = max(20 m, 1 s v) resumes with them (review finding: they fell back to 120 m and 6 s)."""
    monkeypatch.setenv("TRAFFICSMOOTH_FAST", fast)
    settings = TrainSettings(**{**FAST, "checkpoint_every": 1}, iterations=3, gap_closing_min=20.0,
                             gap_closing_time=1.0)
    train(settings, tmp_path / "straight")
    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path / "resumed", report=_stop_at(2))
    train(settings, tmp_path / "resumed")
    assert _rows_without_wall(tmp_path / "resumed") == _rows_without_wall(tmp_path / "straight")
    assert _policy_tensors(tmp_path / "resumed" / "model.zip") == _policy_tensors(tmp_path / "straight" / "model.zip")


def test_a_checkpoint_of_an_older_version_still_resumes_with_a_warning(finished, tmp_path, capsys):
    """No settings in its JSON and no random state beside it: resumed, saying it is not bit-identical."""
    import shutil

    settings, folder = finished
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(folder / "checkpoints" / "iter_00002.zip", run / "checkpoints")
    (run / "checkpoints" / "iter_00002.json").write_text(json.dumps({"iteration": 2, "timesteps": 240,
                                                                      "wall_s": 1.0}))
    rows = (folder / "progress.csv").read_text().splitlines()[:3]
    (run / "progress.csv").write_text("\n".join(rows) + "\n")  # an older version logged there
    capsys.readouterr()
    path = train(settings, run)
    err = capsys.readouterr().err
    assert "does not record its settings" in err and "not bit-identical" in err
    record = json.loads(path.with_suffix(".json").read_text())
    assert record["resumed_from_iteration"] == 2
    assert [int(r.split(",")[0]) for r in (run / "progress.csv").read_text().splitlines()[1:]] == [1, 2, 3]


def test_overwrite_of_a_model_of_the_same_settings_trains_it_again_from_the_start(finished, tmp_path, capsys):
    import shutil

    settings, folder = finished
    run = tmp_path / "run"
    shutil.copytree(folder, run)  # with its checkpoints
    path = train(settings, run, overwrite=True)
    assert json.loads(path.with_suffix(".json").read_text())["resumed_from_iteration"] is None
    assert "deleting" in capsys.readouterr().err
    assert _policy_tensors(path) == _policy_tensors(folder / "model.zip")  # the same seed gives the same model


def test_fewer_iterations_than_the_last_checkpoint_resume_from_an_earlier_one(finished, tmp_path):
    import shutil

    _, folder = finished
    run = tmp_path / "run"
    shutil.copytree(folder / "checkpoints", run / "checkpoints")  # iterations 2 and 3
    path = train(TrainSettings(**FAST, iterations=2), run)
    assert json.loads(path.with_suffix(".json").read_text())["resumed_from_iteration"] == 2


def test_an_out_folder_that_is_a_file_is_one_error(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    code, _, err = _cli(["--out", str(target), *_flags({**FAST, "iterations": 1})], capsys)
    assert code == 2 and "is a file; --out must be a folder" in err and target.read_text() == "x"


def test_grid_and_sweep_pass_overwrite_on():
    from trafficsmooth.studies import grid

    trial = grid.load_grid(grid.REPO_ROOT / "grids" / "fidelity.toml").trials()[0]
    assert "--overwrite" in grid._command(trial, None, overwrite=True)
    assert "--overwrite" not in grid._command(trial, None)
