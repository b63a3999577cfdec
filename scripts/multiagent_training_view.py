"""What each AV of a multi-agent training platoon sees: the std of its leader's speed over training episodes, by the
AV's rank in its platoon (1 = the first behind the trajectory leader), for each penetration of the training.

A policy learns to act behind other AVs only if the AVs further back meet waves in training. The std is taken over
consecutive windows of ``--window`` actions (default 50) and averaged, so that episodes of other lengths
(``--horizon``) compare on one time scale. The episodes of
``grids/multiagent.toml`` are 50 s chunks (the paper's horizon) started at the spawn rule's gaps, so a wave has
little time to travel down the platoon; ``--chained-episodes k`` shows what k episodes per spawn (the setting
``ma_chained_episodes``) would give them. Runs a trained model (deterministic actions) on fresh training episodes.
Last line: ``view <av_every>:<rank>:<std m/s> ...``.

    python scripts/multiagent_training_view.py models/multiagent/sub_platoon/seed1/model.zip --episodes 6
"""

import argparse
import sys
from dataclasses import replace

import numpy as np

from trafficsmooth.rl.multiagent import MultiAgentPlatoonBatch
from trafficsmooth.rl.policy import load_ppo
from trafficsmooth.rl.train import TrainSettings


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a multi-agent model.zip (its sidecar gives the training settings)")
    ap.add_argument("--episodes", type=int, default=6, help="training episodes to run (default 6)")
    ap.add_argument("--seed", type=int, default=7, help="seed of the episodes' chunks and penetrations (default 7)")
    ap.add_argument("--horizon", type=int, default=None,
                    help="episodes of this many actions instead of the model's training horizon (what longer "
                         "episodes would show its AVs)")
    ap.add_argument("--chained-episodes", type=int, default=None,
                    help="chain this many episodes per spawn instead of the model's ma_chained_episodes (what chained "
                         "episodes would show its AVs; the std is then averaged over every episode of each chain)")
    ap.add_argument("--window", type=int, default=50,
                    help="the std is taken over consecutive windows of this many actions and averaged (default 50, "
                         "the paper's horizon: longer episodes are then compared on the same time scale)")
    args = ap.parse_args()
    settings = TrainSettings.of_model(args.model)
    if settings.agents != "multi":
        print(f"error: {args.model}: not a multi-agent model (its sidecar says agents={settings.agents!r})",
              file=sys.stderr)
        return 2
    if args.horizon is not None:
        settings = replace(settings, horizon=args.horizon)
    if args.chained_episodes is not None:
        settings = replace(settings, ma_chained_episodes=args.chained_episodes)
    if args.window < 1 or args.episodes < 1:
        print(f"error: --window and --episodes must be integers >= 1, got {args.window} and {args.episodes}",
              file=sys.stderr)
        return 2
    try:
        settings.validate()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    config = settings.multi_agent_config()
    ppo = load_ppo(args.model)
    batch = MultiAgentPlatoonBatch(settings.n_envs, config, seed=args.seed)
    stds: dict[tuple[int, int], list[float]] = {}
    for _ in range(args.episodes):
        obs = batch.reset()
        rows, cols = batch.layout.rows.copy(), batch.layout.cols.copy()
        leader_speeds = []
        for _ in range(config.env.horizon):
            actions, _ = ppo.predict(obs, deterministic=True)
            obs, _, _, _ = batch.step(actions)
            leader_speeds.append(batch.sim.av_view()[1].copy())
        every = np.array([config.av_every[batch.choice[r]] for r in rows])
        rank = (cols - 1) // every + 1
        speeds = np.array(leader_speeds)  # (horizon, n_agents)
        n_windows = max(len(speeds) // args.window, 1)
        per_window = np.stack([w.std(axis=0) for w in np.array_split(speeds[: n_windows * args.window], n_windows)])
        for k, r, s in zip(every, rank, per_window.mean(axis=0), strict=True):
            stds.setdefault((int(k), int(r)), []).append(float(s))
    cells = []
    for k in sorted({k for k, _ in stds}):
        ranks = sorted(r for kk, r in stds if kk == k)
        print(f"AV every {k} ({100 / k:.0f} %), episodes of {config.env.horizon} actions of "
              f"{config.env.action_repeat * 0.1:.0f} s, {config.chained_episodes} per spawn: the leader's speed std "
              f"(m/s) over {args.window}-action "
              "windows, by AV rank: "
              + " ".join(f"{r}: {np.mean(stds[(k, r)]):.2f}" for r in ranks))
        cells += [f"{k}:{r}:{np.mean(stds[(k, r)]):.2f}" for r in ranks]
    print("view " + " ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
