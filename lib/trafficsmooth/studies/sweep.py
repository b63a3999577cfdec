"""Sweeps of trainings on Ray Tune: a grid of :class:`~trafficsmooth.rl.train.TrainSettings` overrides x seeds,
one CPU per trial, on this machine (a local Ray started and stopped by the command) or on a Ray cluster.

A sweep file (YAML)::

    name: gap_closing                    # models/<name>/<trial>/ and the results table
    grid:                                # every combination of these values is a configuration
      gap_closing_accel: [1.0, 1.5]
    fixed: {iterations: 2500}            # settings shared by every trial (optional)
    seeds: [0, 1]
    evaluation:                          # Table I after training (optional; "none" to skip)
      n_vehicles: 200
      n_steps: null                      # whole drives

Each trial is named from its overrides and seed (``gap_closing_accel=1.0,seed=0``) and writes exactly what
``python -m trafficsmooth.train`` writes into ``models/<name>/<trial>/``. A second run of the same file skips
finished trials (the sidecar rule of :func:`trafficsmooth.rl.train.cached_model`) and resumes killed ones
from their last checkpoint; Ctrl-C stops the trials, which then resume the same way. After training, every
trial is evaluated on the 24 cells of Table I (paper's MPG definition) and one table is written,
``models/<name>/results.{csv,md,json}``: overrides, seed, final reward, each cell and the distance to the
paper's Table I.

Command line::

    python -m trafficsmooth.sweep sweeps/gap_closing.yaml              # local Ray, every core
    python -m trafficsmooth.sweep sweeps/gap_closing.yaml --cpus 2
    python -m trafficsmooth.sweep sweeps/gap_closing.yaml --address auto   # an existing Ray cluster
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..common import cli
from ..common.outputs import portable_path, provenance, save_table
from ..common.paths import OUTPUT_DIR, REPO_ROOT
from ..rl.sidecars import cached_model, read_sidecar
from ..rl.train import TrainSettings, train
from . import fidelity
from .grid import check_setting

FILE_KEYS = ("name", "description", "grid", "fixed", "seeds", "evaluation", "dir")
EVALUATION_KEYS = ("n_vehicles", "n_steps", "drives", "av_every", "lane_changes")


class SweepError(ValueError):
    """A sweep file that cannot run; the message names the file, the key and what is allowed."""


@dataclass(frozen=True)
class SweepTrial:
    name: str
    overrides: dict
    seed: int
    settings: TrainSettings
    out_dir: Path


@dataclass(frozen=True)
class Sweep:
    name: str
    path: Path
    trials: tuple[SweepTrial, ...]
    evaluation: dict | None
    out_dir: Path


def _check_value(path: Path, key: str, value: Any) -> Any:
    try:
        return check_setting(key, value)
    except ValueError as e:
        raise SweepError(f"{path}: {e}") from None


def _trial_name(overrides: dict, seed: int) -> str:
    parts = [f"{k}={v}" for k, v in sorted(overrides.items())] + [f"seed={seed}"]
    return ",".join(parts)


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and check a sweep file; nothing starts when it is bad (:class:`SweepError`)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise SweepError(f"no sweep file {path}")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise SweepError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(spec, dict):
        raise SweepError(f"{path}: expected a mapping with keys {FILE_KEYS}")
    unknown = sorted(set(spec) - set(FILE_KEYS))
    if unknown:
        raise SweepError(f"{path}: unknown key(s) {unknown}; allowed: {', '.join(FILE_KEYS)}")
    name = spec.get("name")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise SweepError(f"{path}: 'name' must be a non-empty string without spaces or slashes, got {name!r}")
    grid = spec.get("grid") or {}
    if not isinstance(grid, dict):
        raise SweepError(f"{path}: 'grid' must map settings to lists of values, got {grid!r}")
    axes = {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: grid setting {key!r} needs a non-empty list of values, got {values!r}")
        axes[key] = [_check_value(path, key, v) for v in values]
    fixed = spec.get("fixed") or {}
    if not isinstance(fixed, dict):
        raise SweepError(f"{path}: 'fixed' must map settings to values, got {fixed!r}")
    fixed = {k: _check_value(path, k, v) for k, v in fixed.items()}
    for key in ("seed", "seeds"):
        if key in axes or key in fixed:
            raise SweepError(f"{path}: set the seeds with the top-level 'seeds' list, not in grid or fixed")
    seeds = spec.get("seeds")
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise SweepError(f"{path}: 'seeds' must be a non-empty list of integers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"{path}: 'seeds' must be distinct, got {seeds}")
    evaluation = spec.get("evaluation", {})
    if evaluation in ("none", None):
        evaluation = None
    elif not isinstance(evaluation, dict):
        raise SweepError(f"{path}: 'evaluation' must be a mapping of {EVALUATION_KEYS} or 'none'")
    else:
        bad = sorted(set(evaluation) - set(EVALUATION_KEYS))
        if bad:
            raise SweepError(f"{path}: unknown evaluation key(s) {bad}; allowed: {', '.join(EVALUATION_KEYS)}")
    out_dir = REPO_ROOT / str(spec.get("dir", f"models/{name}"))
    trials = []
    combos = [dict(zip(axes, vals, strict=True)) for vals in itertools.product(*axes.values())] if axes else [{}]
    for overrides in combos:
        for seed in seeds:
            settings = TrainSettings(seed=seed, **fixed, **overrides)
            try:
                settings.validate()
            except ValueError as e:
                raise SweepError(f"{path}: trial {_trial_name(overrides, seed)}: {e}") from None
            tname = _trial_name(overrides, seed)
            trials.append(SweepTrial(tname, overrides, seed, settings, out_dir / tname))
    return Sweep(name, path, tuple(trials), evaluation, out_dir)


# ---------------------------------------------------------------------------------------------------------------
# Training on Ray Tune


def _train_trial(config: dict) -> None:
    """The Ray Tune trainable: train one trial (resuming from its checkpoints), reporting every iteration."""
    import torch
    from ray import tune

    torch.set_num_threads(1)
    settings = TrainSettings(**config["settings"])
    train(settings, config["out_dir"], config["data_root"], resume=True, overwrite=config.get("overwrite", False),
          report=lambda row: tune.report({k: v for k, v in row.items() if isinstance(v, int | float)}))


def pending(sweep: Sweep, data_root: str | None = None) -> list[SweepTrial]:
    """The trials without a finished model that matches their settings."""
    return [t for t in sweep.trials if cached_model(t.settings, t.out_dir, data_root) is None]


LOCAL_RAY_ENV = {"RAY_memory_monitor_refresh_ms": "0"}
"""Environment of the local Ray that :func:`train_sweep` starts (a value already set wins). Ray's memory monitor
kills a trial's worker, an OutOfMemoryError deep in Ray, as soon as the machine's memory use passes its
threshold (95 %), whichever process uses the memory; a refresh period of 0 switches the monitor off (Ray's
documented switch), so a memory spike of another process does not stop the sweep. A real shortage is then
the kernel's to handle, and a killed trial fails the sweep with its message (:func:`train_sweep`)."""


@contextlib.contextmanager
def local_ray_env():
    """Set :data:`LOCAL_RAY_ENV` (where not already set) while the block starts a local Ray; restore after. The
    raylet, the process that monitors memory, inherits the environment when it starts."""
    saved = {k: os.environ.get(k) for k in LOCAL_RAY_ENV}
    for key, value in LOCAL_RAY_ENV.items():
        os.environ.setdefault(key, value)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def init_local_ray(cpus: int | None = None, verbose: int = 1) -> None:
    """Start a local Ray with ``cpus`` CPUs (default: all) and :data:`LOCAL_RAY_ENV`."""
    import ray

    with local_ray_env():
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=verbose > 1, configure_logging=False)


def train_sweep(sweep: Sweep, cpus: int | None = None, address: str | None = None,
                data_root: str | None = None, verbose: int = 1,
                storage: str | os.PathLike | None = None, overwrite: bool = False) -> list[SweepTrial]:
    """Train the pending trials of ``sweep`` on Ray Tune, one CPU each; returns the trials it ran. A trial
    folder holding a model of other settings (e.g. after the file's iterations were raised) is refused, unless
    ``overwrite`` (then a run of more iterations resumes from the old run's last checkpoint).

    Without ``address`` a local Ray with ``cpus`` CPUs (default: all) is started and stopped here, its memory
    monitor off (:data:`LOCAL_RAY_ENV`). Ray Tune's own records go to ``storage`` (default ``output/ray/``, not
    committed).
    """
    from dataclasses import asdict

    import ray
    from ray import tune

    todo = pending(sweep, data_root)
    if not todo:
        return []
    root = None if data_root is None else str(Path(data_root).resolve())
    started = not ray.is_initialized()
    if started and address:
        ray.init(address=address, include_dashboard=False, log_to_driver=verbose > 1, configure_logging=False)
    elif started:
        init_local_ray(cpus, verbose)
    try:
        space = {"trial": tune.grid_search([t.name for t in todo])}
        by_name = {t.name: t for t in todo}

        def trainable(config: dict) -> None:
            t = by_name[config["trial"]]
            _train_trial({"settings": asdict(t.settings), "out_dir": str(t.out_dir), "data_root": root,
                          "overwrite": overwrite})

        storage = Path(storage) if storage is not None else OUTPUT_DIR / "ray"
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": 1}), param_space=space,
            tune_config=tune.TuneConfig(max_concurrent_trials=cpus or 0),
            run_config=tune.RunConfig(name=sweep.name, storage_path=str(storage), verbose=verbose,
                                      failure_config=tune.FailureConfig(max_failures=0)),
        )
        results = tuner.fit()
        errors = [r.error for r in results if r.error is not None]
        if errors:
            raise RuntimeError(f"{len(errors)} trial(s) of {sweep.name} failed; first: {errors[0]}")
    finally:
        if started:
            ray.shutdown()
    return todo


# ---------------------------------------------------------------------------------------------------------------
# Evaluation and the results table


def evaluate_sweep(sweep: Sweep, data_root: str | None = None, progress: bool = True) -> pd.DataFrame:
    """One row per finished trial: name, overrides, seed, final reward per step, each Table I cell (paper's
    MPG definition, column ``<index> <penetration>% <lc>``) and the distance to the paper's Table I."""
    ev = dict(sweep.evaluation or {})
    rows = []
    for t in sweep.trials:
        model = cached_model(t.settings, t.out_dir, data_root)
        if model is None:
            continue
        row: dict[str, Any] = {"trial": t.name, **{k: t.overrides.get(k) for k in sorted(t.overrides)},
                               "seed": t.seed}
        row["final_reward_per_step"] = read_sidecar(model).get("final", {}).get("reward_per_step", math.nan)
        if sweep.evaluation is not None:
            runs, _ = fidelity.evaluate_models(
                {t.seed: model}, drives=ev.get("drives", fidelity.TABLE1_INDICES),
                av_every=ev.get("av_every", fidelity.TABLE1_AV_EVERY),
                lane_changes=[None if lc in (None, "none") else lc
                              for lc in ev.get("lane_changes", fidelity.TABLE1_LANE_CHANGES)],
                n_vehicles=int(ev.get("n_vehicles", 200)), n_steps=ev.get("n_steps"), data_root=data_root,
                progress=progress)
            cells = fidelity.table1_cells(runs)
            paper_cells = cells[cells["mpg_definition"] == "paper"]
            for _, c in paper_cells.iterrows():
                row[f"{int(c['index'])} {c['penetration_pct']:g}% {c['lane_changes']}"] = c["mean_pct"]
            dist = fidelity.distance_to_paper(cells)
            row.update(mean_abs_diff_pp=dist["mean_abs_diff_pp"], max_abs_diff_pp=dist["max_abs_diff_pp"],
                       cells_within_3pp=dist["within_1std_or_3pp"])
        rows.append(row)
    return pd.DataFrame(rows)


def run_sweep(path: str | os.PathLike, cpus: int | None = None, address: str | None = None,
              data_root: str | None = None, verbose: int = 1, storage: str | os.PathLike | None = None,
              overwrite: bool = False) -> pd.DataFrame:
    """Train (what is pending) and evaluate a sweep file, write ``<dir>/results.{csv,md,json}``, return the
    table. The function behind ``python -m trafficsmooth.sweep``, callable from a notebook."""
    sweep = load_sweep(path)
    ran = train_sweep(sweep, cpus, address, data_root, verbose, storage, overwrite)
    table = evaluate_sweep(sweep, data_root, progress=verbose > 0)
    record = provenance({"sweep": portable_path(Path(path).resolve()), "trials": [t.name for t in sweep.trials],
                         "trained_now": [t.name for t in ran],
                         "evaluation": sweep.evaluation})
    save_table(table, sweep.out_dir / "results", record)
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m trafficsmooth.sweep", description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("file", help="sweep file (YAML): name, grid, fixed, seeds, evaluation")
    ap.add_argument("--cpus", type=cli.int_arg(1), default=None,
                    help="CPUs of the local Ray (default: all); one per trial")
    ap.add_argument("--address", default=None, help="an existing Ray cluster ('auto' or host:port)")
    ap.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    ap.add_argument("--status", action="store_true", help="list the trials, done or pending, and stop")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace trial models of other settings (e.g. after raising iterations in the file)")
    args = ap.parse_args(argv)
    sweep = load_sweep(args.file)
    if args.status:
        todo = {t.name for t in pending(sweep, args.data_root)}
        for t in sweep.trials:
            print(f"{'todo' if t.name in todo else 'done':5} {t.name:50} {portable_path(t.out_dir)}")
        return 0
    table = run_sweep(args.file, args.cpus, args.address, args.data_root, overwrite=args.overwrite)
    print(f"{len(table)} trial(s) evaluated; results in {portable_path(sweep.out_dir / 'results.csv')}")
    print(json.dumps({"trials": len(sweep.trials), "evaluated": len(table)}))
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
