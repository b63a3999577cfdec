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
