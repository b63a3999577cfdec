"""PPO speed benchmark: environment steps per second of collection alone and of the whole PPO loop.

Runs a few paper-sized iterations (100 platoons x 90 steps, minibatch 3,000, 5 epochs) and projects the
wall time of the paper's 2,500 iterations. Last line: ``bench ppo <env steps/s of the whole loop>
<projected minutes for 2,500 iterations>``. Pass ``--no-planner`` to time the ablation, ``--action`` to time a
set-speed policy through the ACC (:mod:`trafficsmooth.rl.acc_action`), ``--agents multi`` to time the multi-agent
training of ``grids/multiagent.toml`` (14 platoons of 100 followers, 98 agents x 90 steps, minibatch 2,940; steps are
then agent-steps), ``--portable`` to time portable mode (:mod:`trafficsmooth.common.portable`: the script restarts
itself with the pinned kernels).
"""

import argparse
import sys
import tempfile
import time

import numpy as np

from trafficsmooth.common import portable
from trafficsmooth.rl.acc_action import ACTION_TYPES, action_dim
from trafficsmooth.rl.train import TrainSettings, build_env, train

MULTI_AGENT = {"agents": "multi", "n_envs": 14, "batch_size": 2940}
"""grids/multiagent.toml's overrides of the paper's settings."""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--no-planner", action="store_true")
    ap.add_argument("--action", default="accel", choices=ACTION_TYPES, help="the policy's action type (default accel)")
    ap.add_argument("--agents", default="single", choices=("single", "multi"),
                    help="single (the paper's) or multi (grids/multiagent.toml's multi-agent training)")
    ap.add_argument("--portable", action="store_true", help="portable mode (pinned kernels, one thread)")
    args = ap.parse_args()
    portable.reexec_if_requested(sys.argv[1:])
    s = TrainSettings(iterations=args.iterations, speed_planner=not args.no_planner, checkpoint_every=10**6,
                      action=args.action, **(MULTI_AGENT if args.agents == "multi" else {}))

    env = build_env(s, seed=0)  # the trainer's mode
    env.reset()
    actions = np.zeros((s.n_rows, action_dim(s.action)))
    env.step(actions)  # warm-up: the first step loads (or compiles) the numba kernel
    n = 2 * s.n_steps
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(actions)
    collect = n * s.n_rows / (time.perf_counter() - t0)

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        train(s, out, portable=args.portable or None)
        wall = time.perf_counter() - t0
        # steady state from the iterations' own clock (progress.csv): the setup (planners, model, data
        # checksums) and the final save are paid once per training, not per iteration
        stamps = np.loadtxt(f"{out}/progress.csv", delimiter=",", skiprows=1, usecols=2, ndmin=1)
    per_iteration = float(np.diff(stamps).mean()) if len(stamps) > 1 else wall / args.iterations
    fixed = max(wall - args.iterations * per_iteration, 0.0)
    loop = s.steps_per_iteration / per_iteration
    projected_min = (2500 * per_iteration + fixed) / 60
    print(f"collection only: {collect:,.0f} environment steps/s ({s.n_envs} platoons, {s.n_rows} rows, agents "
          f"{s.agents}, speed planner {'on' if s.speed_planner else 'off'}, action {s.action})")
    print(f"whole PPO loop: {loop:,.0f} environment steps/s, {per_iteration:.3f} s per iteration in steady state "
          f"over {args.iterations} iterations ({wall:.1f} s with {fixed:.1f} s of setup and saving)")
    mode = "on" if portable.requested() else "off"
    print(f"projected 2,500 iterations: {projected_min:.1f} min (portable mode {mode})")
    print(f"bench ppo {loop:.0f} {projected_min:.1f}")


if __name__ == "__main__":
    main()
