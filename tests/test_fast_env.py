"""The fused numba kernel (trafficsmooth.rl.fast) against the numpy reference path of PlatoonBatch.

Whole episodes, several resets, random actions and actions that drive the AV into its failsafe (full
throttle into the leader) and its gap-closing wrapper (full braking until the gap opens past h_max), for
both spawn rules, both gap-closing accelerations and the speed planner on and off. Both paths must agree
to 1e-9 in every observation, reward, reward term and simulator state; by construction they agree bit for
bit, which the last tests check.
"""

import numpy as np
import pytest

from trafficsmooth.rl import fast
from trafficsmooth.rl.env import EnvConfig, PlatoonBatch, TrafficSmoothingVecEnv, per_env_infos
from trafficsmooth.rl.reward import REWARD_TERMS
from trafficsmooth.sim.idm import IDM_SETS, IDMParams
from trafficsmooth.sim.safety import AV_MAX_ACCEL, AV_MAX_DECEL, GapClosing, failsafe_threshold, gap_closing_threshold

pytestmark = pytest.mark.skipif(not fast.available(), reason="numba is not installed")

N_ENVS = 6
TOL = 1e-9
CASES = [
    dict(spawn="equilibrium", gap_closing=GapClosing(accel=1.5), speed_planner=True),
    dict(spawn="authors", gap_closing=GapClosing(accel=1.0), speed_planner=False, idm="itsc"),
    dict(spawn="equilibrium", gap_closing=GapClosing(accel=1.0), speed_planner=False, idm="paper18"),
    dict(spawn="authors", gap_closing=GapClosing(accel=1.5), speed_planner=True),
    # the authors' whole ITSC setup: followers bounded to [-4, 1.5] m/s^2, the failsafe braking at -4
    dict(spawn="authors", gap_closing=GapClosing(accel=1.0, failsafe_decel=-4.0), speed_planner=True, idm="itsc",
         human_accel="authors"),
    # bounds tight enough to bind on humans and on the AV alike
    dict(spawn="equilibrium", gap_closing=GapClosing(accel=1.5), speed_planner=False, human_accel="-1,0.5"),
]


def episode_actions(rng: np.random.Generator, horizon: int) -> np.ndarray:
    """Actions (horizon, N_ENVS): env 0 full throttle (failsafe), env 1 full braking (gap closing), env 2
    beyond the action bounds, the rest uniform in the bounds; every env switches at random now and then."""
    act = rng.uniform(AV_MAX_DECEL, AV_MAX_ACCEL, (horizon, N_ENVS))
    act[:, 0] = AV_MAX_ACCEL
    act[:, 1] = AV_MAX_DECEL
    act[:, 2] = rng.choice([-10.0, 10.0], horizon)
    flip = rng.random((horizon, N_ENVS)) < 0.1
    act[flip] = rng.uniform(-5.0, 5.0, flip.sum())
    return act


def assert_close(a, b, what: str) -> None:
    np.testing.assert_allclose(a, b, rtol=0.0, atol=TOL, err_msg=what)


def assert_same_state(ref: PlatoonBatch, new: PlatoonBatch, what: str) -> None:
    for f in ("x", "v", "a"):
        assert_close(getattr(ref.sim.state, f), getattr(new.sim.state, f), f"{what}: state.{f}")
    assert ref.sim.k == new.sim.k
    for f in ("cum_miles", "cum_gallons", "recent"):
        assert_close(getattr(ref, f), getattr(new, f), f"{what}: {f}")


def run_pair(config: EnvConfig, episodes: int = 2, seed: int = 5):
    """Step the reference and the fast batch side by side; yield both results of every step and the AV's
    (speed, leader speed, gap) before it."""
    ref = PlatoonBatch(N_ENVS, config, seed=seed, fast=False)
    new = PlatoonBatch(N_ENVS, config, seed=seed, fast=True)
    assert not ref.fast and new.fast
    rng = np.random.default_rng(seed)
    for ep in range(episodes):
        obs_ref, obs_new = ref.reset(), new.reset()
        assert_close(obs_ref, obs_new, f"episode {ep}: reset observation")
        for t, act in enumerate(episode_actions(rng, config.horizon)):
            before = ref._av_state()[:3]
            out_ref, out_new = ref.step(act), new.step(act)
            yield ep, t, ref, new, out_ref, out_new, before


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(str(getattr(v, "accel", v)) for v in c.values()))
def test_fast_path_matches_the_reference(case):
    config = EnvConfig(**case)
    wrappers = {"failsafe": 0, "gap_closing": 0}
    for ep, t, ref, new, (o1, r1, d1, i1), (o2, r2, d2, i2), (v, v_lead, gap) in run_pair(config):
        what = f"episode {ep}, action {t}"
        assert o1.dtype == o2.dtype == np.float32
        assert_close(o1, o2, f"{what}: observation")
        assert_close(r1, r2, f"{what}: reward")
        assert d1 == d2 and set(i1) == set(i2)
        for k in i1:
            assert_close(i1[k], i2[k], f"{what}: info {k}")
        assert_same_state(ref, new, what)
        # the wrappers that overrode the command in the first step of this action
        wrappers["failsafe"] += int(np.sum(gap <= failsafe_threshold(v, v_lead)))
        wrappers["gap_closing"] += int(np.sum(gap >= gap_closing_threshold(v)))
    assert d1 and "episode_mpg" in i1
    assert wrappers["failsafe"] > 0 and wrappers["gap_closing"] > 0, wrappers


@pytest.mark.parametrize("fast_path", [False, True])
def test_follower_bounds_and_failsafe_braking_hold_in_both_paths(fast_path):
    """Every follower's acceleration stays in human_accel's bounds, and the failsafe brakes at failsafe_decel; the
    same episode without bounds goes beyond them (so the check can fail)."""
    def accels(config):
        batch = PlatoonBatch(N_ENVS, config, seed=3, fast=fast_path)
        batch.reset()
        out, av = [], []
        for act in episode_actions(np.random.default_rng(3), config.horizon):
            v, v_lead, gap = batch._av_state()[:3]
            batch.step(act)
            out.append(batch.sim.state.a[:, 1:].copy())
            av.append((batch.sim.state.a[batch._rows, 1].copy(), gap <= failsafe_threshold(v, v_lead)))
        return np.array(out), av

    bounded, _ = accels(EnvConfig(speed_planner=False, human_accel="-1,0.5"))
    assert bounded.min() >= -1.0 - 1e-9 and bounded.max() <= 0.5 + 1e-9
    free, _ = accels(EnvConfig(speed_planner=False))
    assert free.min() < -1.0 and free.max() > 0.5
    _, av = accels(EnvConfig(speed_planner=False, gap_closing=GapClosing(failsafe_decel=-4.0)))
    fired = [(a[hit], a[~hit]) for a, hit in av if hit.any()]
    assert fired, "the failsafe never fired"
    # a failsafe step brakes at -4 unless the safe-speed bound (or the stop at 0 m/s) asks for more or allows less
    assert any(np.isclose(a, -4.0).any() for a, _ in fired)


def test_vecenv_fast_matches_reference_through_auto_reset():
    config = EnvConfig(speed_planner=False, horizon=7)
    envs = [TrafficSmoothingVecEnv(N_ENVS, config, seed=2, fast=f) for f in (False, True)]
    obs = [e.reset() for e in envs]
    np.testing.assert_array_equal(obs[0], obs[1])
    rng = np.random.default_rng(0)
    for _ in range(3 * config.horizon):
        act = rng.uniform(AV_MAX_DECEL, AV_MAX_ACCEL, (N_ENVS, 1)).astype(np.float32)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = (e.step(act) for e in envs)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a, b in zip(i1, i2, strict=True):
            assert a.keys() == b.keys()
            for k in a:
                np.testing.assert_array_equal(a[k], b[k])


def test_per_env_infos_are_python_floats_per_environment():
    info = {"energy": np.array([0.1, 0.2]), "av_gap": np.array([30.0, 40.5])}
    infos = per_env_infos(info)
    assert infos == [{"energy": 0.1, "av_gap": 30.0}, {"energy": 0.2, "av_gap": 40.5}]
    assert all(type(v) is float for d in infos for v in d.values())


def test_batched_infos_carry_the_same_step_as_per_environment_infos():
    """per_env_info=False (the trainer's mode): empty info dicts but the terminal keys, the same
    observations and rewards, and last_info holds what the per-environment dicts held."""
    config = EnvConfig(speed_planner=False, horizon=3)
    full = TrafficSmoothingVecEnv(N_ENVS, config, seed=4)
    lean = TrafficSmoothingVecEnv(N_ENVS, config, seed=4, per_env_info=False)
    np.testing.assert_array_equal(full.reset(), lean.reset())
    actions = np.random.default_rng(0).uniform(AV_MAX_DECEL, AV_MAX_ACCEL, (config.horizon, N_ENVS, 1))
    for t, act in enumerate(actions):
        o1, r1, d1, i1 = full.step(act)
        o2, r2, d2, i2 = lean.step(act)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert full.last_info.keys() == lean.last_info.keys()
        for k in full.last_info:  # reward terms, AV speed and gap, and the episode MPG at the end
            np.testing.assert_array_equal(full.last_info[k], lean.last_info[k])
        # the per-environment dicts of the default mode hold what the lean mode's batched info holds
        lean_dicts = per_env_infos(lean.last_info)
        assert [{k: v for k, v in d.items() if k in lean.last_info} for d in i1] == lean_dicts
        terminal = {"terminal_observation", "TimeLimit.truncated"}
        assert all(set(d) == (terminal if t == config.horizon - 1 else set()) for d in i2)
    assert "episode_mpg" in lean.last_info and len(lean.last_info["episode_mpg"]) == N_ENVS


def test_environment_variable_selects_the_reference_path(monkeypatch):
    config = EnvConfig(speed_planner=False)
    monkeypatch.setenv(fast.FAST_ENV_VAR, "0")
    assert not fast.enabled() and not PlatoonBatch(1, config).fast
    monkeypatch.setenv(fast.FAST_ENV_VAR, "1")
    assert fast.enabled() and PlatoonBatch(1, config).fast


@pytest.mark.parametrize("idm", ["authors", "delta2"])
def test_fast_path_is_bit_for_bit(monkeypatch, idm):
    # delta = 2 makes numpy's pow an exact square: even a kernel that computed the free-road term itself
    # would have to match here; the default set checks the production case.
    monkeypatch.setitem(IDM_SETS, "delta2", IDMParams(delta=2.0))
    config = EnvConfig(speed_planner=False, idm=idm, gap_closing=GapClosing(accel=1.0))
    for _, _, ref, new, out_ref, out_new, _ in run_pair(config, episodes=1, seed=9):
        for a, b in zip(out_ref[:2], out_new[:2], strict=True):
            np.testing.assert_array_equal(a, b)
        for k in REWARD_TERMS:
            np.testing.assert_array_equal(out_ref[3][k], out_new[3][k])
        for f in ("x", "v", "a"):
            np.testing.assert_array_equal(getattr(ref.sim.state, f), getattr(new.sim.state, f))


def test_fast_path_matches_the_reference_under_another_gap_closing_threshold():
    """h_max = max(60 m, 3 s v): both paths apply it in the wrapper, the reward band and the observation."""
    short = GapClosing(min_gap=60.0, time_gap=3.0)
    config = EnvConfig(speed_planner=False, horizon=20, gap_closing=short)
    closing = 0
    for ep, t, ref, new, (o1, r1, _, _), (o2, r2, _, _), (v, _, gap) in run_pair(config):
        assert_close(o1, o2, f"episode {ep}, action {t}: observation")
        assert_close(r1, r2, f"episode {ep}, action {t}: reward")
        assert_same_state(ref, new, f"episode {ep}, action {t}")
        np.testing.assert_allclose(o1[:, 4], np.maximum(60.0, 3.0 * ref._av_state()[0]) / 200.0, atol=1e-6)
        closing += int(np.sum((gap >= gap_closing_threshold(v, short)) & (gap < gap_closing_threshold(v))))
    assert closing > 0, "no step fell between the two thresholds: the test would not see a wrong one"


def test_set_attr_reaches_both_paths_from_the_next_reset():
    """A gap-closing threshold changed with set_attr: after the next reset both paths use it (the kernel's
    constants included), and they still agree."""
    envs = {f: TrafficSmoothingVecEnv(N_ENVS, EnvConfig(speed_planner=False, horizon=20), seed=3, fast=f)
            for f in (False, True)}
    short = GapClosing(min_gap=60.0, time_gap=3.0)
    for env in envs.values():
        env.set_attr("gap_closing", short)
        env.reset()
    assert envs[True].batch._constants[fast.C_CLOSE_MIN] == 60.0 and envs[False].batch.sim.gap_closing is short
    rng = np.random.default_rng(0)
    for act in episode_actions(rng, 20):
        outs = {}
        for f, env in envs.items():
            env.step_async(act)
            outs[f] = env.step_wait()
        assert_close(outs[False][0], outs[True][0], "observation")
        assert_close(outs[False][1], outs[True][1], "reward")


def test_set_attr_mid_episode_leaves_the_episode_under_way_alone():
    """A gap closing changed with set_attr in the middle of an episode: the rest of it keeps the old one in the
    observation's h_max and the reward on both paths (as in the wrapper and the kernel's constants), which agree."""
    envs = {f: TrafficSmoothingVecEnv(N_ENVS, EnvConfig(speed_planner=False, horizon=20), seed=3, fast=f)
            for f in (False, True)}
    for env in envs.values():
        env.reset()
    rng = np.random.default_rng(1)
    for t, act in enumerate(episode_actions(rng, 20)):
        if t == 5:
            for env in envs.values():
                env.set_attr("gap_closing", GapClosing(min_gap=60.0, time_gap=3.0))
        outs = {}
        for f, env in envs.items():
            env.step_async(act)
            outs[f] = env.step_wait()
        assert_close(outs[False][0], outs[True][0], f"action {t}: observation")
        assert_close(outs[False][1], outs[True][1], f"action {t}: reward")
        if t < 19:  # the last step's observation is the next episode's first (after the auto-reset)
            v = envs[False].batch._av_state()[0]
            np.testing.assert_allclose(outs[False][0][:, 4], np.minimum(gap_closing_threshold(v) / 200.0, 1.0),
                                       atol=1e-6)
    assert envs[False].batch.sim.gap_closing == GapClosing(min_gap=60.0, time_gap=3.0)  # from the reset on


def test_set_attr_refuses_what_it_cannot_do():
    env = TrafficSmoothingVecEnv(2, EnvConfig(speed_planner=False), seed=0)
    with pytest.raises(ValueError, match="share one config"):
        env.set_attr("gap_closing", GapClosing(min_gap=60.0), indices=[0])
    with pytest.raises(ValueError, match="make a new environment"):
        env.set_attr("n_humans", 5)
    env.set_attr("gap_closing", GapClosing(min_gap=60.0), indices=[0, 1])
    assert env.get_attr("gap_closing") == [GapClosing(min_gap=60.0)] * 2


def test_an_explicit_fast_request_that_cannot_be_met_says_so():
    with pytest.warns(RuntimeWarning, match="at most 128 followers"):
        batch = PlatoonBatch(1, EnvConfig(speed_planner=False, n_humans=fast.PAIRWISE_MAX), fast=True)
    assert not batch.fast


def test_fast_path_is_bit_for_bit_with_the_human_safe_speed_off():
    """The simulator's human_safe_speed off (pure IDM humans) reaches the kernel through its constants: both paths
    agree bit for bit, and differ from a batch with it on (the bound binds in these episodes: the setting acts)."""
    config = EnvConfig(speed_planner=False, horizon=40, n_humans=12)
    batches = [PlatoonBatch(N_ENVS, config, seed=4, fast=f) for f in (False, True, False)]
    for b in batches:
        b.reset()
    for b in batches[:2]:
        b.sim.human_safe_speed = False
        b._constants[fast.C_HUMAN_SAFE_SPEED] = 0.0
    rng = np.random.default_rng(1)
    differs = False
    for act in episode_actions(rng, config.horizon):
        outs = [b.step(act) for b in batches]
        for a, b in zip(outs[0][:2], outs[1][:2], strict=True):
            np.testing.assert_array_equal(a, b)
        for f in ("x", "v", "a"):
            np.testing.assert_array_equal(getattr(batches[0].sim.state, f), getattr(batches[1].sim.state, f))
        differs |= not np.array_equal(batches[0].sim.state.v, batches[2].sim.state.v)
    assert differs, "the safe-speed bound never bound: the test would not see the setting"


def test_a_checkpoint_from_before_the_human_safe_speed_setting_resumes_the_same():
    """An episode state saved with 14 kernel constants and a simulator without ``human_safe_speed`` (the clip
    always on then) resumes as the current code would have continued it."""
    config = EnvConfig(speed_planner=False, horizon=6)
    for fast_path in (False, True):
        batch = PlatoonBatch(N_ENVS, config, seed=2, fast=fast_path)
        batch.reset()
        state = batch.episode_state()
        old = dict(state, _constants=state["_constants"][: fast.C_HUMAN_SAFE_SPEED])
        del vars(old["sim"])["human_safe_speed"]
        act = np.full(N_ENVS, 0.5)
        expected = batch.step(act)[0]
        batch.restore_episode_state(old)
        np.testing.assert_array_equal(batch.step(act)[0], expected)
        assert batch._constants.size == fast.constants_array().size and batch.sim.human_safe_speed


def test_a_checkpoint_from_before_the_follower_bounds_resumes_the_same():
    """An episode state saved with 15 kernel constants and a simulator without ``human_accel`` (no bounds and the
    failsafe at -3 then) resumes as the current code would have continued it."""
    config = EnvConfig(speed_planner=False, horizon=6)
    for fast_path in (False, True):
        batch = PlatoonBatch(N_ENVS, config, seed=2, fast=fast_path)
        batch.reset()
        state = batch.episode_state()
        old = dict(state, _constants=state["_constants"][: fast.C_FAILSAFE_DECEL])
        del vars(old["sim"])["human_accel"]
        act = np.full(N_ENVS, 0.5)
        expected = batch.step(act)[0]
        batch.restore_episode_state(old)
        np.testing.assert_array_equal(batch.step(act)[0], expected)
        assert batch._constants.size == fast.constants_array().size and batch.sim.human_accel is None


def test_a_checkpoint_of_a_simulator_with_loose_gap_closing_settings_resumes_the_same():
    """An episode state whose simulator holds the three loose settings (``gap_closing_accel``, ``_min``, ``_time``)
    instead of one GapClosing resumes with them as one, and gives the steps the current code gives."""
    short = GapClosing(accel=1.0, min_gap=60.0, time_gap=3.0)
    config = EnvConfig(speed_planner=False, horizon=6, gap_closing=short)
    for fast_path in (False, True):
        batch = PlatoonBatch(N_ENVS, config, seed=2, fast=fast_path)
        batch.reset()
        state = batch.episode_state()
        old = dict(state)
        loose = vars(old["sim"])
        del loose["gap_closing"]
        loose.update(gap_closing_accel=1.0, gap_closing_min=60.0, gap_closing_time=3.0)
        act = np.full(N_ENVS, 0.5)
        expected = batch.step(act)
        batch.restore_episode_state(old)
        assert batch.sim.gap_closing == short and "gap_closing_min" not in vars(batch.sim)
        got = batch.step(act)
        for a, b in zip(got[:2], expected[:2], strict=True):
            np.testing.assert_array_equal(a, b)
