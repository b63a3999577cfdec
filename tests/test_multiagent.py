"""The multi-agent training environment (trafficsmooth.rl.multiagent, issue 23): one row per AV, several AVs per
platoon, the single-agent environment's observation and reward per agent."""

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from trafficsmooth.rl.env import EnvConfig, PlatoonBatch
from trafficsmooth.rl.multiagent import (
    MultiAgentConfig,
    MultiAgentPlatoonBatch,
    MultiAgentVecEnv,
    agent_layout,
    scope_mean,
)
from trafficsmooth.rl.observation import N_POLICY_OBS, N_VALUE_ONLY_OBS
from trafficsmooth.rl.policy import AugmentedValuePolicy
from trafficsmooth.rl.reward import RewardWeights
from trafficsmooth.sim.fuel import load_fuel_model
from trafficsmooth.sim.simulator import AV, HUMAN, LEADER

QUICK = EnvConfig(speed_planner=False)


@pytest.mark.parametrize("env", [EnvConfig(speed_planner=True), EnvConfig(speed_planner=False, action="acc_set_speed")])
def test_one_av_per_platoon_is_the_single_agent_environment(env):
    """A 25-vehicle platoon with an AV every 25 is "1 AV + 24 humans": same chunks (same generator draws), so the
    same observations, rewards, terms and mpg as PlatoonBatch over a whole episode, agent r being environment
    order[r] there."""
    multi = MultiAgentPlatoonBatch(6, MultiAgentConfig(env=env, n_vehicles=25, av_every=(25,)), seed=3)
    single = PlatoonBatch(6, env, seed=3, fast=False)
    obs_m, obs_s = multi.reset(), single.reset()
    order = single._order
    np.testing.assert_array_equal(multi.env_order, order)
    np.testing.assert_allclose(obs_m, obs_s[order], rtol=0, atol=1e-9)
    rng = np.random.default_rng(0)
    low, high = (-3.0, 1.5) if env.action == "accel" else (-1.0, 1.0)
    for _ in range(env.horizon):
        a = rng.uniform(low, high, 6)
        obs_m, rew_m, done_m, info_m = multi.step(a[order])
        obs_s, rew_s, done_s, info_s = single.step(a)
        np.testing.assert_allclose(obs_m, obs_s[order], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rew_m, rew_s[order], rtol=0, atol=1e-9)
        for k in ("energy", "accel", "gap_band", "time_gap", "av_speed", "av_gap"):
            np.testing.assert_allclose(info_m[k], info_s[k][order], rtol=0, atol=1e-9)
    assert done_m and done_s
    np.testing.assert_allclose(info_m["episode_mpg"], info_s["episode_mpg"][order], rtol=1e-12)
    np.testing.assert_allclose(info_m["platoon_mpg"], info_m["episode_mpg"], rtol=1e-12)


def _two_platoons():
    """Two hand-built platoons of 5 followers: AVs at followers 0 and 3, then at 0 and 2."""
    kind = np.array([[LEADER, AV, HUMAN, HUMAN, AV, HUMAN],
                     [LEADER, AV, HUMAN, AV, HUMAN, HUMAN]])
    v = np.array([[30.0, 25.0, 24.0, 20.0, 10.0, 5.0],
                  [20.0, 15.0, 2.0, 33.0, 30.0, 28.0]])
    a = np.array([[0.0, 1.0, -0.5, 0.2, 1.4, -2.0],
                  [0.0, -3.0, 0.3, 0.0, 0.7, 1.2]])
    return kind, v, a


def test_sub_platoon_energy_is_the_mean_over_the_av_and_the_humans_behind_it():
    kind, v, a = _two_platoons()
    layout = agent_layout(kind)
    np.testing.assert_array_equal(layout.rows, [0, 0, 1, 1])
    np.testing.assert_array_equal(layout.cols, [1, 4, 1, 3])
    np.testing.assert_array_equal(layout.counts, [3, 2, 2, 3])
    fuel = load_fuel_model()
    energy = fuel.gallons_per_hour(v[:, 1:], a[:, 1:])
    got = scope_mean(energy, layout, "sub_platoon")
    gph = fuel.gallons_per_hour
    expected = [gph(v[0, 1:4], a[0, 1:4]).mean(), gph(v[0, 4:6], a[0, 4:6]).mean(),
                gph(v[1, 1:3], a[1, 1:3]).mean(), gph(v[1, 3:6], a[1, 3:6]).mean()]
    np.testing.assert_allclose(got, expected, rtol=1e-13)
    assert len(set(np.round(got, 12))) == 4  # the scopes really differ on this state
    whole = scope_mean(energy, layout, "whole_platoon")
    np.testing.assert_allclose(whole, [gph(v[0, 1:], a[0, 1:]).mean()] * 2 + [gph(v[1, 1:], a[1, 1:]).mean()] * 2,
                               rtol=1e-13)


def test_a_platoon_whose_first_follower_is_human_is_refused():
    kind, _, _ = _two_platoons()
    kind[1, 1] = HUMAN
    with pytest.raises(ValueError, match=r"first follower.*platoon 1"):
        agent_layout(kind)


@pytest.mark.parametrize("scope", ["sub_platoon", "whole_platoon"])
def test_energy_term_of_each_agent_in_the_running_batch(scope):
    """One simulation step per action: each agent's energy term is c1 times the mean fuel rate over its scope,
    recomputed here by slicing the simulator's state after the step (AV to next AV, or the whole platoon)."""
    env = EnvConfig(speed_planner=False, action_repeat=1, horizon=5, reward=RewardWeights(c1=0.06))
    batch = MultiAgentPlatoonBatch(2, MultiAgentConfig(env=env, n_vehicles=30, av_every=(10, 15),
                                                       energy_scope=scope), seed=5)
    batch.reset()
    fuel = load_fuel_model()
    rng = np.random.default_rng(1)
    for _ in range(3):
        _, _, _, info = batch.step(rng.uniform(-3.0, 1.5, batch.n_agents))
        s = batch.sim.state
        expected = []
        for r, c in zip(batch.layout.rows, batch.layout.cols, strict=True):
            if scope == "whole_platoon":
                lo, hi = 1, s.kind.shape[1]
            else:
                behind = np.flatnonzero(s.kind[r, c + 1:] == AV)
                lo, hi = c, (c + 1 + behind[0]) if behind.size else s.kind.shape[1]
            expected.append(0.06 * fuel.gallons_per_hour(s.v[r, lo:hi], s.a[r, lo:hi]).mean())
        np.testing.assert_allclose(info["energy"], expected, rtol=1e-12)
    assert sorted(batch.layout.counts[batch.layout.rows == 0]) in ([10, 10, 10], [15, 15])


def test_whole_platoon_scope_gives_every_agent_its_platoons_mean():
    env = EnvConfig(speed_planner=False, horizon=4)
    batch = MultiAgentPlatoonBatch(4, MultiAgentConfig(env=env, n_vehicles=50, energy_scope="whole_platoon"), seed=2)
    batch.reset()
    for _ in range(env.horizon):
        _, _, done, info = batch.step(np.full(batch.n_agents, 0.5))
    assert done
    rows = batch.layout.rows
    for r in range(4):
        mine = rows == r
        assert np.ptp(info["energy"][mine]) == 0.0 and np.ptp(info["episode_mpg"][mine]) == 0.0
    np.testing.assert_allclose(info["episode_mpg"], info["platoon_mpg"], rtol=1e-12)


def test_penetrations_are_drawn_per_episode_on_equal_groups_of_platoons():
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=2), n_vehicles=100, av_every=(25, 10))
    assert cfg.n_agents(6) == 3 * 4 + 3 * 10
    batch = MultiAgentPlatoonBatch(6, cfg, seed=0)
    draws = []
    for _ in range(6):
        batch.reset()
        assert batch.sim.n_avs == batch.n_agents == 42
        assert np.bincount(batch.choice, minlength=2).tolist() == [3, 3]
        n_avs = np.bincount(batch.layout.rows, minlength=6)
        np.testing.assert_array_equal(n_avs, np.where(batch.choice == 0, 4, 10))
        draws.append(tuple(batch.choice))
    assert len(set(draws)) > 1  # reshuffled between episodes
    again = MultiAgentPlatoonBatch(6, cfg, seed=0)
    again.reset()
    assert tuple(again.choice) == draws[0]  # seeded


def test_the_start_gaps_follow_each_platoons_own_kinds():
    """The authors' spawn rule: 3 s headway behind an AV's leader, 1.1 s (at least 5 m) for a human."""
    batch = MultiAgentPlatoonBatch(2, MultiAgentConfig(env=EnvConfig(speed_planner=False), n_vehicles=30,
                                                       av_every=(10, 15)), seed=4)
    batch.reset()
    s = batch.sim.state
    v0 = s.v[:, :1]
    expected = np.maximum(v0 * np.where(s.kind[:, 1:] == AV, 3.0, 1.1), 5.0)
    np.testing.assert_allclose(s.gaps()[:, 1:], expected, rtol=1e-9)


def test_vecenv_contract_and_auto_reset():
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=3), n_vehicles=50, av_every=(25, 10))
    env = MultiAgentVecEnv(2, cfg, seed=7)
    assert env.num_envs == 2 + 5
    obs = env.reset()
    assert obs.shape == (7, N_POLICY_OBS + N_VALUE_ONLY_OBS) and obs.dtype == np.float32
    assert all(env.observation_space.contains(o) for o in obs)
    assert env.action_space.shape == (1,)
    first = env.batch.starts.copy()
    for t in range(3):
        env.step_async(np.zeros((7, 1), dtype=np.float32))
        obs, rew, dones, infos = env.step_wait()
        assert rew.shape == (7,) and rew.dtype == np.float32 and dones.shape == (7,) and len(infos) == 7
        assert obs.shape == (7, N_POLICY_OBS + N_VALUE_ONLY_OBS) and np.isfinite(rew).all()
        if t < 2:
            assert not dones.any() and "terminal_observation" not in infos[0]
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False
        assert info["terminal_observation"].shape == obs.shape[1:]
        assert {"energy", "accel", "gap_band", "time_gap", "episode_mpg", "platoon_mpg", "av_every"} <= set(info)
    assert env.batch.t_action == 0 and not np.array_equal(env.batch.starts, first)  # reset to new chunks
    np.testing.assert_allclose(obs[:, N_POLICY_OBS], 0.0)  # time in the chunk: the new episode's start
    assert env.get_attr("horizon") == [3] * 7


def test_ppo_trains_two_iterations_on_the_shared_policy():
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=5), n_vehicles=50, av_every=(25, 10))
    env = MultiAgentVecEnv(2, cfg, seed=0, per_env_info=False)
    model = PPO(AugmentedValuePolicy, env, n_steps=8, batch_size=28, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=dict(pi=[8], vf=[8]), activation_fn=th.nn.Tanh))
    model.learn(total_timesteps=2 * 8 * env.num_envs)
    assert model.num_timesteps == 2 * 8 * 7
    assert model._n_updates == 2


def test_no_collision_over_an_episode_of_random_actions():
    env = EnvConfig(speed_planner=False, action_repeat=1, horizon=500)  # every 0.1 s step seen
    batch = MultiAgentPlatoonBatch(2, MultiAgentConfig(env=env, n_vehicles=100), seed=11)
    batch.reset()
    rng = np.random.default_rng(3)
    smallest = np.inf
    for _ in range(env.horizon):
        batch.step(rng.uniform(-3.0, 1.5, batch.n_agents))
        smallest = min(smallest, batch.sim.state.gaps()[:, 1:].min())
    assert 0.0 < smallest < 1e3


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(n_vehicles=129), "n_vehicles must be in"),
    (dict(n_vehicles=0), "n_vehicles must be in"),
    (dict(av_every=()), "av_every must be"),
    (dict(av_every=(25, 0)), "av_every must be"),
    (dict(energy_scope="platoon"), "energy_scope must be one of"),
])
def test_bad_settings_are_one_error_naming_the_parameter(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MultiAgentConfig(**kwargs)


def test_platoon_count_must_split_evenly_over_the_penetrations():
    with pytest.raises(ValueError, match="n_platoons must be a positive multiple of len\\(av_every\\) = 2"):
        MultiAgentPlatoonBatch(3, MultiAgentConfig(env=QUICK))


# ---- training (issue 23, step 2): the agents=multi variant of TrainSettings ------------------------------------
def test_the_batch_resumes_mid_episode_bit_for_bit_from_its_episode_state():
    """Checkpointed after 3 of 5 actions, a fresh batch of the same config continues as the original: the same
    observations, rewards and mpg to the end of the episode and through the next reset (same chunks and
    penetrations)."""
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=5), n_vehicles=20, av_every=(10, 5))
    original = MultiAgentPlatoonBatch(4, cfg, seed=5)
    original.reset()
    rng = np.random.default_rng(1)
    actions = rng.uniform(-3.0, 1.5, (12, original.n_agents))
    for a in actions[:3]:
        original.step(a)
    state = original.episode_state()
    resumed = MultiAgentPlatoonBatch(4, cfg, seed=99)
    resumed.restore_episode_state(state)
    for a in actions[3:5]:
        got, want = resumed.step(a), original.step(a)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    assert got[2] and want[2]
    np.testing.assert_array_equal(got[3]["platoon_mpg"], want[3]["platoon_mpg"])
    np.testing.assert_array_equal(resumed.reset(), original.reset())
    np.testing.assert_array_equal(resumed.choice, original.choice)
    with pytest.raises(ValueError, match="holds settings, not state: \\['ma_config'\\]"):
        resumed.restore_episode_state({**state, "ma_config": cfg})


# 2 platoons of 10 followers, one with an AV every 5 (2 AVs), one with an AV every 10 (1 AV): 3 agents; an
# iteration is 3 x 15 = 45 steps, a checkpoint falls mid-episode (horizon 10)
MULTI = dict(agents="multi", n_envs=2, ma_n_vehicles=10, ma_av_every="5,10", n_steps=15, horizon=10, batch_size=15,
             n_epochs=1, speed_planner=False, checkpoint_every=2, iterations=4)


@pytest.fixture(scope="module")
def multi_run(tmp_path_factory):
    from trafficsmooth.rl.train import TrainSettings, train

    folder = tmp_path_factory.mktemp("multi")
    settings = TrainSettings(**MULTI)
    train(settings, folder)
    return settings, folder


def _rows(folder):
    import csv

    with open(folder / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


@pytest.mark.slow
def test_a_multi_agent_training_logs_per_agent_steps_and_records_its_settings(multi_run):
    import json

    from trafficsmooth.rl.sidecars import cached_model

    settings, folder = multi_run
    assert settings.n_rows == 3 and settings.steps_per_iteration == 45
    rows = _rows(folder)
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]
    assert [int(r["timesteps"]) for r in rows] == [45, 90, 135, 180]
    assert all(np.isfinite(float(r["platoon_mpg"])) and float(r["platoon_mpg"]) > 0 for r in rows)
    params = json.loads((folder / "model.json").read_text())["parameters"]
    assert {k: params[k] for k in MULTI} == MULTI and params["ma_energy_scope"] == "sub_platoon"
    assert cached_model(settings, folder) == folder / "model.zip"


@pytest.mark.slow
def test_a_killed_and_resumed_multi_agent_training_is_bit_identical_to_an_uninterrupted_one(multi_run, tmp_path,
                                                                                            capsys):
    from trafficsmooth.rl.policy import load_ppo
    from trafficsmooth.rl.train import train

    settings, straight = multi_run

    def stop_at_3(row):
        if row["iteration"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path, report=stop_at_3)
    assert not (tmp_path / "model.zip").exists()
    capsys.readouterr()
    train(settings, tmp_path)
    assert "resuming from iteration 2 of 4" in capsys.readouterr().err
    assert _rows(tmp_path) == _rows(straight)
    a, b = load_ppo(straight / "model.zip"), load_ppo(tmp_path / "model.zip")
    for name, tensor in a.policy.state_dict().items():
        assert th.equal(tensor, b.policy.state_dict()[name]), name


@pytest.mark.slow
def test_a_multi_agent_model_drives_the_evaluation_and_exports_to_onnx(multi_run, tmp_path):
    """An ordinary acceleration policy: ``--controller rl`` loads it from its sidecar (new keys and all), it drives
    an evaluation platoon without collision, and its ONNX export gives the torch actions."""
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.evaluation.evaluate import make_controller, simulate
    from trafficsmooth.rl import export
    from trafficsmooth.sim.simulator import Platoon

    _, folder = multi_run
    controller = make_controller("rl", str(folder / "model.zip"))
    assert controller.speed_planner is False and controller.action_type == "accel"
    run = simulate(load_drive(eval_drive(6)), Platoon.build(20, av_every=5), controller, n_steps=300)
    assert run.metrics["collisions"] == 0 and np.isfinite(run.metrics["system_mpg"])
    onnx_path = export.export_onnx(folder / "model.zip", tmp_path / "multi.onnx")
    assert export.read_metadata(onnx_path)["training_parameters"]["agents"] == "multi"
    obs = np.random.default_rng(0).uniform(-1, 1, (50, controller.n_obs)).astype(np.float32)
    np.testing.assert_allclose(export.OnnxController(onnx_path).actions(obs), controller.actions(obs), atol=1e-5,
                               rtol=0)


@pytest.mark.parametrize(("kwargs", "words"), [
    (dict(ma_n_vehicles=50), "ma_n_vehicles (--ma-n-vehicles) applies to --agents multi only; with --agents "
                             "single leave it at 100, got 50"),
    (dict(ma_energy_scope="whole_platoon"), "ma_energy_scope (--ma-energy-scope) applies to --agents multi only"),
    (dict(agents="many"), "agents (--agents) must be one of ('single', 'multi'), got 'many'"),
    (dict(agents="multi", n_envs=3), "n_envs (--n-envs) with --agents multi is the number of platoons, a multiple "
                                     "of the 2 penetrations of --ma-av-every 25,10 (each on as many platoons), got 3"),
    (dict(agents="multi", ma_av_every="25;10"), "ma_av_every (--ma-av-every) must be comma-separated integers >= 1 "
                                                "(e.g. 25,10), got '25;10'"),
    (dict(agents="multi", ma_av_every="25,0"), "ma_av_every (--ma-av-every) must be comma-separated integers"),
    (dict(agents="multi", ma_n_vehicles=129), "ma_n_vehicles (--ma-n-vehicles) must be an integer in [1, 128], "
                                              "got 129"),
    (dict(agents="multi", ma_energy_scope="platoon"), "ma_energy_scope (--ma-energy-scope) must be one of "
                                                      "('sub_platoon', 'whole_platoon'), got 'platoon'"),
    (dict(agents="multi", n_humans=10), "n_humans (--n-humans) is the single-agent platoon's"),
    (dict(agents="multi", ma_chained_episodes=0), "ma_chained_episodes (--ma-chained-episodes) must be an integer "
                                                  ">= 1, got 0"),
    (dict(ma_chained_episodes=3), "ma_chained_episodes (--ma-chained-episodes) applies to --agents multi only"),
    # 14 platoons: 7 x 4 + 7 x 10 = 98 agents, 8,820 steps per iteration, which 3,000 does not divide
    (dict(agents="multi", n_envs=14), "batch_size (--batch-size) 3000 must divide the agents of 14 platoons (98) "
                                      "* n_steps = 8820"),
])
def test_a_bad_multi_agent_setting_is_one_error_naming_its_flag(kwargs, words):
    from trafficsmooth.rl.train import SettingError, TrainSettings

    with pytest.raises(SettingError) as e:
        TrainSettings(**kwargs).validate()
    assert str(e.value).startswith(words)


def test_the_paper_scale_multi_agent_rollout_and_the_single_agent_default():
    """agents=multi with the grid's 14 platoons: 98 agents x 90 steps = 8,820 steps per iteration (the paper's
    9,000 as near as 7 agents per platoon pair allows), in minibatches of 2,940; the default is unchanged."""
    from trafficsmooth.rl.env import TrafficSmoothingVecEnv
    from trafficsmooth.rl.sidecars import LEGACY_DEFAULTS
    from trafficsmooth.rl.train import MULTI_AGENT_SETTINGS, TrainSettings, build_env

    multi = TrainSettings(agents="multi", n_envs=14, batch_size=2940)
    multi.validate()
    assert (multi.n_rows, multi.steps_per_iteration, multi.av_every) == (98, 8820, (25, 10))
    single = TrainSettings()
    assert (single.n_rows, single.steps_per_iteration) == (100, 9000)
    env = build_env(TrainSettings(n_envs=2, speed_planner=False), seed=0)
    assert type(env) is TrafficSmoothingVecEnv and env.num_envs == 2
    env = build_env(TrainSettings(**{**MULTI, "speed_planner": False}), seed=0)
    assert type(env) is MultiAgentVecEnv and env.num_envs == 3
    assert env.batch.ma_config == MultiAgentConfig(env=env.batch.config, n_vehicles=10, av_every=(5, 10))
    # a sidecar written before these settings existed reads as a single-agent run
    for k in ("agents", *MULTI_AGENT_SETTINGS):
        assert LEGACY_DEFAULTS[k] == getattr(single, k), k


def test_the_centralised_critic_sees_the_other_avs_of_the_platoon_in_rank_order():
    """critic="centralised": after the single-agent entries, each agent gets the other AVs of its platoon (speed,
    gap, leader speed, rank offset; the agent skipped, absent slots at 0); the policy's entries are unchanged."""
    from trafficsmooth.rl.multiagent import OTHER_AV_ENTRIES, other_av_entries
    from trafficsmooth.rl.observation import GAP_SCALE, SPEED_SCALE

    # two platoons: 3 AVs, then 2 AVs; 3 slots would fit 4 AVs
    kind = np.array([[LEADER, AV, HUMAN, AV, AV], [LEADER, AV, HUMAN, HUMAN, AV]])
    layout = agent_layout(kind)
    v, gap, v_lead = np.array([10.0, 20, 30, 8, 16]), np.array([40.0, 60, 80, 100, 20]), np.full(5, 12.0)
    out = other_av_entries(layout, v, gap, v_lead, 3).reshape(5, 3, len(OTHER_AV_ENTRIES))
    # agent 1 (platoon 0, rank 1): the others are ranks 0 and 2, then an empty slot
    np.testing.assert_allclose(out[1, 0], [10 / SPEED_SCALE, 40 / GAP_SCALE, 12 / SPEED_SCALE, -1 / 3])
    np.testing.assert_allclose(out[1, 1], [30 / SPEED_SCALE, 80 / GAP_SCALE, 12 / SPEED_SCALE, 1 / 3])
    np.testing.assert_array_equal(out[1, 2], 0.0)
    # agent 4 (platoon 1, rank 1): only the front AV of its own platoon, never platoon 0's
    np.testing.assert_allclose(out[4, 0], [8 / SPEED_SCALE, 100 / GAP_SCALE, 12 / SPEED_SCALE, -1 / 3])
    np.testing.assert_array_equal(out[4, 1:], 0.0)

    env = EnvConfig(speed_planner=False)
    own = MultiAgentPlatoonBatch(4, MultiAgentConfig(env=env, n_vehicles=50, av_every=(25, 10)), seed=1)
    central_config = MultiAgentConfig(env=env, n_vehicles=50, av_every=(25, 10), critic="centralised")
    central = MultiAgentPlatoonBatch(4, central_config, seed=1)
    assert central_config.other_av_slots == 4 and central_config.n_obs == env.n_obs + 4 * len(OTHER_AV_ENTRIES)
    a, b = own.reset(), central.reset()
    np.testing.assert_array_equal(b[:, : env.n_obs], a)  # the same episode, the same own entries
    vec = MultiAgentVecEnv(4, central_config, seed=1)
    assert vec.observation_space.shape == (central_config.n_obs,) and vec.reset().shape == (vec.num_envs,
                                                                                           central_config.n_obs)


def test_a_centralised_critic_trains_and_its_policy_drives_an_evaluation(tmp_path):
    from tests.helpers import compare
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.train import SettingError, TrainSettings, train

    settings = TrainSettings(agents="multi", ma_n_vehicles=50, ma_critic="centralised", iterations=1, n_envs=2,
                             n_steps=10, batch_size=70, seed=3)
    model = train(settings, tmp_path / "m")
    controller = PolicyController.load(model)
    assert controller.n_obs == settings.multi_agent_config().n_obs  # the value-only entries are left at 0
    result = compare(load_drive(eval_drive(6)), 40, 10, controller, n_steps=200)
    assert result["collisions"] == 0 and np.isfinite(result["system_mpg"])
    from trafficsmooth.rl.export import OnnxController, export_onnx

    onnx = OnnxController(export_onnx(model, tmp_path / "central.onnx"))  # the actor only: the same actions
    obs = np.random.default_rng(1).uniform(-1, 1, (16, controller.n_obs)).astype(np.float32)
    np.testing.assert_allclose(onnx.actions(obs[:, : onnx.n_obs]), controller.actions(obs), atol=1e-5)
    with pytest.raises(SettingError, match=r"ma_critic \(--ma-critic\) applies to --agents multi only"):
        TrainSettings(ma_critic="centralised").validate()
    with pytest.raises(SettingError, match="needs --augmented-value True"):
        TrainSettings(agents="multi", n_envs=14, batch_size=2940, ma_critic="centralised",
                      augmented_value=False).validate()


def test_chained_episodes_continue_the_platoon_and_start_the_accounting_over():
    """chained_episodes = 3, horizon 4: the second and third resets keep the simulator (same state, the clock at
    40 then 80 steps, the same penetrations) and start the episode's count, energy and progress reference over; the
    fourth spawns anew on a new chunk. The chunk drawn is 3 episodes long."""
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=4), n_vehicles=20, av_every=(10, 5),
                           chained_episodes=3)
    batch = MultiAgentPlatoonBatch(2, cfg, seed=0)
    batch.reset()
    sim, choice = batch.sim, batch.choice.copy()
    assert batch.sim.leader.n_steps == 3 * 40
    for episode in (1, 2):
        for _ in range(4):
            _, _, done, _ = batch.step(np.zeros(batch.n_agents))
        assert done
        x_end = sim.state.x.copy()
        obs = batch.reset()
        assert batch.sim is sim and sim.k == 40 * episode and batch.t_action == 0
        np.testing.assert_array_equal(sim.state.x, x_end)
        np.testing.assert_array_equal(batch.choice, choice)
        assert not batch.cum_miles.any() and not batch.platoon_gallons.any()
        np.testing.assert_array_equal(batch.x_start, sim.av_view()[3])
        k = sim.k
        want_span = (sim.leader.x[:, k + 40] - sim.leader.x[:, k])[batch.layout.rows]
        np.testing.assert_array_equal(batch.leader_span, want_span)
        assert obs.shape == (batch.n_agents, cfg.n_obs)
    for _ in range(4):
        batch.step(np.zeros(batch.n_agents))
    batch.reset()
    assert batch.sim is not sim and batch.sim.k == 0


def test_one_chained_episode_is_the_default_spawn_every_episode():
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=4), n_vehicles=20, av_every=(10, 5))
    batch = MultiAgentPlatoonBatch(2, cfg, seed=0)
    batch.reset()
    sim = batch.sim
    for _ in range(4):
        batch.step(np.zeros(batch.n_agents))
    batch.reset()
    assert batch.sim is not sim and batch.sim.k == 0 and batch.sim.leader.n_steps == 40
    with pytest.raises(ValueError, match="chained_episodes must be an integer >= 1, got 0"):
        MultiAgentConfig(chained_episodes=0)


def test_a_batch_restored_mid_chain_continues_the_chain():
    cfg = MultiAgentConfig(env=EnvConfig(speed_planner=False, horizon=3), n_vehicles=20, av_every=(10, 5),
                           chained_episodes=2)
    original = MultiAgentPlatoonBatch(2, cfg, seed=3)
    original.reset()
    actions = np.random.default_rng(2).uniform(-3.0, 1.5, (6, original.n_agents))
    original.step(actions[0])
    resumed = MultiAgentPlatoonBatch(2, cfg, seed=42)
    resumed.restore_episode_state(original.episode_state())
    for a in actions[1:3]:
        np.testing.assert_array_equal(resumed.step(a)[1], original.step(a)[1])
    np.testing.assert_array_equal(resumed.reset(), original.reset())  # the chained episode, not a new spawn
    assert resumed.sim.k == original.sim.k == 30
    for a in actions[3:]:
        np.testing.assert_array_equal(resumed.step(a)[1], original.step(a)[1])
