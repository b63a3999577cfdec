"""Environment speed: ``PlatoonBatch.step`` with the fused numba kernel against the numpy reference path.

Steps the training batch (100 platoons, paper settings, speed planner on unless ``--no-planner``) with
random actions, both paths interleaved in rounds so that a busy machine slows both alike. Last line:
``bench env <reference steps/s> <fast steps/s> <speed-up>`` (environment steps: platoon-actions).
"""

import argparse
import time

import numpy as np

from trafficsmooth.rl.env import PlatoonBatch
from trafficsmooth.rl.train import TrainSettings


def time_steps(batch: PlatoonBatch, actions: np.ndarray) -> float:
    """Seconds for ``len(actions)`` batch steps (resetting at each episode end)."""
    t0 = time.perf_counter()
    for act in actions:
        if batch.step(act)[2]:
            batch.reset()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=90, help="batch steps per path and round")
    ap.add_argument("--no-planner", action="store_true")
    args = ap.parse_args()
    s = TrainSettings(speed_planner=not args.no_planner)
    batches = {name: PlatoonBatch(s.n_envs, s.env_config(), seed=0, fast=fast)
               for name, fast in (("reference", False), ("fast", True))}
    rng = np.random.default_rng(0)
    actions = rng.uniform(-3.0, 1.5, (args.steps, s.n_envs))
    for b in batches.values():  # warm-up (and the kernel's compilation or cache load)
        b.reset()
        time_steps(b, actions[:5])
    best = {name: np.inf for name in batches}
    for _ in range(args.rounds):
        for name, b in batches.items():
            best[name] = min(best[name], time_steps(b, actions))
    rate = {name: args.steps * s.n_envs / t for name, t in best.items()}
    for name in batches:
        print(f"{name:9s}: {rate[name]:10,.0f} environment steps/s  ({best[name] / args.steps * 1e3:.3f} ms per "
              f"batch step of {s.n_envs} platoons, best of {args.rounds})")
    print(f"bench env {rate['reference']:.0f} {rate['fast']:.0f} {rate['fast'] / rate['reference']:.2f}")


if __name__ == "__main__":
    main()
