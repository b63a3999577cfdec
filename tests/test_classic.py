"""The FollowerStopper and PI-with-saturation controllers (Stern et al. 2018) against hand-computed values."""

import numpy as np
import pytest

from trafficsmooth.controllers.classic import (
    FollowerStopperController,
    PISaturationController,
    follower_stopper_command,
)
from trafficsmooth.data.drives import Drive
from trafficsmooth.evaluation.evaluate import simulate
from trafficsmooth.sim.simulator import LeaderSchedule, Platoon, Simulator


def constant_drive(speed: float, seconds: float) -> Drive:
    n = round(seconds / 0.1) + 1
    t = np.arange(n) * 0.1
    v = np.full(n, speed)
    return Drive(name="constant", path=None, t=t, v=v, x=speed * t, accel=np.zeros(n), accel_reported=np.zeros(n),
                 sha256="0" * 64)


@pytest.mark.parametrize(("gap", "expected"), [(4.0, 0.0), (5.0, 10 * 0.5 / 0.75), (5.625, 12.5), (7.0, 15.0)])
def test_follower_stopper_regions_without_closing_speed(gap, expected):
    # v = v_lead = 10 m/s, U = 15 m/s: thresholds 4.5, 5.25, 6.0 m
    assert follower_stopper_command(10.0, 10.0, gap, 15.0) == pytest.approx(expected)


def test_follower_stopper_thresholds_widen_with_the_closing_speed():
    # v = 10, v_lead = 8: dx = 4.5 + 4/3, 5.25 + 2, 6 + 4; halfway between dx2 = 7.25 and dx3 = 10
    assert follower_stopper_command(10.0, 8.0, 8.625, 15.0) == pytest.approx(8.0 + 7.0 * 0.5)
    assert follower_stopper_command(10.0, 8.0, 5.8, 15.0) == 0.0
    # an opening gap (leader faster) keeps the zero-speed thresholds, and the leader speed is capped at U
    assert follower_stopper_command(10.0, 20.0, 5.625, 15.0) == pytest.approx(15.0)


def _one_av_sim(gap: float, v: float = 20.0, v_lead: float = 20.0) -> Simulator:
    drive = constant_drive(v_lead, 10.0)
    sim = Simulator(Platoon.from_spec("1 AV + 1 humans"), LeaderSchedule.from_drive(drive))
    sim.state.x[0, 1] = sim.state.x[0, 0] - 5.0 - gap
    sim.state.v[0, 1] = v
    return sim


def test_pi_first_command_by_hand():
    # U = 20 (own speed), gap 40 m > g_u: v_target = 21; dx_s = 4, alpha = 1, beta = 0.5:
    # v_cmd = 0.5 * 21 + 0.5 * 20 = 20.5, tracked in one 0.1 s step: 5 m/s^2
    sim = _one_av_sim(40.0)
    pi = PISaturationController()
    pi.reset(sim)
    assert pi.act(sim) == pytest.approx([5.0])


def test_pi_blends_to_the_leader_speed_at_small_gaps():
    # gap 3 m < dx_s = 4: alpha = 0, beta = 1: v_cmd = v_lead
    sim = _one_av_sim(3.0, v=12.0, v_lead=10.0)
    pi = PISaturationController()
    pi.reset(sim)
    assert pi.act(sim) == pytest.approx([(10.0 - 12.0) / 0.1])


def test_pi_average_covers_the_last_38_seconds():
    sim = _one_av_sim(40.0)
    pi = PISaturationController()
    pi.reset(sim)
    speeds = np.linspace(0.0, 30.0, 1000)
    for s in speeds:
        u = pi._remember(np.array([s]))
    assert u == pytest.approx([speeds[-pi.window:].mean()])
    assert pi.window == 380


@pytest.mark.parametrize("controller", [FollowerStopperController(desired_speed=25.0), PISaturationController()])
def test_classic_controllers_settle_behind_a_constant_leader(controller):
    drive = constant_drive(20.0, 400.0)
    run = simulate(drive, Platoon.build(10, av_every=5), controller)
    assert run.metrics["collisions"] == 0
    # the ring-scale gaps sit inside the highway failsafe's h_min, so the AVs chatter at its edge (one -3 m/s^2
    # step, then back): their mean speed over the last minute is the leader's, the instantaneous one not quite
    v_last_minute = run.recorder.v[run.recorder.n - 600: run.recorder.n, 1:]
    assert np.allclose(v_last_minute.mean(axis=0), 20.0, atol=0.05)
    assert run.metrics["av_failsafe_share"] > 0.0


def test_follower_stopper_needs_the_drive_for_the_planner():
    sim = _one_av_sim(40.0)
    with pytest.raises(ValueError, match="needs the drive"):
        FollowerStopperController().reset(sim)
    with pytest.raises(ValueError, match="desired_speed"):
        FollowerStopperController(desired_speed=0.0)


def test_a_policy_trained_with_the_planner_needs_the_drive_as_the_follower_stopper_does():
    """One behaviour for every controller that reads the speed planner: no drive, a ValueError saying so."""
    from trafficsmooth.controllers.planner import ConstantPlanner
    from trafficsmooth.rl.env import EnvConfig, TrafficSmoothingVecEnv
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.rl.train import TrainSettings, build_model

    settings = TrainSettings(n_envs=1, n_steps=30, batch_size=30, speed_planner=False)
    policy = build_model(settings, TrafficSmoothingVecEnv(1, EnvConfig(speed_planner=False), seed=0)).policy

    sim = _one_av_sim(40.0)
    with pytest.raises(ValueError, match=r"trained with the speed planner.*pass the drive"):
        PolicyController(policy, speed_planner=True).reset(sim)
    without = PolicyController(policy, speed_planner=False)
    without.reset(sim)
    assert isinstance(without.planner, ConstantPlanner)
