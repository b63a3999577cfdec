"""Which library's kernel choice changes a training's first progress row: the smallest reproduction of issue 25.

Runs the first PPO iteration of the default seed-0 training (the rollout of the untrained policy, 100 platoons x
90 steps, then one update) and records, for every one of the 90 steps, the observations, the policy's actions and
the rewards, in ``--dump`` (npz). Run it once per environment setting (``ATEN_CPU_CAPABILITY``, ``MKL_CBWR``,
``NUMBA_CPU_NAME``, ...; they must be set before the process starts), then compare two dumps with
``--compare A.npz B.npz``: it names the first step and quantity that differ, which says whether the policy's
forward pass (torch: the actions differ first) or the simulation (numba, numpy: the observations or rewards differ
first while the actions of that step agree) changed. ``--deterministic`` calls
``torch.use_deterministic_algorithms(True)`` first. ``--ops NPZ`` runs the torch operations of that first step
alone on fixed inputs instead (the smallest reproduction), which ``--compare`` compares too.

    PYTHONPATH=lib python scripts/kernel_probe.py --dump /tmp/base.npz
    ATEN_CPU_CAPABILITY=default PYTHONPATH=lib python scripts/kernel_probe.py --dump /tmp/aten.npz
    PYTHONPATH=lib python scripts/kernel_probe.py --compare /tmp/base.npz /tmp/aten.npz

Last line of a run: ``probe <reward_per_step> <episode_mpg> <loss>`` (repr of the floats).
"""

from __future__ import annotations

import argparse
import sys
import tempfile

import numpy as np


def run(dump: str | None, deterministic: bool, torch_threads: int = 1) -> dict:
    import torch as th

    from trafficsmooth.rl import env as env_module
    from trafficsmooth.rl.train import TrainSettings, train

    if deterministic:
        th.use_deterministic_algorithms(True)
    record: dict[str, list[np.ndarray]] = {"actions": [], "obs": [], "rewards": []}
    vec = env_module.TrafficSmoothingVecEnv
    step_async, step_wait = vec.step_async, vec.step_wait

    def recording_async(self, actions):
        record["actions"].append(np.array(actions, dtype=float, copy=True))
        return step_async(self, actions)

    def recording_wait(self):
        obs, rewards, dones, infos = step_wait(self)
        record["obs"].append(np.array(obs, copy=True))
        record["rewards"].append(np.array(rewards, copy=True))
        return obs, rewards, dones, infos

    vec.step_async, vec.step_wait = recording_async, recording_wait  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as out:
            rows: list[dict] = []
            train(TrainSettings(iterations=1, checkpoint_every=10**6, torch_threads=torch_threads), out,
                  report=rows.append)
    finally:
        vec.step_async, vec.step_wait = step_async, step_wait  # type: ignore[method-assign]
    if dump:
        np.savez(dump, **{k: np.stack(v) for k, v in record.items()})
    return rows[0]


def elementary_ops(dump: str) -> None:
    """The torch operations behind the first step, each alone on fixed inputs, into ``dump``: ``torch.randn`` of
    6,400 numbers (the normal sampler: the orthogonal initial weights and the actions' noise; ATen vectorises it
    from 16 numbers), ``orthogonal_`` (randn then MKL's QR), a 100 x 14 by 14 x 64 ``addmm`` (the first layer,
    MKL's sgemm) and ``tanh``."""
    import torch as th

    th.set_num_threads(1)
    rng = np.random.default_rng(0)
    x, w, b = (th.as_tensor(rng.standard_normal(shape).astype(np.float32)) for shape in ((100, 14), (64, 14), (64,)))
    th.manual_seed(0)
    randn = th.randn(6400).numpy()
    q = th.empty(64, 14)
    th.manual_seed(0)
    th.nn.init.orthogonal_(q, gain=float(np.sqrt(2)))
    np.savez(dump, randn=randn, orthogonal=q.numpy(), addmm=th.addmm(b, x, w.T).numpy(),
             tanh=th.tanh(th.as_tensor(rng.standard_normal(6400).astype(np.float32))).numpy())


def compare(a: str, b: str) -> str:
    """The first step where the two dumps differ, and in what ("identical" if nowhere); for two ``--ops`` dumps,
    how many numbers of each operation differ."""
    da, db = np.load(a), np.load(b)
    if "actions" not in da.files:
        return "; ".join(f"{k}: {int(np.sum(da[k] != db[k]))} of {da[k].size} differ" for k in da.files)
    for step in range(len(da["actions"])):
        for key in ("actions", "obs", "rewards"):  # the order of a step: action, then its result
            x, y = da[key][step], db[key][step]
            if not np.array_equal(x, y):
                where = np.argwhere(x != y)
                i = tuple(where[0])
                return (f"step {step}: {key} differ first ({len(where)} entries; first at {i}: {x[i]!r} vs {y[i]!r}, "
                        f"max |diff| {np.max(np.abs(x - y)):.3g})")
    return "identical"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dump", help="npz file for the per-step record")
    ap.add_argument("--deterministic", action="store_true", help="torch.use_deterministic_algorithms(True)")
    ap.add_argument("--torch-threads", type=int, default=1, help="torch threads of the run (the training's default: 1)")
    ap.add_argument("--compare", nargs=2, metavar="NPZ", help="compare two dumps instead of running")
    ap.add_argument("--ops", metavar="NPZ", help="run the elementary torch operations alone into NPZ instead")
    args = ap.parse_args()
    if args.compare:
        print(compare(*args.compare))
        return 0
    if args.ops:
        elementary_ops(args.ops)
        return 0
    row = run(args.dump, args.deterministic, args.torch_threads)
    print(f"probe {row['reward_per_step']!r} {row['episode_mpg']!r} {row['loss']!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
