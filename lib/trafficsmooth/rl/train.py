"""PPO training of the traffic-smoothing policy with the paper's settings (§III-C), resumable.

Defaults: 2,500 iterations of 9,000 environment steps (100 platoons x 90 steps), minibatch 3,000,
5 epochs, learning rate 3e-4, γ = 0.999, GAE λ = 0.99, policy and value networks 4 x 64 tanh, other
settings SB3's defaults. The paper says each batch holds "100 simulation rollouts": we read that as 100
parallel platoons (its horizon of 50 actions would make 180 episodes of 9,000 steps).

Outputs in ``out_dir``: ``model.zip`` and its sidecar ``model.json`` (parameters, seed, package versions,
git commit, data checksums, wall time, final reward), ``progress.csv`` (one row per iteration: reward
and each reward term, episode MPG, SB3's losses, wall time), and ``checkpoints/iter_NNNNN.zip`` every
``checkpoint_every`` iterations. A killed run started again with the same ``out_dir`` resumes from its last
checkpoint (the environment's random stream is re-seeded from the seed and the iteration).

Variant ``--agents multi`` (issue 23, :mod:`trafficsmooth.rl.multiagent`): several AVs per platoon of
``--ma-n-vehicles`` followers, one VecEnv row per AV and one shared policy (parameter sharing, PPO unchanged);
``--n-envs`` is then the number of platoons and an iteration is their AVs x ``n_steps`` steps.

Command line::

    python -m trafficsmooth.train --out runs/seed0 --seed 0 --iterations 2500
    python -m trafficsmooth.train --out runs/multi0 --agents multi --n-envs 14 --batch-size 2940
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, fields
from pathlib import Path
from typing import cast

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

from ..common import cli, locks
from ..common import portable as portable_mode
from ..common.outputs import atomic_path, git_commit, json_text, provenance
from ..data.drives import file_sha256
from ..sim.safety import (
    GAP_CLOSING_PARAMS,
)
from .checkpoints import TrainingEnv, latest_checkpoint, restore_checkpoint_state, save_checkpoint
from .env import EpisodeSettings, TrafficSmoothingVecEnv
from .multiagent import MultiAgentVecEnv
from .observation import N_POLICY_OBS
from .policy import NET_ARCH, AugmentedValuePolicy, load_ppo, n_observations
from .progress_log import last_progress_row, trim_progress
from .reward import REWARD_TERMS
from .settings import (  # noqa: F401  (the names other modules import from here)
    AGENT_MODES,
    MULTI_AGENT_SETTINGS,
    SETTING_CHOICES,
    SettingError,
    TrainSettings,
)
from .sidecars import (
    cached_model,
    data_checksums,
    mode_differences,
    model_differences,
    setting_differences,
    upgrade_parameters,
)


class ProgressLogger(BaseCallback):
    """One CSV row per PPO iteration (reward terms, episode MPG, losses), a progress bar, checkpoints."""

    def __init__(self, settings: TrainSettings, out_dir: Path, start_iteration: int, wall_offset: float = 0.0,
                 report: Callable[[dict], None] | None = None):
        super().__init__()
        self.s, self.out_dir = settings, out_dir
        self.report = report
        self.iteration = start_iteration
        self.wall0 = time.perf_counter() - wall_offset
        self.bar = tqdm(total=settings.iterations, initial=start_iteration, desc="PPO iterations", unit="it",
                        mininterval=2.0)
        self.csv_path = out_dir / PROGRESS_PARTIAL
        self._reset_sums()
        self.last_row: dict = {}

    def _reset_sums(self) -> None:
        self.sums = {k: 0.0 for k in (*REWARD_TERMS, "reward")}
        self.count = 0
        self.mpg: list[float] = []
        self.platoon_mpg: list[float] = []

    def _on_step(self) -> bool:
        info, rewards = cast(TrainingEnv, self.training_env).last_info, self.locals["rewards"]
        self.sums["reward"] += float(np.sum(rewards))
        for k in REWARD_TERMS:  # Python's sum over the floats, as the per-environment infos were summed
            self.sums[k] += sum(np.asarray(info[k], dtype=float).tolist())
        self.count += len(rewards)
        if "episode_mpg" in info:
            self.mpg.extend(np.asarray(info["episode_mpg"], dtype=float).tolist())
        if "platoon_mpg" in info:  # agents=multi
            self.platoon_mpg.extend(np.asarray(info["platoon_mpg"], dtype=float).tolist())
        return True

    def on_iteration_end(self) -> None:
        self.iteration += 1
        n = max(self.count, 1)
        row = {"iteration": self.iteration, "timesteps": self.num_timesteps,
               "wall_s": round(time.perf_counter() - self.wall0, 2),
               "reward_per_step": self.sums["reward"] / n,
               **{f"penalty_{k}": self.sums[k] / n for k in REWARD_TERMS},
               "episode_mpg": float(np.mean(self.mpg)) if self.mpg else float("nan")}
        if self.s.agents == "multi":  # episode_mpg is then the mean over agents of their energy scope's MPG
            row["platoon_mpg"] = float(np.mean(self.platoon_mpg)) if self.platoon_mpg else float("nan")
        for key in ("train/loss", "train/value_loss", "train/policy_gradient_loss", "train/entropy_loss",
                    "train/approx_kl", "train/clip_fraction", "train/explained_variance", "train/std"):
            val = self.model.logger.name_to_value.get(key)
            row[key.split("/")[1]] = float(val) if val is not None else float("nan")
        loss_logged = self.model.logger.name_to_value.get("train/loss") is not None
        if self.count and not (np.isfinite(row["reward_per_step"]) and (np.isfinite(row["loss"]) or not loss_logged)):
            # torch.distributions' own checks are off during learn() (_fast_torch): stop a diverged run here
            raise FloatingPointError(f"{self.out_dir}: iteration {self.iteration} has reward "
                                     f"{row['reward_per_step']} and loss {row['loss']}: the training diverged")
        new = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        self.last_row = row
        if self.report is not None:
            self.report(row)
        self.bar.update(1)
        self.bar.set_postfix(reward=f"{row['reward_per_step']:.3f}", mpg=f"{row['episode_mpg']:.1f}")
        if self.iteration % self.s.checkpoint_every == 0 or self.iteration == self.s.iterations:
            save_checkpoint(self.model, self.out_dir, self.iteration, row["wall_s"], self.s)
        self._reset_sums()




class _IterationHook(BaseCallback):
    """Calls the logger after each PPO update (SB3 has no after-train callback, so we hook the next rollout)."""

    def __init__(self, logger_cb: ProgressLogger):
        super().__init__()
        self.cb = logger_cb
        self.started = False

    def _on_rollout_start(self) -> None:
        if self.started:
            self.cb.on_iteration_end()
        self.started = True

    def _on_step(self) -> bool:
        return True


@contextlib.contextmanager
def _fast_torch():
    """torch.distributions without argument validation (checks of every Normal's mean, std and sample,
    two per PPO forward pass): the same numbers, less overhead. Restored afterwards."""
    validate = th.distributions.Distribution._validate_args
    th.distributions.Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        th.distributions.Distribution.set_default_validate_args(validate)


def build_env(settings: TrainSettings, data_root: str | None = None, seed: int | None = None) -> TrainingEnv:
    """The training VecEnv of ``settings``: :attr:`~TrainSettings.n_envs` single-agent platoons, or (agents=multi)
    the AVs of n_envs multi-agent platoons, :attr:`~TrainSettings.n_rows` rows either way; the trainer reads
    :attr:`last_info`, so no per-row infos."""
    if settings.agents == "multi":
        return MultiAgentVecEnv(settings.n_envs, settings.multi_agent_config(data_root), seed=seed,
                                per_env_info=False)
    return TrafficSmoothingVecEnv(settings.n_envs, settings.env_config(data_root), seed=seed, per_env_info=False)


def build_model(settings: TrainSettings, env: TrainingEnv) -> PPO:
    return PPO(
        AugmentedValuePolicy, env, learning_rate=settings.learning_rate, n_steps=settings.n_steps,
        batch_size=settings.batch_size, n_epochs=settings.n_epochs, gamma=settings.gamma,
        gae_lambda=settings.gae_lambda, seed=settings.seed, device="cpu", verbose=0,
        policy_kwargs=dict(net_arch=NET_ARCH, activation_fn=th.nn.Tanh, n_policy_obs=N_POLICY_OBS
                           if settings.augmented_value else n_observations(env.observation_space),
                           action_mean=settings.action_mean),
    )


PROGRESS_PARTIAL = "progress.partial.csv"
"""The log of a training in progress; it becomes ``progress.csv`` when the model is saved, so a finished run's
log is never mixed with (or replaced by) the rows of an unfinished one."""


class OutputConflict(ValueError):
    """``--out`` holds a finished model, or checkpoints, of other settings: refused unless ``overwrite``."""


RESUMABLE_ACROSS = ("iterations", "checkpoint_every")
"""Settings a checkpoint may differ in and still be resumed: a run's first N iterations do not depend on how
many follow (constant learning rate and clip range) nor on how often it saves."""


def _resumable_checkpoint(settings: TrainSettings, out_dir: Path, resume: bool, overwrite: bool
                          ) -> tuple[Path, int, float] | None:
    """The checkpoint to resume from, if any: the last one up to ``settings.iterations`` of the same settings (up
    to :data:`RESUMABLE_ACROSS`). One written before checkpoints recorded their settings is resumed with a
    warning. Checkpoints of other settings are refused, unless ``overwrite`` or not ``resume``: then they are
    deleted (saying so), so that the new run's checkpoints are never mixed with them."""
    ckpt = latest_checkpoint(out_dir, at_most=settings.iterations)
    if ckpt is None and latest_checkpoint(out_dir) is None:
        return None
    recorded = None
    if ckpt is not None:
        meta = json.loads(ckpt[0].with_suffix(".json").read_text())
        recorded = meta.get("parameters")
        if resume and recorded is None:
            print(f"{out_dir}: warning: {ckpt[0].name} does not record its settings (an older version wrote it); "
                  "resuming it as a checkpoint of these settings", file=sys.stderr, flush=True)
            return ckpt
        # a prefix of this run: the same settings but for the length and the saving
        recorded = {**upgrade_parameters(recorded), **{k: getattr(settings, k) for k in RESUMABLE_ACROSS}}
        differ = setting_differences(recorded, settings) + mode_differences(meta.get("portable"))
        if resume and not differ:
            return ckpt
    if resume and not overwrite:
        why = (f"every checkpoint is past iteration {settings.iterations}" if ckpt is None
               else "its settings differ: " + ", ".join(differ))
        name = ckpt[0].name if ckpt is not None else "checkpoints/"
        raise OutputConflict(f"{out_dir}: the last checkpoint ({name}) is of another training ({why}); "
                             "pass --fresh to delete the checkpoints and start over, or choose another --out")
    stale = sorted((out_dir / "checkpoints").glob("iter_*"))
    print(f"{out_dir}: deleting {len(stale)} checkpoint file(s) of "
          + ("another training (--overwrite)" if resume else "the previous run (--fresh)"), file=sys.stderr, flush=True)
    for path in stale:
        path.unlink()
    return None


def train(settings: TrainSettings, out_dir: str | os.PathLike, data_root: str | None = None,
          resume: bool = True, report: Callable[[dict], None] | None = None, overwrite: bool = False,
          portable: bool | None = None) -> Path:
    """Train (or resume) and return the path of the saved ``model.zip``; ``report`` receives each
    iteration's row of ``progress.csv`` (e.g. to pass it on to Ray Tune).

    No work is lost: a finished model of these settings is returned untouched (its bytes and sidecar are not
    rewritten); one of other settings raises :class:`OutputConflict` naming the differences, unless
    ``overwrite``. The run logs into ``progress.partial.csv`` and checkpoints; ``model.zip``, ``model.json``
    and ``progress.csv`` are replaced only when it has finished. A checkpoint carries every random state and
    the platoons mid-episode, so a killed and resumed run gives the same model and log as an uninterrupted one.
    The run holds the folder's lock (``.<out_dir>.train.lock`` beside it, :mod:`trafficsmooth.common.locks`): a
    second training into the same folder raises :class:`~trafficsmooth.common.locks.FolderBusy` at once.
    ``portable`` (default: whether ``TRAFFICSMOOTH_PORTABLE`` asks for it) runs in portable mode
    (:mod:`trafficsmooth.common.portable`: its pinned kernels checked first, torch deterministic on one thread).
    """
    settings.validate()
    out = Path(out_dir)
    with portable_mode.pinned(portable_mode.requested() if portable is None else portable, settings.torch_threads):
        if out.exists() and not out.is_dir():
            raise OutputConflict(f"{out} is a file; --out must be a folder (it gets model.zip, model.json, ...)")
        with locks.holding(out):  # a second training into the same folder stops at once (FolderBusy)
            return _train(settings, out, data_root, resume, report, overwrite)


def _train(settings: TrainSettings, out_dir: Path, data_root: str | None, resume: bool,
           report: Callable[[dict], None] | None, overwrite: bool) -> Path:
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputConflict(f"{out_dir} is a file; --out must be a folder (it gets model.zip, model.json, ...)")
    diffs = model_differences(settings, out_dir, data_root)
    if diffs == [] and not overwrite:
        return out_dir / "model.zip"
    if diffs and not overwrite:
        raise OutputConflict(f"{out_dir} holds a finished model trained with other settings: " + "; ".join(diffs)
                             + ". Choose another --out, or pass --overwrite (train, grid train, sweep) to replace it "
                               "when the new run ends")
    if diffs == []:
        resume = False  # --overwrite of a model of these very settings: train it again, from the start
    th.set_num_threads(settings.torch_threads)
    started_at = git_commit()  # the code that trains; the sidecar's git_commit is the checkout's at the end
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = out_dir / PROGRESS_PARTIAL
    ckpt = _resumable_checkpoint(settings, out_dir, resume, overwrite)
    if ckpt is not None and not partial.exists() and (out_dir / "progress.csv").is_file():
        # the log up to the checkpoint is progress.csv: a finished run being extended, or an unfinished run of
        # a version that logged there
        shutil.copyfile(out_dir / "progress.csv", partial)
    start_it, wall_offset = (ckpt[1], ckpt[2]) if ckpt is not None else (0, 0.0)
    env = build_env(settings, data_root, seed=settings.seed * 100_003 + start_it)
    if ckpt is not None:
        model = load_ppo(ckpt[0], env=env)
        exact = restore_checkpoint_state(model, ckpt[0])
        trim_progress(partial, start_it)
        print(f"{out_dir}: resuming from iteration {start_it} of {settings.iterations}"
              + ("" if exact else " (an older checkpoint without its random state: not bit-identical to an "
                                  "uninterrupted run)"), file=sys.stderr, flush=True)
    else:
        model = build_model(settings, env)
        partial.unlink(missing_ok=True)
    logger_cb = ProgressLogger(settings, out_dir, start_it, wall_offset, report)
    hook = _IterationHook(logger_cb)
    remaining = (settings.iterations - start_it) * settings.steps_per_iteration
    if remaining > 0:
        with _fast_torch():
            model.learn(total_timesteps=remaining, callback=[logger_cb, hook], reset_num_timesteps=ckpt is None)
        logger_cb.on_iteration_end()  # the last update has no following rollout
    else:  # killed after the last checkpoint, before the model was saved: its row is the final one
        logger_cb.last_row = last_progress_row(partial)
    logger_cb.bar.close()
    return _publish(model, settings, out_dir, data_root, logger_cb.last_row, start_it if ckpt is not None else None,
                    started_at)


def _publish(model: PPO, settings: TrainSettings, out_dir: Path, data_root: str | None, final: dict,
             resumed_from: int | None, started_at: str | None = None) -> Path:
    """Write the finished model and its sidecar under temporary names, then move them and the log into place.
    The sidecar, renamed first, names the model's checksum: a kill between the renames leaves a pair that
    :func:`model_differences` does not accept. ``started_at``: the commit of the checkout when this run (or its
    resumed part) started, ``git_commit_at_start`` (``git_commit`` is the checkout's when the model is saved)."""
    model_path = out_dir / "model.zip"
    with contextlib.ExitStack() as stack:
        tmp_model = stack.enter_context(atomic_path(model_path))
        model.save(tmp_model)
        record = provenance(asdict(settings), data_checksums(data_root), seed=settings.seed)
        record.update(wall_s=final.get("wall_s"), final=final, resumed_from_iteration=resumed_from,
                      git_commit_at_start=started_at, model_sha256=file_sha256(tmp_model))
        tmp_sidecar = stack.enter_context(atomic_path(model_path.with_suffix(".json")))
        tmp_sidecar.write_text(json_text(record))
    # (leaving the block renames the sidecar, then the model)
    if (out_dir / PROGRESS_PARTIAL).is_file():
        os.replace(out_dir / PROGRESS_PARTIAL, out_dir / "progress.csv")
    return model_path


def train_or_load(settings: TrainSettings, out_dir: str | os.PathLike, data_root: str | None = None,
                  overwrite: bool = False) -> Path:
    """The cached model when it matches ``settings`` and the data, else a (resumed) training run (which
    refuses a folder holding a model of other settings unless ``overwrite``)."""
    return cached_model(settings, out_dir, data_root) or train(settings, out_dir, data_root, overwrite=overwrite)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.train"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("--out", required=True, help="output folder (model.zip, model.json, progress.csv, checkpoints/)")
    ap.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    ap.add_argument("--fresh", action="store_true",
                    help="delete the checkpoints in --out and start over (a finished model stays until the new "
                         "run ends)")
    ap.add_argument(portable_mode.PORTABLE_FLAG, action="store_true",
                    help="portable mode: kernels pinned to AVX2, one thread, deterministic torch, so that any AVX2 "
                         "x86-64 CPU gives the same bits (restarts itself with them; or TRAFFICSMOOTH_PORTABLE=1)")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace a finished model of other settings in --out when this run ends (without it, "
                         "such a folder is refused)")
    defaults, docs = TrainSettings(), cli.field_docs(TrainSettings)
    episode = {f.name for f in fields(EpisodeSettings)} | set(GAP_CLOSING_PARAMS)
    groups = {False: ap.add_argument_group("run and PPO settings (TrainSettings)"),
              True: ap.add_argument_group("episode settings (EpisodeSettings, shared with the environment)")}
    for f in sorted(fields(TrainSettings), key=lambda f: f.name in episode):
        val = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        doc = docs.get(f.name, "").replace("%", "%%")
        group = groups[f.name in episode]
        if isinstance(val, bool):
            group.add_argument(flag, type=cli.parse_bool, default=val, metavar="true|false",
                               help=f"{doc} (default {val})")
        else:
            group.add_argument(flag, type=type(val), default=val, choices=SETTING_CHOICES.get(f.name),
                               help=f"{doc} (default {val})")
    args = ap.parse_args(argv)
    settings = TrainSettings(**{f.name: getattr(args, f.name) for f in fields(TrainSettings)})
    settings.validate()
    if not args.overwrite and cached_model(settings, args.out, args.data_root) is not None:
        print(f"{Path(args.out) / 'model.zip'} is up to date (its sidecar records these settings and the data's "
              "checksums): nothing to do" + (" (--fresh does not apply to a finished model)" if args.fresh else "")
              + "; pass --overwrite to train it again from the start")
        return 0
    t0 = time.perf_counter()
    path = train(settings, args.out, args.data_root, resume=not args.fresh, overwrite=args.overwrite,
                 portable=args.portable or None)
    final = json.loads(path.with_suffix(".json").read_text())["final"]
    print(f"saved {path} after {time.perf_counter() - t0:.0f} s; final reward per step "
          f"{final.get('reward_per_step', float('nan')):.4f}, episode MPG {final.get('episode_mpg', float('nan')):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
