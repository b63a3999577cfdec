"""RL environment tests. The speed planner is switched off here (speed_planner=False feeds a constant
33 m/s target) so these tests do not depend on INRIX; test_env_planner.py covers the planner path."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from trafficsmooth.controllers.planner import DEFAULT_TARGET_SPEED
from trafficsmooth.rl.env import HORIZON, EnvConfig, TrafficSmoothingEnv, TrafficSmoothingVecEnv
from trafficsmooth.rl.observation import N_POLICY_OBS, N_VALUE_ONLY_OBS, observe_av
from trafficsmooth.rl.reward import RewardWeights, reward_terms

CFG = EnvConfig(speed_planner=False)


def test_gymnasium_check_env_passes():
    check_env(TrafficSmoothingEnv(CFG), skip_render_check=True)


def test_observation_entries_hand_computed():
    obs = observe_av(np.array([30.0]), np.array([30.0]), np.array([50.0]), np.full((1, 5), 28.0),
                     np.array([[33.0, 30.0, 20.0, 10.0]]))[0]
    expected = [30 / 40, 30 / 40, 50 / 200, 30 / 200, 180 / 200, *([28 / 40] * 5), 33 / 40, 30 / 40, 20 / 40, 10 / 40]
    np.testing.assert_allclose(obs, expected)
    huge = observe_av(np.array([0.0]), np.array([0.0]), np.array([1000.0]), np.zeros((1, 5)), np.zeros((1, 4)))
    assert huge.max() <= 1.0 and huge.min() >= -1.0


def test_reward_terms_hand_computed():
    w = RewardWeights()
    energy = np.array([[0.5, 0.7, 0.9]])
    # v = 20, v_lead = 20: h_min = 6 * (20 * 34/30 + 1 - 20) = 142/... computed: v_diff = 3.6667, h_min = 22
    terms = reward_terms(energy, np.array([1.0]), np.array([50.0]), np.array([20.0]), np.array([20.0]), w)
    assert terms["energy"][0] == pytest.approx(0.06 * 0.7)
    assert terms["accel"][0] == pytest.approx(0.02)
    assert terms["gap_band"][0] == 0.0
    assert terms["time_gap"][0] == pytest.approx(0.005 * 50 / 20)
    below = reward_terms(energy, np.array([0.0]), np.array([21.0]), np.array([20.0]), np.array([20.0]), w)
    assert below["gap_band"][0] == pytest.approx(0.6)
    slow = reward_terms(energy, np.array([0.0]), np.array([50.0]), np.array([0.5]), np.array([0.5]), w)
    assert slow["time_gap"][0] == 0.0  # v_av <= 1: no time-gap penalty


def test_vecenv_contract():
    env = TrafficSmoothingVecEnv(8, CFG, seed=3)
    obs = env.reset()
    assert obs.shape == (8, N_POLICY_OBS + N_VALUE_ONLY_OBS) and obs.dtype == np.float32
    assert env.observation_space.contains(obs[0])
    np.testing.assert_allclose(obs[:, 10:14], DEFAULT_TARGET_SPEED / 40)  # planner switched off
    for t in range(HORIZON):
        env.step_async(np.zeros((8, 1)))
        obs, rew, dones, infos = env.step_wait()
        assert rew.shape == (8,) and dones.shape == (8,) and len(infos) == 8
        if t < HORIZON - 1:
            assert not dones.any() and "terminal_observation" not in infos[0]
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False  # finite horizon: a true end, no bootstrap
        assert info["terminal_observation"].shape == obs.shape[1:]
        assert set(["energy", "accel", "gap_band", "time_gap", "episode_mpg"]) <= set(info)
    # auto-reset: the returned observation starts a new episode (time in chunk = 0)
    assert np.all(obs[:, N_POLICY_OBS] == 0.0)


def test_reward_is_minus_the_sum_of_terms():
    env = TrafficSmoothingVecEnv(4, CFG, seed=1)
    env.reset()
    _, rew, _, infos = env.step(np.full((4, 1), 0.5))
    for r, info in zip(rew, infos, strict=True):
        assert r == pytest.approx(-(info["energy"] + info["accel"] + info["gap_band"] + info["time_gap"]), rel=1e-5)


def test_seeded_vecenv_is_reproducible():
    def rollout(seed):
        env = TrafficSmoothingVecEnv(5, CFG, seed=seed)
        env.reset()
        rng = np.random.default_rng(0)
        total = np.zeros(5)
        for _ in range(2 * HORIZON):
            _, r, _, _ = env.step(rng.uniform(-3, 1.5, (5, 1)))
            total += r
        return total

    np.testing.assert_array_equal(rollout(11), rollout(11))
    assert not np.array_equal(rollout(11), rollout(12))


def test_history_holds_the_last_half_second_most_recent_first():
    # with one simulation step per action, the history is the AV speed of the previous 5 observations
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=False, action_repeat=1), seed=0)
    speeds = [env.reset()[:, 0]]
    rng = np.random.default_rng(1)
    for _ in range(8):
        obs, *_ = env.step(rng.uniform(-3, 1.5, (2, 1)))
        speeds.append(obs[:, 0])
    past = np.stack(speeds[-2:-7:-1], axis=1)
    np.testing.assert_allclose(obs[:, 5:10], past, rtol=1e-6)
    np.testing.assert_allclose(obs[:, 0], env.batch.recent[:, -1] / 40, rtol=1e-6)


def test_planner_targets_in_the_observation():
    from trafficsmooth.controllers.planner import planner_for_drive
    from trafficsmooth.rl.env import PlatoonBatch

    batch = PlatoonBatch(12, EnvConfig(speed_planner=True), seed=0)
    batch.reset()
    for _ in range(7):
        obs, *_ = batch.step(np.zeros(12))
    x = batch.sim.state.x[batch._rows, 1]
    t = (batch.starts + batch.sim.k) * 0.1
    expected = np.stack([planner_for_drive(batch.drives[d], seed=int(d)).targets(t[i], x[i:i + 1])[0]
                         for i, d in enumerate(batch.drive_idx)])
    np.testing.assert_allclose(obs[:, 10:14] * 40, expected, atol=1e-4)
    assert not np.allclose(expected, DEFAULT_TARGET_SPEED)


def test_horizon_as_time_limit_sets_truncated():
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=False, horizon=3, episode_end="time_limit"), seed=0)
    env.reset()
    for _ in range(3):
        _, _, dones, infos = env.step(np.zeros((2, 1)))
    assert dones.all() and infos[0]["TimeLimit.truncated"] is True
    single = TrafficSmoothingEnv(EnvConfig(speed_planner=False, horizon=2))
    single.reset(seed=0)
    single.step(np.zeros(1))
    assert single.step(np.zeros(1))[2:4] == (True, False)  # terminated, not truncated


def test_gymnasium_make_with_config_fields():
    import gymnasium

    import trafficsmooth

    env = gymnasium.make(trafficsmooth.ENV_ID, speed_planner=False, spawn="authors", horizon=5)
    assert env.unwrapped.batch.config.spawn == "authors" and env.unwrapped.batch.config.horizon == 5
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape
    for _ in range(5):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert terminated and not truncated and np.isfinite(reward)
