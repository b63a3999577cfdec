"""Training grids (TOML): train on local processes or Ray Tune, status, evaluate.

The local runner: the trials of a spec file (:mod:`trafficsmooth.studies.trial_spec`, TOML in ``grids/``)
trained as local processes, one per trial; and the command line of every spec file.

Every trial writes what :mod:`trafficsmooth.train` writes. ``python -m trafficsmooth.grid train GRID`` runs
the trials that are not finished, ``--jobs`` at a time (one process per trial, one core each), in the
order of :meth:`~trafficsmooth.studies.trial_spec.Grid.trials`: the first ``first_seeds`` seeds of every
config in file order, then the remaining seeds. A trial whose sidecar matches its settings and the data is
skipped; a killed one resumes from its last checkpoint. ``train --runner ray`` trains the same trials on Ray
Tune instead (:mod:`trafficsmooth.studies.sweep`; a local Ray, or a cluster with ``--address``). ``status``
lists every trial and whether it is done; ``evaluate`` scores the finished models of every configuration
on Table I and the smoothing metrics (:func:`trafficsmooth.studies.fidelity.evaluate_grid`).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..common import cli, locks
from ..common.outputs import portable_path
from ..common.paths import FIGURES_DIR, REPO_ROOT  # noqa: F401  (REPO_ROOT: read as grid.REPO_ROOT)
from ..rl.sidecars import model_differences
from ..rl.train import TrainSettings
from .fidelity import evaluate_grid
from .trial_spec import (  # noqa: F401  (the names other modules import from here)
    SETTING_TYPES,
    Grid,
    GridConfig,
    SpecError,
    Trial,
    check_setting,
    is_done,
    load_grid,
    pending,
)


def _command(trial: Trial, data_root: str | None, overwrite: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "trafficsmooth.train", "--out", str(trial.out_dir)] + ["--overwrite"] * overwrite
    for f in fields(TrainSettings):
        cmd += ["--" + f.name.replace("_", "-"), str(getattr(trial.settings, f.name))]
    if data_root:
        cmd += ["--data-root", data_root]
    return cmd


def _running_elsewhere(trial: Trial) -> bool:
    """True while another process holds ``trial``: another grid runner's claim on it, or a training into its
    folder (:mod:`trafficsmooth.common.locks`; such a training may have outlived the runner that started it)."""
    return locks.is_held(locks.lock_path(trial.out_dir, locks.CLAIM_LOCK)) or locks.is_held(
        locks.lock_path(trial.out_dir, locks.TRAIN_LOCK))


def _claim(trial: Trial):
    """This runner's claim on ``trial`` (a held lock, released when its training ends), or None if another process
    holds the trial. Taking the claim is atomic, so two runners never start the same trial."""
    trial.out_dir.mkdir(parents=True, exist_ok=True)  # its train.log goes there
    claim = locks.try_hold(locks.lock_path(trial.out_dir, locks.CLAIM_LOCK))
    if claim is not None and locks.is_held(locks.lock_path(trial.out_dir, locks.TRAIN_LOCK)):
        claim.release()
        return None
    return claim


class _GridReader:
    """The grid file as last read: each call reads it again; a file that cannot be read is reported once per error
    (stderr) and the last readable one stands (:func:`train_grid`)."""

    def __init__(self, grid: Grid):
        self.grid = grid
        self.reported: set[str] = set()

    def __call__(self) -> Grid:
        try:
            self.grid = load_grid(self.grid.path)
        except (SpecError, FileNotFoundError) as e:
            if str(e) not in self.reported:
                self.reported.add(str(e))
                print(f"warning: {e}; going on with the grid file as last read", file=sys.stderr, flush=True)
        return self.grid


def train_grid(grid: Grid, jobs: int = 2, data_root: str | None = None, only: list[str] | None = None,
               overwrite: bool = False) -> None:
    """Run every unfinished trial, ``jobs`` processes at a time; each writes ``train.log`` in its folder.

    The grid file is read again before each start, so it can be edited (reordered, extended) while this
    runs; an edit this runner cannot read (a TOML error, or a setting of a newer version of the package) is
    reported once on stderr and the runner goes on with the last file it could read, so that the trainings it
    runs and queues are not lost. Trials held by another process (another runner's claim, or a training into the
    trial's folder: :mod:`trafficsmooth.common.locks`) are skipped.
    """
    running: list[tuple[Trial, subprocess.Popen, float, Any]] = []
    failed: set[Path] = set()
    current = _GridReader(grid)

    def todo() -> list[Trial]:
        busy = {t.out_dir for t, *_ in running} | failed
        return [t for t in pending(current(), data_root, only)
                if t.out_dir not in busy and not _running_elsewhere(t)]

    def elsewhere() -> int:
        mine = {t.out_dir for t, *_ in running}
        return sum(_running_elsewhere(t) for t in current().trials() if t.out_dir not in mine)

    print(f"grid {grid.name}: {len(todo())} trial(s) to train, {jobs} at a time", flush=True)
    try:
        while True:
            while len(running) + elsewhere() < jobs:
                queue = todo()
                if not queue:
                    break
                t = queue[0]
                claim = _claim(t)
                if claim is None:  # another runner took it between the look and the claim
                    continue
                log = open(t.out_dir / "train.log", "a")
                p = subprocess.Popen(_command(t, data_root, overwrite), stdout=log, stderr=subprocess.STDOUT)
                running.append((t, p, time.time(), claim))
                print(f"started {t.label}", flush=True)
            if not running and not elsewhere() and not todo():
                break
            time.sleep(5)
            for item in list(running):
                t, p, t0, claim = item
                if p.poll() is not None:
                    running.remove(item)
                    claim.release()
                    state = "done" if p.returncode == 0 else f"FAILED (exit {p.returncode}, see {t.out_dir}/train.log)"
                    if p.returncode != 0:
                        failed.add(t.out_dir)
                    print(f"{t.label}: {state} after {time.time() - t0:.0f} s", flush=True)
    except KeyboardInterrupt:
        for _, p, _, _ in running:
            p.terminate()
        for _, p, _, claim in running:
            p.wait()
            claim.release()
        print("stopped; run the same command again to resume from the last checkpoints", flush=True)
        raise


def _eval_idm(items: list[str]) -> dict[str, str]:
    """``--eval-idm CONFIG=IDM_SET ...`` as ``{configuration: IDM set}``; ValueError naming a malformed item."""
    from ..sim.idm import IDM_SETS

    out = {}
    for item in items:
        config, sep, idm = item.partition("=")
        if not sep or not config or idm not in IDM_SETS:
            raise ValueError(f"--eval-idm {item!r}: expected CONFIG=IDM_SET with an IDM set of {sorted(IDM_SETS)}")
        out[config] = idm
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=cli.prog_name("trafficsmooth.grid"), description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("command", choices=["train", "status", "evaluate"],
                    help="train the unfinished trials, list them, or evaluate the finished ones on Table I")
    ap.add_argument("grid", help="grid file (TOML), e.g. grids/fidelity.toml")
    ap.add_argument("--jobs", type=cli.int_arg(1), default=2,
                    help="train, local runner: trainings at a time (one core each, >= 1)")
    ap.add_argument("--runner", choices=["local", "ray"], default="local",
                    help="train: local processes (default) or Ray Tune (the sweep's runner; needs ray[tune])")
    ap.add_argument("--cpus", type=cli.int_arg(1), default=None,
                    help="train --runner ray: CPUs of the local Ray (default: all); one per trial")
    ap.add_argument("--address", default=None,
                    help="train --runner ray: an existing Ray cluster ('auto' or host:port)")
    ap.add_argument("--only", nargs="*", default=None, help="train or evaluate only these configurations")
    ap.add_argument("--overwrite", action="store_true",
                    help="train: replace trial models of other settings (e.g. after raising iterations in the file)")
    ap.add_argument("--eval-idm", nargs="*", default=[], metavar="CONFIG=IDM_SET",
                    help="evaluate: also evaluate these configurations with humans of another IDM set "
                         "(e.g. spawn_authors=paper18)")
    ap.add_argument("--eval-spawn-authors", nargs="*", default=[],
                    help="evaluate: also evaluate these configurations with the authors' start gaps")
    ap.add_argument("--out", default=str(FIGURES_DIR / "fidelity"),
                    help="evaluate: folder of the per-configuration results (default figures/fidelity)")
    ap.add_argument("--data-root", default=None)
    args = ap.parse_args(argv)
    if args.runner != "ray":
        for flag in ("cpus", "address"):
            if getattr(args, flag) is not None:
                raise ValueError(f"--{flag}: only with train --runner ray")
    grid = load_grid(args.grid)
    if args.command == "status":
        for t in grid.trials():
            diffs = model_differences(t.settings, t.out_dir, args.data_root)
            state = "todo" if diffs is None else "done" if not diffs else "differs"
            note = (f"  (a model of other settings: {'; '.join(diffs)}; grid train --overwrite replaces it)"
                    if diffs else "")
            print(f"{state:7s}  {t.label:40s}  {portable_path(t.out_dir)}{note}")
        return 0
    if args.command == "evaluate":
        _, _, summary = evaluate_grid(grid, Path(args.out), args.data_root, configs=args.only,
                                      eval_spawn_authors=args.eval_spawn_authors,
                                      eval_idm=_eval_idm(args.eval_idm))
        print(summary.to_string(index=False))
        return 0
    if args.runner == "ray":
        from . import sweep  # the Ray runner; ray itself is imported only when there is something to train

        ran = sweep.train_sweep(grid, args.cpus, args.address, args.data_root, overwrite=args.overwrite,
                                only=args.only)
        print(f"grid {grid.name}: {len(ran)} trial(s) trained on Ray Tune", flush=True)
        return 0
    train_grid(grid, args.jobs, args.data_root, args.only, args.overwrite)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
