"""The trained models: where they live (``models/<tag>/model.zip``, tag ``planner_seed{N}`` /
``noplanner_seed{N}``), the paper's and the smoke-test training settings, :func:`get_model` and the checks of a
model's sidecar against the paper's settings."""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..common.paths import MODELS_DIR
from ..rl.acc_action import SET_SPEED_SPAN
from ..rl.sidecars import read_sidecar
from ..rl.train import TrainSettings, train_or_load


def model_tag(seed: int, speed_planner: bool = True) -> str:
    return f"{'planner' if speed_planner else 'noplanner'}_seed{seed}"


def model_dir(models_dir: str | os.PathLike, seed: int, speed_planner: bool = True) -> Path:
    return Path(models_dir) / model_tag(seed, speed_planner)


def models_root(models_dir: str | os.PathLike, out_dir: str | os.PathLike, smoke: bool) -> Path:
    """Where a notebook reads and writes models: ``models_dir``; but in smoke mode, when ``models_dir`` is the
    repository's models/ folder, the tiny smoke models go to ``out_dir/smoke_models`` instead, so that they
    never sit next to (or replace) real ones."""
    models_dir = Path(models_dir).resolve()
    if smoke and models_dir == MODELS_DIR.resolve():
        return Path(out_dir).resolve() / "smoke_models"
    return models_dir


def paper_train_settings(seed: int, speed_planner: bool = True, iterations: int = 2500, **overrides):
    """The paper's PPO settings (§III-C), i.e. :class:`~trafficsmooth.rl.train.TrainSettings` defaults."""
    return TrainSettings(seed=seed, iterations=iterations, speed_planner=speed_planner, **overrides)


def smoke_train_settings(seed: int, speed_planner: bool = True, **overrides):
    """A tiny training run for smoke tests: 2 iterations of 4 platoons x 50 steps, batch 100, 1 epoch;
    ``overrides`` other training settings (e.g. ``action``)."""
    return TrainSettings(seed=seed, iterations=2, n_envs=4, n_steps=50, batch_size=100, n_epochs=1,
                         speed_planner=speed_planner, checkpoint_every=1, **overrides)


def get_model(models_dir: str | os.PathLike, seed: int, speed_planner: bool = True, smoke: bool = False,
              data_root: str | None = None) -> Path:
    """The trained ``model.zip`` of (seed, planner switch).

    In smoke mode a tiny model is trained there if missing (seconds). Otherwise the model must exist:
    train it with ``notebooks/train.ipynb`` (``make models/<tag>/model.zip``).
    """
    folder = model_dir(models_dir, seed, speed_planner)
    if smoke:
        return train_or_load(smoke_train_settings(seed, speed_planner), folder, data_root, overwrite=True)
    path = folder / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(
            f"no trained model at {path}. Train it with notebooks/train.ipynb (e.g. `make {path}` or "
            f"papermill notebooks/train.ipynb out.ipynb -p seeds {seed} -p speed_planner {speed_planner}), "
            "or run this notebook with -p smoke True"
        )
    return path


def get_trained_models(models_dir: str | os.PathLike, pattern: str, seeds: Sequence[int], settings: Mapping[str, Any],
                       grid: str, smoke: bool = False, data_root: str | None = None) -> dict[int, Path]:
    """The ``model.zip`` of each seed of a policy trained with ``settings`` (training settings that differ from the
    defaults, e.g. ``{"action": "acc_set_speed_planner"}`` or ``{"agents": "multi"}``), in
    ``models_dir / pattern.format(seed=seed)`` (a folder of the grid file ``grid``, e.g. ``grids/acc.toml``). In
    smoke mode tiny models with those settings are trained there if missing (seconds); otherwise each must exist,
    and its sidecar must record ``settings`` (ValueError naming the model and the setting otherwise)."""
    defaults = asdict(TrainSettings())
    out = {}
    for seed in seeds:
        folder = Path(models_dir) / pattern.format(seed=seed)
        if smoke:
            out[seed] = train_or_load(smoke_train_settings(seed, **settings), folder, data_root, overwrite=True)
            continue
        path = folder / "model.zip"
        if not path.is_file():
            flags = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in settings.items())
            raise FileNotFoundError(f"no trained model at {path}. Train it with python -m trafficsmooth.grid train "
                                    f"{grid} (or trafficsmooth train {flags} --seed {seed} --out {folder}), "
                                    "or run this notebook with -p smoke True")
        trained = model_settings(path)
        for key, value in settings.items():
            if trained.get(key, defaults.get(key)) != value:
                raise ValueError(f"{path} was trained with {key}={trained.get(key, defaults.get(key))!r}, "
                                 f"not {value!r}")
        out[seed] = path
    return out


def get_action_models(models_dir: str | os.PathLike, pattern: str, seeds: Sequence[int], action: str,
                      smoke: bool = False, data_root: str | None = None, action_mean: str = "linear",
                      span: float = SET_SPEED_SPAN) -> dict[int, Path]:
    """:func:`get_trained_models` of a policy of ACC action type ``action``
    (:data:`trafficsmooth.rl.acc_action.ACTION_TYPES`), Gaussian mean ``action_mean``
    (:data:`trafficsmooth.rl.policy.ACTION_MEANS`) and set-speed span ``span`` (m/s, the setting
    ``acc_set_speed_span``), e.g. in ``acc/set_speed_planner/seed{seed}`` (a folder of ``grids/acc.toml``)."""
    settings = {"action": action, "action_mean": action_mean, "acc_set_speed_span": float(span)}  # span always: a
    # 10 m/s policy is no 5 m/s one
    return get_trained_models(models_dir, pattern, seeds, settings, "grids/acc.toml", smoke, data_root)


def multiagent_smoke_settings(energy_scope: str, **settings: Any) -> dict[str, Any]:
    """The settings of a smoke multi-agent policy: platoons of 50 followers (an AV every 25 or 10) with
    ``energy_scope`` and ``settings``."""
    return {"agents": "multi", "ma_n_vehicles": 50, "ma_energy_scope": energy_scope, **settings}


def get_multiagent_models(models_dir: str | os.PathLike, pattern: str, seeds: Sequence[int], energy_scope: str,
                          smoke: bool = False, data_root: str | None = None, **settings: Any) -> dict[int, Path]:
    """:func:`get_trained_models` of a multi-agent policy (``--agents multi``) with energy scope ``energy_scope``
    and the other training ``settings`` (e.g. ``horizon=300``; the horizon is checked always, the paper's 50 unless
    given), e.g. in ``multiagent/sub_platoon/seed{seed}`` (a
    folder of ``grids/multiagent.toml``); in smoke mode tiny ones (:func:`multiagent_smoke_settings`)."""
    defaults = TrainSettings()  # checked always, so that a 300 s or a chained model is no default one
    settings = {"horizon": defaults.horizon, "ma_chained_episodes": defaults.ma_chained_episodes, **settings}
    wanted = (multiagent_smoke_settings(energy_scope, **settings) if smoke
              else {"agents": "multi", "ma_energy_scope": energy_scope, **settings})
    return get_trained_models(models_dir, pattern, seeds, wanted, "grids/multiagent.toml", smoke, data_root)


def get_models(models_dir: str | os.PathLike, seeds: Sequence[int], speed_planner: bool = True, smoke: bool = False,
               data_root: str | None = None) -> tuple[dict[int, Path], dict[str, Path]]:
    """:func:`get_model` for each seed: ``(paths by seed, paths by tag)``, the second for the records."""
    paths = {s: get_model(models_dir, s, speed_planner, smoke=smoke, data_root=data_root) for s in seeds}
    return paths, {model_tag(s, speed_planner): p for s, p in paths.items()}


def model_settings(path: str | os.PathLike) -> dict:
    """The training parameters recorded in a model's sidecar, upgraded to today's settings (empty if none)."""
    return read_sidecar(path).get("parameters", {})


def warn_if_not_paper_settings(path: str | os.PathLike) -> list[str]:
    """Warn (and return the differences) when a model was not trained with the paper's settings."""
    params = model_settings(path)
    if not params:
        warnings.warn(f"{path}: no sidecar model.json, training settings unknown", stacklevel=2)
        return ["unknown"]
    ref = paper_train_settings(params.get("seed", 0), params.get("speed_planner", True))
    ignore = {"seed", "speed_planner", "checkpoint_every", "torch_threads"}
    diffs = [f"{k}={params.get(k)!r} (paper {v!r})" for k, v in asdict(ref).items()
             if k not in ignore and params.get(k) != v]
    if diffs:
        warnings.warn(f"{path} was not trained with the paper's settings: " + ", ".join(diffs), stacklevel=2)
    return diffs


