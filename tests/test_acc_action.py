"""The ACC actions (:mod:`trafficsmooth.rl.acc_action`): set speeds (around the AV's speed or the planner's target)
and gap settings from actions, the ACC at every sub-step of the training environment (both paths alike), the same
actuator in the evaluation controllers (SB3 and ONNX), and trainings that record the action type their controller
then reads back."""

import numpy as np
import pytest

from trafficsmooth.controllers.acc import MAX_SET_SPEED, TIME_GAP_SETTINGS, acc_accel
from trafficsmooth.rl.acc_action import (
    GAP_THIRDS,
    SET_SPEED_SPAN,
    ACCActuator,
    around_planner,
    batch_actions,
    chooses_gap,
    gap_setting,
)
from trafficsmooth.rl.env import EnvConfig, PlatoonBatch, TrafficSmoothingEnv, TrafficSmoothingVecEnv
from trafficsmooth.rl.observation import PLANNER_OFFSETS, SPEED_SCALE

N_ENVS = 4


def test_set_speeds_are_the_speed_plus_the_span_times_the_action():
    acc = ACCActuator(1.6)
    acc.reset(np.array([20.0, 30.0, 34.0]), np.array([50.0, 150.0, 30.0]))
    assert list(acc.gap_mode) == [True, False, True]
    assert list(acc.set_speed) == [20.0, 30.0, 34.0]
    s = acc.decide(np.array([0.0, -3.0, 1.0]), np.array([20.0, 30.0, 34.0]))
    assert list(s) == [20.0, 30.0 - SET_SPEED_SPAN, MAX_SET_SPEED]  # the action is clipped to [-1, 1]
    a = acc.accel(np.array([20.0, 30.0, 34.0]), np.array([20.0, 30.0, 34.0]), np.array([50.0, 150.0, 30.0]))
    expected, _ = acc_accel([20.0, 30.0, 34.0], [20.0, 30.0, 34.0], [50.0, 150.0, 30.0], s, 1.6,
                            [True, False, True])
    np.testing.assert_array_equal(a, expected)
    with pytest.raises(ValueError, match="acc_time_gap"):
        ACCActuator(1.0)


def test_the_span_setting_scales_the_set_speed_change_and_refuses_values_outside_its_range():
    """acc_set_speed_span = 12 m/s: u = 0.5 sets target + 6, u = -1 target - 12 (hand-computed), where the
    default 5 m/s sets target + 2.5; 0, negative, NaN and above the 35.76 m/s cap are refused, naming the setting."""
    target, v = np.array([28.0, 30.0, 20.0]), np.array([25.0, 25.0, 25.0])
    wide = ACCActuator(1.1, action="acc_set_speed_planner", span=12.0)
    wide.reset(v, np.array([50.0, 50.0, 50.0]))
    assert list(wide.decide(np.array([0.5, -1.0, 2.0]), v, target)) == [34.0, 18.0, 32.0]  # u clipped to 1
    default = ACCActuator(1.1, action="acc_set_speed_planner")
    default.reset(v, np.array([50.0, 50.0, 50.0]))
    assert default.span == SET_SPEED_SPAN == 5.0
    assert list(default.decide(np.array([0.5, -1.0, 2.0]), v, target)) == [30.5, 25.0, 25.0]
    for bad in (0.0, -1.0, float("nan"), 40.0):
        with pytest.raises(ValueError, match="acc_set_speed_span must be in"):
            ACCActuator(1.1, span=bad)
        with pytest.raises(ValueError, match="acc_set_speed_span"):
            EnvConfig(action="acc_set_speed_planner", acc_set_speed_span=bad)


def test_the_span_setting_is_refused_under_the_acceleration_action():
    from trafficsmooth.rl.train import SettingError, TrainSettings

    with pytest.raises(SettingError, match="acc_set_speed_span"):
        TrainSettings(acc_set_speed_span=8.0).validate()
    with pytest.raises(SettingError, match="acc_set_speed_span"):
        TrainSettings(action="acc_set_speed_planner", acc_set_speed_span=0.0).validate()
    TrainSettings(action="acc_set_speed_planner", acc_set_speed_span=8.0).validate()


def test_the_env_offers_the_set_speed_action_and_refuses_bad_settings():
    env = TrafficSmoothingVecEnv(2, EnvConfig(action="acc_set_speed", speed_planner=False, horizon=5), seed=0)
    assert (env.action_space.low[0], env.action_space.high[0]) == (-1.0, 1.0)
    with pytest.raises(ValueError, match="action must be one of"):
        EnvConfig(action="jerk")
    with pytest.raises(ValueError, match="acc_time_gap"):
        EnvConfig(action="acc_set_speed", acc_time_gap=3.0)


def test_zero_actions_hold_the_speed_and_the_acc_drives_every_substep():
    """u = 0 sets the set speed to the AV's speed at the decision; each 0.1 s step then follows the ACC law."""
    config = EnvConfig(action="acc_set_speed", speed_planner=False, horizon=8)
    batch = PlatoonBatch(N_ENVS, config, seed=3, fast=False)
    batch.reset()
    for _ in range(3):
        v0 = batch._av_state()[0].copy()
        batch.step(np.zeros(N_ENVS))
        np.testing.assert_array_equal(batch.acc.set_speed, v0)


def test_numpy_and_numba_paths_agree_under_the_set_speed_action():
    config = EnvConfig(action="acc_set_speed", speed_planner=False, horizon=12, acc_time_gap=2.2)
    ref = PlatoonBatch(N_ENVS, config, seed=7, fast=False)
    new = PlatoonBatch(N_ENVS, config, seed=7, fast=True)
    rng = np.random.default_rng(7)
    np.testing.assert_allclose(ref.reset(), new.reset(), atol=1e-9)
    for _ in range(config.horizon):
        act = rng.uniform(-1.5, 1.5, N_ENVS)
        o1, r1, _, _ = ref.step(act)
        o2, r2, _, _ = new.step(act)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-9)
        for f in ("x", "v", "a"):
            np.testing.assert_allclose(getattr(ref.sim.state, f), getattr(new.sim.state, f), rtol=0, atol=1e-9)


def test_a_trained_set_speed_policy_reads_its_action_type_back(tmp_path):
    from tests.helpers import compare
    from trafficsmooth.controllers.classic import FollowerStopperController  # noqa: F401 (registry)
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.sidecars import read_sidecar
    from trafficsmooth.rl.train import TrainSettings, train

    out = tmp_path / "acc"
    train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed",
                        acc_time_gap=1.6, speed_planner=False, seed=0, action_repeat=5), out)
    params = read_sidecar(out / "model.zip")["parameters"]
    assert params["action"] == "acc_set_speed" and params["acc_time_gap"] == 1.6
    controller = PolicyController.load(out / "model.zip")
    assert controller.action_type == "acc_set_speed" and controller.acc_time_gap == 1.6
    assert controller.action_repeat == 5  # the sidecar's, as in training
    m = compare(load_drive(eval_drive(6)), 20, 10, controller, n_steps=600)
    assert np.isfinite(m["mpg_gain_pct"]) and m["collisions"] == 0
    assert controller.acc is not None and np.all((controller.acc.set_speed >= 0) & (controller.acc.set_speed <= 36))


def test_an_exported_set_speed_policy_runs_through_the_same_acc(tmp_path):
    from tests.helpers import compare
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.rl.export import OnnxController, export_onnx, read_metadata
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed",
                                acc_time_gap=2.2, speed_planner=False, seed=1), tmp_path / "m")
    onnx_path = export_onnx(model, tmp_path / "policy.onnx")
    meta = read_metadata(onnx_path)
    assert meta["action_type"] == "acc_set_speed" and meta["acc_time_gap"] == 2.2
    assert meta["action"]["span_m_s"] == SET_SPEED_SPAN and meta["action"]["acc_parameters"]["speed_gain"] == 0.4
    onnx = OnnxController(onnx_path)
    assert onnx.action_type == "acc_set_speed" and onnx.acc_time_gap == 2.2
    drive = load_drive(eval_drive(5))
    a = compare(drive, 20, 10, PolicyController.load(model), n_steps=500)
    b = compare(drive, 20, 10, onnx, n_steps=500)
    assert b["system_mpg"] == pytest.approx(a["system_mpg"], rel=1e-6)


def test_a_policy_trained_with_a_wider_span_keeps_it_in_evaluation_and_in_its_export(tmp_path):
    """acc_set_speed_span = 9 m/s: the sidecar records it, the SB3 controller and the ONNX one (from the export's
    metadata) set their set speeds with it, alike."""
    from tests.helpers import compare
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.rl.export import OnnxController, export_onnx, read_metadata
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.sidecars import read_sidecar
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed_planner",
                                acc_set_speed_span=9.0, seed=4), tmp_path / "m")
    assert read_sidecar(model)["parameters"]["acc_set_speed_span"] == 9.0
    assert TrainSettings.of_model(model) == TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20,
                                                          action="acc_set_speed_planner", acc_set_speed_span=9.0,
                                                          seed=4)
    controller = PolicyController.load(model)
    assert controller.acc_set_speed_span == 9.0
    meta = read_metadata(export_onnx(model, tmp_path / "policy.onnx"))
    assert meta["action"]["span_m_s"] == 9.0
    onnx = OnnxController(tmp_path / "policy.onnx")
    assert onnx.acc_set_speed_span == 9.0
    drive = load_drive(eval_drive(5))
    a = compare(drive, 20, 10, controller, n_steps=300)
    b = compare(drive, 20, 10, onnx, n_steps=300)
    assert controller.acc is not None and onnx.acc is not None and controller.acc.span == onnx.acc.span == 9.0
    assert b["system_mpg"] == pytest.approx(a["system_mpg"], rel=1e-6)
    np.testing.assert_allclose(onnx.acc.set_speed, controller.acc.set_speed, rtol=1e-5)


def test_a_model_whose_sidecar_names_no_span_loads_with_the_default(tmp_path):
    import json

    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed_planner",
                                seed=5), tmp_path / "m")
    sidecar = model.with_suffix(".json")
    record = json.loads(sidecar.read_text())
    del record["parameters"]["acc_set_speed_span"]  # a sidecar written before the setting existed
    sidecar.write_text(json.dumps(record))
    assert PolicyController.load(model).acc_set_speed_span == SET_SPEED_SPAN
    assert TrainSettings.of_model(model).acc_set_speed_span == SET_SPEED_SPAN


def test_switching_the_action_back_to_acceleration_drops_the_acc_at_the_next_reset():
    env = TrafficSmoothingVecEnv(2, EnvConfig(action="acc_set_speed", speed_planner=False, horizon=5), seed=0)
    env.reset()
    assert env.batch.acc is not None
    env.set_attr("action", "accel")
    env.reset()
    assert env.batch.acc is None


def test_planner_set_speeds_are_the_target_plus_the_span_times_the_action():
    acc = ACCActuator(1.6, action="acc_set_speed_planner")
    v = np.array([10.0, 20.0, 30.0, 34.0, 25.0])
    acc.reset(v, np.full(5, 50.0))
    target = np.array([25.0, 30.0, 2.0, 34.0, 31.0])
    s = acc.decide(np.array([0.0, 0.5, -1.0, 1.0, -2.0]), v, target)
    # 25 + 0; 30 + 2.5; 2 - 5 -> 0; 34 + 5 -> 35.76; u = -2 clipped to -1: 31 - 5 (the AVs' own speeds play no part)
    np.testing.assert_array_equal(s, [25.0, 32.5, 0.0, MAX_SET_SPEED, 26.0])
    assert acc.time_gap == 1.6
    with pytest.raises(ValueError, match="planner's target"):
        acc.decide(np.zeros(5), v)


def test_gap_settings_are_the_thirds_of_the_action_at_their_boundaries():
    low, high = GAP_THIRDS
    u = [-1.0, np.nextafter(low, -1.0), low, 0.0, high, np.nextafter(high, 1.0), 1.0, -7.0, 7.0]
    np.testing.assert_array_equal(gap_setting(u), [1.1, 1.1, 1.6, 1.6, 1.6, 2.2, 2.2, 1.1, 2.2])
    acc = ACCActuator(1.1, action="acc_set_speed_gap")
    v, v_lead, gap = np.array([20.0, 30.0, 25.0]), np.array([21.0, 29.0, 25.0]), np.array([40.0, 45.0, 60.0])
    acc.reset(v, gap)
    s = acc.decide(np.array([[0.2, -0.9], [-0.4, 0.0], [3.0, 0.9]]), v)
    np.testing.assert_array_equal(s, [21.0, 28.0, 30.0])  # the set speed as acc_set_speed's: v + 5 u
    np.testing.assert_array_equal(acc.time_gap, [1.1, 1.6, 2.2])
    expected, _ = acc_accel(v, v_lead, gap, s, np.array([1.1, 1.6, 2.2]), [True, True, True])
    np.testing.assert_array_equal(acc.accel(v, v_lead, gap), expected)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        acc.decide(np.zeros(3), v)


def test_the_planner_gap_action_sets_both_around_the_planners_target():
    acc = ACCActuator(1.1, action="acc_set_speed_planner_gap")
    v = np.array([20.0, 30.0, 25.0])
    acc.reset(v, np.full(3, 50.0))
    s = acc.decide(np.array([[0.2, -0.9], [-0.4, 0.0], [3.0, 0.9]]), v, np.array([28.0, 10.0, 33.0]))
    np.testing.assert_array_equal(s, [29.0, 8.0, MAX_SET_SPEED])  # target + 5 u; 33 + 5 -> 35.76
    np.testing.assert_array_equal(acc.time_gap, [1.1, 1.6, 2.2])
    assert around_planner("acc_set_speed_planner_gap") and chooses_gap("acc_set_speed_planner_gap")
    assert not around_planner("acc_set_speed_gap") and not chooses_gap("acc_set_speed_planner")
    with pytest.raises(ValueError, match="planner's target"):
        acc.decide(np.zeros((3, 2)), v)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        acc.decide(np.zeros(3), v, np.full(3, 20.0))


@pytest.mark.parametrize("action", ["acc_set_speed_planner", "acc_set_speed_planner_gap"])
def test_the_numba_acc_step_gives_the_reference_floats(action):
    """Random states around every branch (the mode thresholds 100 and 120 m exactly, the regulation band, negative
    gap errors, the clip): the kernel's accelerations and modes equal the numpy reference's bit for bit."""
    rng = np.random.default_rng(3)
    n = 400
    ref, fast = ACCActuator(1.6, action=action), ACCActuator(1.6, action=action, fast=True)
    assert fast.fast
    v = rng.uniform(0.0, 35.0, n)
    gap = np.r_[rng.uniform(-1.0, 200.0, n - 4), [100.0, 120.0, 0.0, 110.0]]
    u = rng.uniform(-1.2, 1.2, (n, 2)) if chooses_gap(action) else rng.uniform(-1.2, 1.2, n)
    for a in (ref, fast):
        a.reset(v, gap)
        a.decide(u, v, v + 1.0)
    for k in range(6):
        v_lead = v + rng.normal(0.0, 0.3, n) * rng.integers(0, 2, n)  # half at the leader's speed: |dv| < 0.1
        g = np.where(rng.random(n) < 0.2, 1.1 * v + rng.normal(0, 0.1, n), gap + 20.0 * k * rng.normal(size=n))
        np.testing.assert_array_equal(fast.accel(v, v_lead, g), ref.accel(v, v_lead, g))
        np.testing.assert_array_equal(fast.gap_mode, ref.gap_mode)
    assert ref.gap_mode.any() and not ref.gap_mode.all()


def test_batched_actions_are_shaped_per_action_type_and_refuse_wrong_counts():
    assert batch_actions(np.zeros((4, 1)), 4, "acc_set_speed_planner").shape == (4,)
    assert batch_actions(np.zeros((4, 2)), 4, "acc_set_speed_gap").shape == (4, 2)
    with pytest.raises(ValueError, match="expected 8 \\(2 per environment\\)"):
        batch_actions(np.zeros(4), 4, "acc_set_speed_gap")
    with pytest.raises(ValueError, match=r"not finite: \[ 0. nan\] for agent 2"):
        batch_actions(np.array([[0, 0], [0, 0], [0, np.nan]]), 3, "acc_set_speed_gap", row="agent")


def test_the_env_offers_two_actions_under_the_gap_setting_action():
    env = TrafficSmoothingVecEnv(2, EnvConfig(action="acc_set_speed_gap", speed_planner=False, horizon=5), seed=0)
    assert env.action_space.shape == (2,) and (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    env.reset()
    env.step_async(np.array([[0.0, -1.0], [0.0, 1.0]], dtype=np.float32))
    env.step_wait()
    np.testing.assert_array_equal(env.batch.acc.time_gap, [1.1, 2.2])  # environment order
    with pytest.raises(ValueError, match="make a new environment"):
        env.set_attr("action", "acc_set_speed")
    single = TrafficSmoothingEnv(EnvConfig(action="acc_set_speed_gap", speed_planner=False, horizon=3))
    assert single.action_space.shape == (2,)
    single.reset(seed=1)
    single.step(np.array([0.5, 0.0]))
    assert single.batch.acc.time_gap.tolist() == [1.6]


def test_zero_planner_actions_drive_at_the_observed_planner_target():
    """u = 0 sets the set speed to the planner's target at the AV: the observation's first planner entry."""
    config = EnvConfig(action="acc_set_speed_planner", speed_planner=True, horizon=6)
    batch = PlatoonBatch(N_ENVS, config, seed=5, fast=False)
    obs = batch.reset()
    column = 5 + 5  # the planner target at the AV (rl.observation's table)
    assert PLANNER_OFFSETS[0] == 0
    for _ in range(3):
        v = batch._av_state()[0].copy()
        target = obs[:, column].astype(float) * SPEED_SCALE
        obs, *_ = batch.step(np.zeros(N_ENVS))
        np.testing.assert_allclose(batch.acc.set_speed, target, rtol=0, atol=1e-5)  # float32 observation
        assert not np.allclose(batch.acc.set_speed, v, atol=0.5)  # not the AV's own speed (acc_set_speed's base)


@pytest.mark.parametrize(("action", "planner", "dim"), [("acc_set_speed_planner", True, 1),
                                                         ("acc_set_speed_gap", False, 2),
                                                         ("acc_set_speed_planner_gap", True, 2)])
def test_numpy_and_numba_paths_agree_under_the_new_acc_actions(action, planner, dim):
    config = EnvConfig(action=action, speed_planner=planner, horizon=12, acc_time_gap=1.6)
    ref = PlatoonBatch(N_ENVS, config, seed=11, fast=False)
    new = PlatoonBatch(N_ENVS, config, seed=11, fast=True)
    assert new.fast
    rng = np.random.default_rng(11)
    np.testing.assert_allclose(ref.reset(), new.reset(), atol=1e-9)
    for _ in range(config.horizon):
        act = rng.uniform(-1.5, 1.5, (N_ENVS, dim))
        o1, r1, _, _ = ref.step(act)
        o2, r2, _, _ = new.step(act)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(ref.acc.set_speed, new.acc.set_speed)
        np.testing.assert_array_equal(ref.acc.time_gap, new.acc.time_gap)
        for f in ("x", "v", "a"):
            np.testing.assert_allclose(getattr(ref.sim.state, f), getattr(new.sim.state, f), rtol=0, atol=1e-9)
    if dim == 2:  # the draws cover all three settings, which the ACC then used
        assert set(np.unique(ref.acc.time_gap)) <= set(TIME_GAP_SETTINGS) and np.unique(ref.acc.time_gap).size > 1


def test_the_multiagent_env_takes_the_new_acc_actions():
    from trafficsmooth.rl.multiagent import MultiAgentConfig, MultiAgentPlatoonBatch

    for action, dim, u in (("acc_set_speed_planner", 1, -0.3), ("acc_set_speed_gap", 2, 0.9)):
        env = EnvConfig(action=action, speed_planner=False, horizon=3)
        batch = MultiAgentPlatoonBatch(2, MultiAgentConfig(env=env, n_vehicles=25, av_every=(5,)), seed=0)
        batch.reset()
        batch.step(np.full((batch.n_agents, dim), u))
        assert batch.acc is not None and batch.acc.set_speed.shape == (batch.n_agents,)
        if dim == 1:  # 33 m/s, the constant target without the planner, - 5 * 0.3
            np.testing.assert_allclose(batch.acc.set_speed, 31.5)
        else:
            np.testing.assert_array_equal(batch.acc.time_gap, np.full(batch.n_agents, 2.2))


@pytest.mark.parametrize(("action", "planner"), [("acc_set_speed_planner", True), ("acc_set_speed_gap", False),
                                                 ("acc_set_speed_planner_gap", True)])
def test_a_tiny_training_of_each_new_action_evaluates_and_exports(tmp_path, action, planner):
    """Two PPO iterations train; the SB3 controller reads the action type back and drives 300 steps; the ONNX
    export says what its output is and drives the same run."""
    from tests.helpers import compare
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.rl.export import OnnxController, export_onnx, read_metadata
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.sidecars import read_sidecar
    from trafficsmooth.rl.train import TrainSettings, train

    out = tmp_path / "m"
    model = train(TrainSettings(iterations=2, n_envs=4, n_steps=10, batch_size=20, action=action, acc_time_gap=1.6,
                                speed_planner=planner, seed=2), out)
    assert read_sidecar(model)["parameters"]["action"] == action
    controller = PolicyController.load(model)
    assert controller.action_type == action
    drive = load_drive(eval_drive(5))
    a = compare(drive, 20, 5, controller, n_steps=300)
    assert np.isfinite(a["system_mpg"]) and a["collisions"] == 0
    assert controller.acc is not None and controller.acc.action == action
    assert np.all((controller.acc.set_speed >= 0) & (controller.acc.set_speed <= MAX_SET_SPEED))
    onnx_path = export_onnx(model, tmp_path / "policy.onnx")
    meta = read_metadata(onnx_path)
    assert meta["action_type"] == action and meta["action"]["span_m_s"] == SET_SPEED_SPAN
    onnx = OnnxController(onnx_path)
    assert onnx.action_type == action
    b = compare(drive, 20, 5, onnx, n_steps=300)
    assert b["system_mpg"] == pytest.approx(a["system_mpg"], rel=1e-6)
    np.testing.assert_allclose(onnx.acc.set_speed, controller.acc.set_speed, rtol=1e-5)
    if chooses_gap(action):
        assert meta["action"]["shape"] == [2] and meta["action"]["gap_settings_s"] == list(TIME_GAP_SETTINGS)
        np.testing.assert_array_equal(onnx.acc.time_gap, controller.acc.time_gap)
        assert set(np.unique(controller.acc.time_gap)) <= set(TIME_GAP_SETTINGS)
        with pytest.raises(ValueError, match=r"Box shape \(1,\)"):
            PolicyController.load(model, action="acc_set_speed")
    else:
        assert meta["action"]["shape"] == [1]
    assert ("planner's target" in meta["action"]["entry"]) == around_planner(action)


def test_a_checkpointed_actuator_of_before_the_other_acc_actions_resumes_as_acc_set_speed():
    config = EnvConfig(action="acc_set_speed", speed_planner=False, horizon=4)
    batch = PlatoonBatch(2, config, seed=0, fast=False)
    batch.reset()
    state = batch.episode_state()
    del vars(state["acc"])["action"]  # what an older checkpoint's actuator holds
    batch.restore_episode_state(state)
    v = batch._av_state()[0].copy()
    batch.step(np.full(2, 0.2))
    np.testing.assert_allclose(batch.acc.set_speed, v + 0.2 * SET_SPEED_SPAN)


def test_a_tanh_mean_policy_keeps_its_deterministic_action_inside_the_range_and_exports(tmp_path):
    """--action-mean tanh: the mean passes through a tanh, so a policy whose linear head would put its mean far
    beyond [-1, 1] gives a deterministic action strictly inside; the model saves, loads and exports with it, and
    the ONNX output is the torch one."""
    import torch as th

    from trafficsmooth.rl.export import export_onnx
    from trafficsmooth.rl.policy import PolicyController, load_ppo
    from trafficsmooth.rl.sidecars import read_sidecar
    from trafficsmooth.rl.train import TrainSettings, train

    model = train(TrainSettings(iterations=1, n_envs=4, n_steps=10, batch_size=20, action="acc_set_speed_planner",
                                action_mean="tanh", seed=1), tmp_path / "m")
    assert read_sidecar(model)["parameters"]["action_mean"] == "tanh"
    ppo = load_ppo(model)
    head = ppo.policy.action_net
    assert isinstance(head[-1], th.nn.Tanh)
    with th.no_grad():
        head[0].bias.fill_(5.0)  # a linear mean would be about 5: tanh(5) = 0.99991
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, (64, ppo.observation_space.shape[0])).astype(np.float32)
    actions, _ = ppo.predict(obs, deterministic=True)
    assert np.all((actions > 0.99) & (actions < 1.0))
    ppo.save(tmp_path / "edited.zip")
    (tmp_path / "edited.json").write_text((tmp_path / "m" / "model.json").read_text())
    controller = PolicyController.load(tmp_path / "edited.zip")
    np.testing.assert_allclose(controller.actions(obs), actions.reshape(controller.actions(obs).shape), atol=1e-6)
    from trafficsmooth.rl.export import OnnxController

    onnx = OnnxController(export_onnx(tmp_path / "edited.zip", tmp_path / "policy.onnx"))
    np.testing.assert_allclose(onnx.actions(obs), controller.actions(obs), atol=1e-5)


def test_a_tanh_mean_is_refused_for_the_acceleration_action():
    from trafficsmooth.rl.train import SettingError, TrainSettings

    with pytest.raises(SettingError, match=r"action_mean \(--action-mean\) tanh squashes"):
        TrainSettings(action_mean="tanh").validate()
    with pytest.raises(SettingError, match="must be one of"):
        TrainSettings(action="acc_set_speed_planner", action_mean="beta").validate()
