"""Sweeps of trainings on Ray Tune (the Ray runner of grid files) and their results table.

The second runner of spec files (:mod:`trafficsmooth.studies.trial_spec`, the same TOML files as the local
runner, in ``grids/``): the trials of
:meth:`~trafficsmooth.studies.trial_spec.Grid.trials`, one CPU each, on this machine (a local Ray started and
stopped by the command) or on a Ray cluster; then one results table.

Each trial writes exactly what ``python -m trafficsmooth.train`` writes into its folder (the file's ``dir``
template; ``grids/gap_closing.toml``: ``models/gap_closing_sweep/gap_closing_accel=1.0,seed=0/``). A second run
of the same file skips finished trials (the sidecar rule of :func:`trafficsmooth.rl.train.cached_model`) and
resumes killed ones from their last checkpoint; Ctrl-C stops the trials, which then resume the same way. After
training, every finished trial is evaluated on the 24 cells of Table I (paper's MPG definition; the file's
``[evaluation]`` table, ``evaluation = false`` to skip) and one table is written, ``<results>.{csv,md,json}``
(default ``models/<name>/results``): trial, product values, seed, final reward, each cell and the distance to
the paper's Table I.

Command line (``sweep FILE`` is ``grid train --runner ray FILE`` followed by the results table)::

    python -m trafficsmooth.sweep grids/gap_closing.toml              # local Ray, every core
    python -m trafficsmooth.sweep grids/gap_closing.toml --cpus 2
    python -m trafficsmooth.sweep grids/gap_closing.toml --address auto   # an existing Ray cluster
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import pandas as pd

from ..common import cli
from ..common.outputs import portable_path, provenance, save_table
from ..common.paths import OUTPUT_DIR
from ..common.ray_local import LOCAL_RAY_ENV, init_local_ray, local_ray_env  # noqa: F401  (read from here too)
from ..rl.sidecars import cached_model, read_sidecar
from ..rl.train import TrainSettings, train
from . import fidelity
from .cells import TABLE1_AV_EVERY, TABLE1_DRIVES, TABLE1_LANE_CHANGES
from .trial_spec import Grid, Trial, load_grid, pending

RAY_MISSING = ("the Ray runner needs Ray Tune, which is not installed: pip install 'trafficsmooth[sweep]' "
               "(or use the local runner, grid train without --runner ray)")


def _import_ray():
    """``(ray, ray.tune)``, or ValueError (exit status 2 through the CLIs) saying how to install them."""
    try:
        import ray
        from ray import tune
    except ImportError:
        raise ValueError(RAY_MISSING) from None
    return ray, tune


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


def train_sweep(grid: Grid, cpus: int | None = None, address: str | None = None,
                data_root: str | None = None, verbose: int = 1,
                storage: str | os.PathLike | None = None, overwrite: bool = False,
                only: list[str] | None = None) -> list[Trial]:
    """Train the pending trials of ``grid`` (:func:`~trafficsmooth.studies.trial_spec.pending`, the list the
    local runner trains too) on Ray Tune, one CPU each; returns the trials it ran. A trial folder holding a
    model of other settings (e.g. after the file's iterations were raised) is refused, unless ``overwrite``
    (then a run of more iterations resumes from the old run's last checkpoint). ``only``: these configurations.

    Without ``address`` a local Ray with ``cpus`` CPUs (default: all) is started and stopped here, its memory
    monitor off (:data:`LOCAL_RAY_ENV`). Ray Tune's own records go to ``storage`` (default ``output/ray/``, not
    committed).
    """
    todo = pending(grid, data_root, only)
    if not todo:
        return []
    ray, tune = _import_ray()
    root = None if data_root is None else str(Path(data_root).resolve())
    started = not ray.is_initialized()
    if started and address:
        ray.init(address=address, include_dashboard=False, log_to_driver=verbose > 1, configure_logging=False)
    elif started:
        init_local_ray(cpus, verbose)
    try:
        _fit(tune, grid.name, todo, cpus, root, verbose, storage, overwrite)
    finally:
        if started:
            ray.shutdown()
    return todo


def _fit(tune, name: str, todo: list[Trial], cpus: int | None, root: str | None, verbose: int,
         storage: str | os.PathLike | None, overwrite: bool) -> None:
    """One Ray Tune experiment ``name`` of the trials ``todo`` (a grid search over their names)."""
    from dataclasses import asdict

    space = {"trial": tune.grid_search([t.label for t in todo])}
    by_name = {t.label: t for t in todo}

    def trainable(config: dict) -> None:
        t = by_name[config["trial"]]
        _train_trial({"settings": asdict(t.settings), "out_dir": str(t.out_dir), "data_root": root,
                      "overwrite": overwrite})

    storage = Path(storage) if storage is not None else OUTPUT_DIR / "ray"
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}), param_space=space,
        tune_config=tune.TuneConfig(max_concurrent_trials=cpus or 0),
        run_config=tune.RunConfig(name=name, storage_path=str(storage), verbose=verbose,
                                  failure_config=tune.FailureConfig(max_failures=0)),
    )
    results = tuner.fit()
    errors = [r.error for r in results if r.error is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} trial(s) of {name} failed; first: {errors[0]}")


# ---------------------------------------------------------------------------------------------------------------
# Evaluation and the results table


def evaluate_sweep(grid: Grid, data_root: str | None = None, progress: bool = True) -> pd.DataFrame:
    """One row per finished trial: name, product values (one column per ``product`` setting), seed, final
    reward per step, each Table I cell (paper's MPG definition, column ``<index> <penetration>% <lc>``) and the
    distance to the paper's Table I; the cells only where the file's evaluation is not ``false``."""
    ev = dict(grid.evaluation or {})
    trials = grid.trials()
    axes = sorted({k for t in trials for k in t.axes})
    rows = []
    for t in trials:
        model = cached_model(t.settings, t.out_dir, data_root)
        if model is None:
            continue
        row: dict[str, Any] = {"trial": t.label, **{k: t.axes.get(k) for k in axes}, "seed": t.seed}
        row["final_reward_per_step"] = read_sidecar(model).get("final", {}).get("reward_per_step", math.nan)
        if grid.evaluation is not None:
            runs, _ = fidelity.evaluate_models(
                {t.seed: model}, drives=ev.get("drives", TABLE1_DRIVES),
                av_every=ev.get("av_every", TABLE1_AV_EVERY),
                lane_changes=[None if lc in (None, "none") else lc
                              for lc in ev.get("lane_changes", TABLE1_LANE_CHANGES)],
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
    """Train (what is pending, on Ray Tune) and evaluate a spec file, write ``<results>.{csv,md,json}``, return
    the table. The function behind ``python -m trafficsmooth.sweep``, callable from a notebook."""
    grid = load_grid(path)
    ran = train_sweep(grid, cpus, address, data_root, verbose, storage, overwrite)
    table = evaluate_sweep(grid, data_root, progress=verbose > 0)
    record = provenance({"sweep": portable_path(Path(path).resolve()), "trials": [t.label for t in grid.trials()],
                         "trained_now": [t.label for t in ran], "evaluation": grid.evaluation})
    assert grid.results is not None  # load_grid always sets it
    save_table(table, grid.results, record)
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.sweep"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("file", help="spec file (TOML, the grid format), e.g. grids/gap_closing.toml")
    ap.add_argument("--cpus", type=cli.int_arg(1), default=None,
                    help="CPUs of the local Ray (default: all); one per trial")
    ap.add_argument("--address", default=None, help="an existing Ray cluster ('auto' or host:port)")
    ap.add_argument("--data-root", default=None, help="I-24 data folder (default: $I24_DATA or ../shared/data/i24)")
    ap.add_argument("--status", action="store_true", help="list the trials, done or pending, and stop")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace trial models of other settings (e.g. after raising iterations in the file)")
    args = ap.parse_args(argv)
    grid = load_grid(args.file)
    if args.status:
        todo = {t.out_dir for t in pending(grid, args.data_root)}
        for t in grid.trials():
            print(f"{'todo' if t.out_dir in todo else 'done':5} {t.label:50} {portable_path(t.out_dir)}")
        return 0
    table = run_sweep(args.file, args.cpus, args.address, args.data_root, overwrite=args.overwrite)
    assert grid.results is not None  # load_grid always sets it
    print(f"{len(table)} trial(s) evaluated; results in {portable_path(grid.results.with_suffix('.csv'))}")
    print(json.dumps({"trials": len(grid.trials()), "evaluated": len(table)}))
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
