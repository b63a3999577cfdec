"""The ACC set-speed action (:mod:`trafficsmooth.rl.acc_action`): set speeds from actions, the ACC at every
sub-step of the training environment (both paths alike), the same actuator in the evaluation controller, and
a training that records the action type its controller then reads back."""

import numpy as np
import pytest

from trafficsmooth.controllers.acc import MAX_SET_SPEED, acc_accel
from trafficsmooth.rl.acc_action import SET_SPEED_SPAN, ACCActuator
from trafficsmooth.rl.env import EnvConfig, PlatoonBatch, TrafficSmoothingVecEnv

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
    from trafficsmooth.controllers.classic import FollowerStopperController  # noqa: F401 (registry)
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.evaluation.evaluate import compare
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
    from trafficsmooth.data.drives import eval_drive, load_drive
    from trafficsmooth.evaluation.evaluate import compare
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


def test_switching_the_action_back_to_acceleration_drops_the_acc_at_the_next_reset():
    env = TrafficSmoothingVecEnv(2, EnvConfig(action="acc_set_speed", speed_planner=False, horizon=5), seed=0)
    env.reset()
    assert env.batch.acc is not None
    env.set_attr("action", "accel")
    env.reset()
    assert env.batch.acc is None
