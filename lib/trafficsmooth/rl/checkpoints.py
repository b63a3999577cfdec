"""Checkpoints of a training run (:mod:`trafficsmooth.rl.train`): ``checkpoints/iter_NNNNN.zip`` with its random and
episode state and its settings, so that a killed run resumes bit for bit; writing one, finding the last complete
one, and putting its state back.
"""

from __future__ import annotations

import json
import pickle
import random
import re
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm

from ..common import portable as portable_mode
from ..common.outputs import atomic_path, write_json
from .env import TrafficSmoothingVecEnv
from .multiagent import MultiAgentVecEnv

if TYPE_CHECKING:
    from .settings import TrainSettings


CHECKPOINT_STATE = "state.pkl"
"""Suffix of a checkpoint's random and episode state (``iter_NNNNN.state.pkl``), beside its ``.zip`` and ``.json``."""


TrainingEnv = TrafficSmoothingVecEnv | MultiAgentVecEnv
"""The VecEnv of a training: one row per platoon (agents=single) or per AV (agents=multi); both have
``episode_state`` and ``restore_episode_state``."""


def _platoons(model: BaseAlgorithm) -> TrainingEnv:
    """The :data:`TrainingEnv` ``model`` trains on (SB3 wraps no vectorised environment of vector
    observations; it annotates the environment as any ``VecEnv | None``)."""
    return cast(TrainingEnv, model.get_env())


def save_checkpoint(model: BaseAlgorithm, out_dir: Path, iteration: int, wall_s: float,
                    settings: TrainSettings | None = None) -> Path:
    """``checkpoints/iter_NNNNN.zip`` (SB3's model with its optimiser), ``.state.pkl`` (every random state: Python's,
    numpy's global one, torch's, the environments' generator; the platoons mid-episode and SB3's last
    observation) and ``.json`` (iteration, timesteps, wall time, the run's settings), written in that order, each
    atomically: the JSON marks a complete checkpoint."""
    ckpt_dir = out_dir / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    target = ckpt_dir / f"iter_{iteration:05d}.zip"
    state = {"python_random": random.getstate(), "numpy_random": np.random.get_state(),
             "torch_random": th.get_rng_state(), "env": _platoons(model).episode_state(),
             "last_obs": model._last_obs, "last_episode_starts": model._last_episode_starts}
    with atomic_path(target.with_suffix("." + CHECKPOINT_STATE)) as tmp:
        tmp.write_bytes(pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
    with atomic_path(target) as tmp:
        model.save(tmp)
    meta: dict[str, Any] = {"iteration": iteration, "timesteps": model.num_timesteps, "wall_s": wall_s,
                            "portable": portable_mode.record()["on"]}
    if settings is not None:
        meta["parameters"] = asdict(settings)
    write_json(target.with_suffix(".json"), meta)
    return target


def latest_checkpoint(out_dir: Path, at_most: int | None = None) -> tuple[Path, int, float] | None:
    """The last complete checkpoint (its ``.json`` written), of iteration ``at_most`` or earlier when given:
    ``(zip path, iteration, wall time in s)``."""
    for last in sorted((out_dir / "checkpoints").glob("iter_*.zip"), reverse=True):
        meta = last.with_suffix(".json")
        number = re.search(r"iter_(\d+)", last.name)
        if number is None:
            continue  # iter_*.zip but not a checkpoint's name
        it = int(number[1])
        if not meta.is_file() or (at_most is not None and it > at_most):
            continue  # killed while writing it, or past the iterations asked for
        return last, it, json.loads(meta.read_text())["wall_s"]
    return None


def restore_checkpoint_state(model: PPO, checkpoint: Path) -> bool:
    """Put back the random and episode state saved with ``checkpoint`` (after ``PPO.load``, which re-seeds
    everything from the run's seed); False for a checkpoint written before this state was saved."""
    path = checkpoint.with_suffix("." + CHECKPOINT_STATE)
    if not path.is_file():
        return False
    state = pickle.loads(path.read_bytes())  # our own file, written by save_checkpoint
    random.setstate(state["python_random"])
    np.random.set_state(state["numpy_random"])
    th.set_rng_state(state["torch_random"])
    _platoons(model).restore_episode_state(state["env"])
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    return True
