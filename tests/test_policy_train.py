import json

import numpy as np
import pytest
import torch as th

from trafficsmooth.env import N_POLICY_OBS, EnvConfig, TrafficSmoothingVecEnv
from trafficsmooth.train import TrainSettings, build_model, cached_model, latest_checkpoint, train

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
    from trafficsmooth.train import _fast_torch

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

    from trafficsmooth.cli import field_docs
    from trafficsmooth.env import N_POLICY_OBS, REWARD_SETS, EnvConfig, EpisodeSettings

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
                      gap_closing_accel=1.0, gap_closing_min=60.0, gap_closing_time=3.0)
    assert all(getattr(s, k) != getattr(TrainSettings(), k) for k in episode), "a setting is left at its default"
    cfg = s.env_config("/some/data")
    assert {k: getattr(cfg, k) for k in episode} == {k: getattr(s, k) for k in episode}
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
    with pytest.raises(ValueError, match="batch_size 7 must divide"):
        TrainSettings(batch_size=7).validate()


@pytest.mark.slow
def test_smoke_training_checkpoints_and_resumes(tmp_path):
    s2 = TrainSettings(**TINY, iterations=2)
    train(s2, tmp_path)
    assert latest_checkpoint(tmp_path)[1] == 2
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("iteration,timesteps,wall_s,reward_per_step,penalty_energy")
    # a longer run in the same folder resumes from iteration 2 instead of starting over
    s3 = TrainSettings(**TINY, iterations=3)
    path = train(s3, tmp_path)
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3]
    record = json.loads(path.with_suffix(".json").read_text())
    assert record["resumed_from_iteration"] == 2 and record["parameters"]["iterations"] == 3
    assert set(record["data_sha256"]) and record["packages"]["stable_baselines3"] != "absent"
    assert cached_model(s3, tmp_path) == path and cached_model(s2, tmp_path) is None
    # the trained policy drives a platoon without collisions, and the CLI reports the gain
    import contextlib
    import io

    from trafficsmooth.evaluate import main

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
