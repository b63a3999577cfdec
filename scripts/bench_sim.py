"""Simulator speed benchmark: vehicle-steps per second of the training and evaluation workloads.

(a) training: 100 platoons x 26 vehicles (leader, 1 AV, 24 humans), 500 steps, AVs commanded;
(b) evaluation: one 200-vehicle platoon (an AV every 25) over a whole drive, recorded.
The last two lines read ``bench train <vehicle-steps/s> <wall s>`` and ``bench eval <vehicle-steps/s> <wall s>``.
Run with one BLAS thread (the Makefile sets OMP_NUM_THREADS=1).
"""

import time

import numpy as np

from trafficsmooth.data.drives import load_drive, load_splits
from trafficsmooth.evaluation.metrics import Recorder
from trafficsmooth.sim.simulator import LeaderSchedule, Platoon, Simulator


def best_of(fn, repeats: int = 5) -> float:
    fn()  # warm caches
    return min(_timed(fn) for _ in range(repeats))


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def train_workload(drive, n_envs=100, n_steps=500, seed=0):
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, drive.n_steps - n_steps - 1, size=n_envs)
    leader = LeaderSchedule.from_chunks(drive, starts, n_steps)
    platoon = Platoon.from_spec("1 AV + 24 humans")

    def run():
        sim = Simulator(platoon, leader)
        cmd = np.zeros(sim.n_avs)
        for _ in range(n_steps):
            sim.step(cmd)
    return run, n_envs * len(platoon.kinds) * n_steps


def eval_workload(drive, n_vehicles=200, av_every=25):
    platoon = Platoon.build(n_vehicles, av_every=av_every)
    leader = LeaderSchedule.from_drive(drive)

    def run():
        sim = Simulator(platoon, leader)
        rec = Recorder(sim, leader.n_steps)
        for _ in range(leader.n_steps):
            sim.step()
            rec.record(sim)
    return run, len(platoon.kinds) * leader.n_steps, leader.n_steps


def main():
    splits = load_splits()
    train_drive = load_drive(splits["train"][1])
    eval_drv = load_drive(splits["eval"][5])
    run, work = train_workload(train_drive)
    wall_train = best_of(run)
    run, work_eval, steps = eval_workload(eval_drv)
    wall_eval = best_of(run)
    print(f"training workload: 100 x 26 vehicles x 500 steps: {work / wall_train / 1e6:.1f} M vehicle-steps/s "
          f"({wall_train * 1e3:.1f} ms; target >= 20 M/s)")
    print(f"evaluation workload: 201 vehicles x {steps} steps ({eval_drv.name}): {work_eval / wall_eval / 1e6:.1f} "
          f"M vehicle-steps/s ({wall_eval:.3f} s; target: 6,000 steps in < 0.3 s -> "
          f"{wall_eval * 6000 / steps:.3f} s per 6,000 steps)")
    print(f"bench train {work / wall_train:.0f} {wall_train:.4f}")
    print(f"bench eval {work_eval / wall_eval:.0f} {wall_eval:.4f}")


if __name__ == "__main__":
    main()
