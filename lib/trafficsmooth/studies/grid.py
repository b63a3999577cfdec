"""Training grids: named configurations (overrides of :class:`~trafficsmooth.rl.train.TrainSettings`) x seeds.

A grid is a TOML file (see ``grids/fidelity.toml``)::

    name = "fidelity"
    dir = "models/fidelity/{config}/seed{seed}"   # where each trial's model goes (relative to the repo)
    first_seeds = 2                                  # these seeds of every config run before the others

    [[config]]
    name = "spawn_authors"
    overrides = { spawn = "authors" }
    seeds = [0, 1, 2, 3]
    dir = "models/planner_seed{seed}"                # optional: this config's own folder template

Every trial writes what :mod:`trafficsmooth.train` writes. ``python -m trafficsmooth.grid train GRID`` runs
the trials that are not finished, ``--jobs`` at a time (one process per trial, one core each), in the
order: the first ``first_seeds`` seeds of every config in file order, then the remaining seeds. A trial
whose sidecar matches its settings and the data is skipped; a killed one resumes from its last
checkpoint. ``status`` lists every trial and whether it is done; ``evaluate`` scores the finished models
of every configuration on Table I and the smoothing metrics (:func:`trafficsmooth.studies.fidelity.evaluate_grid`).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..common import cli
from ..common.paths import FIGURES_DIR, REPO_ROOT
from ..rl.sidecars import cached_model, model_differences
from ..rl.train import SETTING_CHOICES, TrainSettings
from .fidelity import evaluate_grid


@dataclass(frozen=True)
class Trial:
    config: str
    seed: int
    settings: TrainSettings
    out_dir: Path

    @property
    def label(self) -> str:
        return f"{self.config}/seed{self.seed}"


@dataclass(frozen=True)
class GridConfig:
    name: str
    overrides: dict
    seeds: tuple[int, ...]
    dir_template: str

    def settings(self, seed: int) -> TrainSettings:
        return TrainSettings(seed=seed, **self.overrides)

    def out_dir(self, seed: int) -> Path:
        return REPO_ROOT / self.dir_template.format(config=self.name, seed=seed)

    def finished_models(self, data_root: str | None = None) -> dict[int, Path]:
        """``{seed: model.zip}`` of the seeds whose training is finished (sidecar matches settings and data)."""
        found = {s: cached_model(self.settings(s), self.out_dir(s), data_root) for s in self.seeds}
        return {s: p for s, p in found.items() if p is not None}


@dataclass(frozen=True)
class Grid:
    name: str
    configs: tuple[GridConfig, ...]
    first_seeds: int
    path: Path

    def config(self, name: str) -> GridConfig:
        for c in self.configs:
            if c.name == name:
                return c
        raise KeyError(f"{self.path}: no configuration named {name!r}; have {[c.name for c in self.configs]}")

    def trials(self) -> list[Trial]:
        """Every trial, in run order."""
        first = [(c, s) for c in self.configs for s in c.seeds[: self.first_seeds]]
        rest = [(c, s) for c in self.configs for s in c.seeds[self.first_seeds:]]
        return [Trial(c.name, s, c.settings(s), c.out_dir(s)) for c, s in first + rest]


SETTING_TYPES = {f.name: type(getattr(TrainSettings(), f.name)) for f in fields(TrainSettings)}
"""The type of every setting a grid or sweep file may set (a float setting also takes an integer)."""


def check_setting(key: str, value: Any) -> Any:
    """``value`` for the TrainSettings field ``key`` (an integer made float where a float is wanted), or
    ValueError naming the setting and what is allowed; shared by grid files and sweep files."""
    if key not in SETTING_TYPES:
        raise ValueError(f"unknown setting {key!r}; allowed: {', '.join(sorted(SETTING_TYPES))}")
    want = SETTING_TYPES[key]
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not want:
        raise ValueError(f"setting {key!r} must be {want.__name__}, got {value!r}")
    if key in SETTING_CHOICES and value not in SETTING_CHOICES[key]:
        raise ValueError(f"setting {key!r} must be one of {SETTING_CHOICES[key]}, got {value!r}")
    return value


def _check_overrides(path: Path, cname: str, overrides: dict) -> dict:
    out = {}
    for k, v in overrides.items():
        if k == "seed":
            raise ValueError(f"{path}: config {cname!r}: give seeds in 'seeds', not in overrides")
        try:
            out[k] = check_setting(k, v)
        except ValueError as e:
            raise ValueError(f"{path}: config {cname!r}: {e}") from None
    TrainSettings(**out).validate()
    return out


def load_grid(path: str | os.PathLike) -> Grid:
    """Read and check a grid file; errors name the file, the configuration and the key."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no grid file at {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    unknown = set(raw) - {"name", "dir", "first_seeds", "config", "description"}
    if unknown:
        raise ValueError(f"{path}: unknown top-level keys {sorted(unknown)}")
    default_dir = raw.get("dir", "models/{grid}/{config}/seed{seed}")
    configs = []
    for i, c in enumerate(raw.get("config", [])):
        if "name" not in c:
            raise ValueError(f"{path}: config #{i + 1} has no name")
        bad = set(c) - {"name", "overrides", "seeds", "dir", "description"}
        if bad:
            raise ValueError(f"{path}: config {c['name']!r}: unknown keys {sorted(bad)}")
        seeds = c.get("seeds", [0, 1])
        if not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
            raise ValueError(f"{path}: config {c['name']!r}: seeds must be a non-empty list of integers >= 0")
        template = c.get("dir", default_dir).replace("{grid}", raw.get("name", path.stem))
        configs.append(GridConfig(c["name"], _check_overrides(path, c["name"], c.get("overrides", {})),
                                  tuple(seeds), template))
    if not configs:
        raise ValueError(f"{path}: the grid has no [[config]] entry")
    names = [c.name for c in configs]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: configuration names repeat: {names}")
    return Grid(raw.get("name", path.stem), tuple(configs), int(raw.get("first_seeds", 2)), path)


def is_done(trial: Trial, data_root: str | None = None) -> bool:
    return cached_model(trial.settings, trial.out_dir, data_root) is not None


def _command(trial: Trial, data_root: str | None, overwrite: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "trafficsmooth.train", "--out", str(trial.out_dir)] + ["--overwrite"] * overwrite
    for f in fields(TrainSettings):
        cmd += ["--" + f.name.replace("_", "-"), str(getattr(trial.settings, f.name))]
    if data_root:
        cmd += ["--data-root", data_root]
    return cmd


PID_FILE = "running.pid"
"""Written into a trial's folder while a process trains it, so that a second runner leaves it alone."""


def _running_elsewhere(trial: Trial) -> bool:
    """True while another live process holds ``trial`` (its folder has a ``running.pid`` of a live process)."""
    pid_file = trial.out_dir / PID_FILE
    try:
        pid = int(pid_file.read_text().strip())
        os.kill(pid, 0)
    except (FileNotFoundError, ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True


def train_grid(grid: Grid, jobs: int = 2, data_root: str | None = None, only: list[str] | None = None,
               overwrite: bool = False) -> None:
    """Run every unfinished trial, ``jobs`` processes at a time; each writes ``train.log`` in its folder.

    The grid file is read again before each start, so it can be edited (reordered, extended) while this
    runs; trials held by another live process (``running.pid``) are skipped.
    """
    running: list[tuple[Trial, subprocess.Popen, float]] = []
    failed: set[Path] = set()

    def todo() -> list[Trial]:
        g = load_grid(grid.path)
        busy = {t.out_dir for t, _, _ in running} | failed
        return [t for t in g.trials() if (only is None or t.config in only) and t.out_dir not in busy
                and not _running_elsewhere(t) and not is_done(t, data_root)]

    def elsewhere() -> int:
        mine = {t.out_dir for t, _, _ in running}
        return sum(_running_elsewhere(t) for t in load_grid(grid.path).trials() if t.out_dir not in mine)

    print(f"grid {grid.name}: {len(todo())} trial(s) to train, {jobs} at a time", flush=True)
    try:
        while True:
            while len(running) + elsewhere() < jobs:
                pending = todo()
                if not pending:
                    break
                t = pending[0]
                t.out_dir.mkdir(parents=True, exist_ok=True)
                log = open(t.out_dir / "train.log", "a")
                p = subprocess.Popen(_command(t, data_root, overwrite), stdout=log, stderr=subprocess.STDOUT)
                (t.out_dir / PID_FILE).write_text(f"{p.pid}\n")
                running.append((t, p, time.time()))
                print(f"started {t.label}", flush=True)
            if not running and not elsewhere() and not todo():
                break
            time.sleep(5)
            for item in list(running):
                t, p, t0 = item
                if p.poll() is not None:
                    running.remove(item)
                    (t.out_dir / PID_FILE).unlink(missing_ok=True)
                    state = "done" if p.returncode == 0 else f"FAILED (exit {p.returncode}, see {t.out_dir}/train.log)"
                    if p.returncode != 0:
                        failed.add(t.out_dir)
                    print(f"{t.label}: {state} after {time.time() - t0:.0f} s", flush=True)
    except KeyboardInterrupt:
        for _, p, _ in running:
            p.terminate()
        for t, p, _ in running:
            p.wait()
            (t.out_dir / PID_FILE).unlink(missing_ok=True)
        print("stopped; run the same command again to resume from the last checkpoints", flush=True)
        raise


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m trafficsmooth.grid", description=__doc__.splitlines()[0])
    cli.add_debug_flag(ap)
    ap.add_argument("command", choices=["train", "status", "evaluate"],
                    help="train the unfinished trials, list them, or evaluate the finished ones on Table I")
    ap.add_argument("grid", help="grid file (TOML), e.g. grids/fidelity.toml")
    ap.add_argument("--jobs", type=cli.int_arg(1), default=2, help="trainings at a time (one core each, >= 1)")
    ap.add_argument("--only", nargs="*", default=None, help="train or evaluate only these configurations")
    ap.add_argument("--overwrite", action="store_true",
                    help="train: replace trial models of other settings (e.g. after raising iterations in the file)")
    ap.add_argument("--eval-spawn-authors", nargs="*", default=[],
                    help="evaluate: also evaluate these configurations with the authors' start gaps")
    ap.add_argument("--out", default=str(FIGURES_DIR / "fidelity"),
                    help="evaluate: folder of the per-configuration results (default figures/fidelity)")
    ap.add_argument("--data-root", default=None)
    args = ap.parse_args(argv)
    grid = load_grid(args.grid)
    if args.command == "status":
        for t in grid.trials():
            diffs = model_differences(t.settings, t.out_dir, args.data_root)
            state = "todo" if diffs is None else "done" if not diffs else "differs"
            note = (f"  (a model of other settings: {'; '.join(diffs)}; grid train --overwrite replaces it)"
                    if diffs else "")
            print(f"{state:7s}  {t.label:40s}  {t.out_dir.relative_to(REPO_ROOT)}{note}")
        return 0
    if args.command == "evaluate":
        _, _, summary = evaluate_grid(grid, Path(args.out), args.data_root, configs=args.only,
                                      eval_spawn_authors=args.eval_spawn_authors)
        print(summary.to_string(index=False))
        return 0
    train_grid(grid, args.jobs, args.data_root, args.only, args.overwrite)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
