"""Trial specs: the one file format of grids and sweeps of trainings, and its one expansion into trials.

A spec file is TOML (``grids/*.toml``): named configurations, each a set of overrides of
:class:`~trafficsmooth.rl.train.TrainSettings`, times seeds. Both runners take the trial list of
:meth:`Grid.trials`: local processes (``python -m trafficsmooth.grid train``, :mod:`trafficsmooth.studies.grid`)
and Ray Tune, locally or on a cluster (``grid train --runner ray``, ``python -m trafficsmooth.sweep``,
:mod:`trafficsmooth.studies.sweep`)::

    name = "fidelity"                              # {grid} in the templates below; default: the file's stem
    description = "..."                            # optional, free text
    dir = "models/fidelity/{config}/seed{seed}"    # a trial's folder, relative to the repository
                                                   #   default "models/{grid}/{trial}"
    trial = "{config}/seed{seed}"                  # a trial's name (the default)
    first_seeds = 2                                # these seeds of every config run first (default 2;
                                                   #   0: config by config, every seed of one before the next)
    seeds = [0, 1]                                 # seeds of a config that names none (default [0, 1])
    overrides = { iterations = 2500 }              # settings shared by every config (optional)
    results = "models/{grid}/results"              # the sweep's results table (the default)

    [[config]]
    name = "spawn_authors"
    description = "..."
    overrides = { spawn = "authors" }              # on top of the shared overrides
    seeds = [0, 1, 2, 3]
    dir = "models/planner_seed{seed}"              # optional: this config's own folder template

    [[config]]                                     # a cartesian product: one config per combination,
    product = { gap_closing_accel = [1.0, 1.5] }   #   named "gap_closing_accel=1.0" (keys sorted), or
                                                   #   "<name>,gap_closing_accel=1.0" when it has a name

    [evaluation]                                   # the sweep's Table I evaluation after training
    n_vehicles = 200                               #   (optional; evaluation = false skips it; n_steps
                                                   #   absent: whole drives; lane_changes may say "none")

The templates take ``{grid}``, ``{config}``, ``{seed}`` and (``dir`` only) ``{trial}``. Every setting is
checked against the field types of ``TrainSettings`` and its choices; trial names and folders must be
distinct. Errors are :class:`SpecError` (a ValueError, exit status 2 through the CLIs) naming the file, the
config and the key.
"""

from __future__ import annotations

import itertools
import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..common.paths import REPO_ROOT
from ..rl.sidecars import cached_model
from ..rl.train import SETTING_CHOICES, TrainSettings

TOP_KEYS = ("name", "description", "dir", "trial", "first_seeds", "seeds", "overrides", "config", "evaluation",
            "results")
CONFIG_KEYS = ("name", "description", "overrides", "product", "seeds", "dir")
EVALUATION_KEYS = ("n_vehicles", "n_steps", "drives", "av_every", "lane_changes")
DEFAULT_DIR = "models/{grid}/{trial}"
DEFAULT_TRIAL = "{config}/seed{seed}"
DEFAULT_RESULTS = "models/{grid}/results"
DEFAULT_SEEDS = (0, 1)
DEFAULT_FIRST_SEEDS = 2


class SpecError(ValueError):
    """A spec file that cannot run; the message names the file, the key and what is allowed."""


SETTING_TYPES = {f.name: type(getattr(TrainSettings(), f.name)) for f in fields(TrainSettings)}
"""The type of every setting a spec file may set (a float setting also takes an integer)."""


def check_setting(key: str, value: Any) -> Any:
    """``value`` for the TrainSettings field ``key`` (an integer made float where a float is wanted), or
    ValueError naming the setting and what is allowed."""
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


@dataclass(frozen=True)
class Trial:
    """One training: its configuration's name, seed, settings and folder (absolute), and its name ``label``
    (the file's ``trial`` template, ``<config>/seed<seed>`` by default)."""

    config: str
    seed: int
    settings: TrainSettings
    out_dir: Path
    label: str = ""
    """Its name; empty: the default, ``<config>/seed<seed>``."""
    axes: dict = field(default_factory=dict)
    """The product values of its configuration (``{}`` for a configuration without ``product``)."""

    def __post_init__(self):
        if not self.label:
            object.__setattr__(self, "label", DEFAULT_TRIAL.format(config=self.config, seed=self.seed))

    @property
    def name(self) -> str:
        """The trial's name (same as ``label``; what Ray Tune and the sweep's results table call it)."""
        return self.label


@dataclass(frozen=True)
class GridConfig:
    """One configuration: ``overrides`` of TrainSettings (shared ones, its own and its product values) x seeds."""

    name: str
    overrides: dict
    seeds: tuple[int, ...]
    dir_template: str
    label_template: str = DEFAULT_TRIAL
    axes: dict = field(default_factory=dict)

    def settings(self, seed: int) -> TrainSettings:
        return TrainSettings(seed=seed, **self.overrides)

    def label(self, seed: int) -> str:
        return self.label_template.format(config=self.name, seed=seed)

    def out_dir(self, seed: int) -> Path:
        return REPO_ROOT / self.dir_template.format(config=self.name, seed=seed, trial=self.label(seed))

    def trial(self, seed: int) -> Trial:
        return Trial(self.name, seed, self.settings(seed), self.out_dir(seed), self.label(seed), dict(self.axes))

    def finished_models(self, data_root: str | None = None) -> dict[int, Path]:
        """``{seed: model.zip}`` of the seeds whose training is finished (sidecar matches settings and data)."""
        found = {s: cached_model(self.settings(s), self.out_dir(s), data_root) for s in self.seeds}
        return {s: p for s, p in found.items() if p is not None}


@dataclass(frozen=True)
class Grid:
    """A spec file read and checked: its configurations in file order, and what the runners need."""

    name: str
    configs: tuple[GridConfig, ...]
    first_seeds: int
    path: Path
    evaluation: dict | None = field(default_factory=dict)
    """The sweep's Table I evaluation (keys :data:`EVALUATION_KEYS`); None: no evaluation."""
    results: Path | None = None
    """Where the sweep writes its results table (``<results>.{csv,md,json}``)."""

    def config(self, name: str) -> GridConfig:
        for c in self.configs:
            if c.name == name:
                return c
        raise KeyError(f"{self.path}: no configuration named {name!r}; have {[c.name for c in self.configs]}")

    def trials(self) -> list[Trial]:
        """Every trial, in run order: the first ``first_seeds`` seeds of every config in file order, then the
        other seeds, config by config."""
        first = [(c, s) for c in self.configs for s in c.seeds[: self.first_seeds]]
        rest = [(c, s) for c in self.configs for s in c.seeds[self.first_seeds:]]
        return [c.trial(s) for c, s in first + rest]


def is_done(trial: Trial, data_root: str | None = None) -> bool:
    """Whether ``trial`` has a finished model that matches its settings and the data."""
    return cached_model(trial.settings, trial.out_dir, data_root) is not None


def pending(grid: Grid, data_root: str | None = None, only: list[str] | None = None) -> list[Trial]:
    """The trials of ``grid``, in run order, without a finished model that matches their settings: what both
    runners train. ``only``: the trials of these configurations only (SpecError naming ``--only`` for a name
    the grid does not have)."""
    if only is not None:
        unknown = [c for c in only if c not in {g.name for g in grid.configs}]
        if unknown:
            raise SpecError(f"--only: {grid.path} has no configuration {unknown}; "
                            f"it has {[c.name for c in grid.configs]}")
    return [t for t in grid.trials() if (only is None or t.config in only) and not is_done(t, data_root)]


# ---------------------------------------------------------------------------------------------------------------
# Reading and checking a file


def _settings(where: str, table: Any, what: str) -> dict:
    if not isinstance(table, dict):
        raise SpecError(f"{where}: '{what}' must be a table of settings, got {table!r}")
    out = {}
    for k, v in table.items():
        if k == "seed":
            raise SpecError(f"{where}: '{what}' sets 'seed'; give the seeds in 'seeds'")
        try:
            out[k] = check_setting(k, v)
        except ValueError as e:
            raise SpecError(f"{where}: {what}: {e}") from None
    return out


def _seeds(where: str, seeds: Any) -> tuple[int, ...]:
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise SpecError(f"{where}: 'seeds' must be a non-empty list of integers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"{where}: 'seeds' must be distinct, got {seeds}")
    return tuple(seeds)


def _template(where: str, key: str, value: Any, names: tuple[str, ...]) -> str:
    if not isinstance(value, str) or not value:
        raise SpecError(f"{where}: '{key}' must be a non-empty string, got {value!r}")
    try:
        value.format(**{n: "x" for n in names})
    except (KeyError, IndexError, ValueError) as e:
        raise SpecError(f"{where}: '{key}' = {value!r}: bad placeholder {e}; "
                        f"allowed: {', '.join('{' + n + '}' for n in names)}") from None
    return value


def _product(where: str, table: Any) -> list[dict]:
    """Every combination of a ``product`` table's value lists (keys in file order, the last varying fastest)."""
    if not isinstance(table, dict) or not table:
        raise SpecError(f"{where}: 'product' must map settings to lists of values, got {table!r}")
    axes = {}
    for key, values in table.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}: product setting {key!r} needs a non-empty list of values, got {values!r}")
        axes[key] = [_settings(where, {key: v}, "product")[key] for v in values]
    return [dict(zip(axes, vals, strict=True)) for vals in itertools.product(*axes.values())]


def _evaluation(path: Path, value: Any) -> dict | None:
    if value is False:
        return None
    if not isinstance(value, dict):
        raise SpecError(f"{path}: 'evaluation' must be a table of {', '.join(EVALUATION_KEYS)} or false, "
                        f"got {value!r}")
    bad = sorted(set(value) - set(EVALUATION_KEYS))
    if bad:
        raise SpecError(f"{path}: unknown evaluation key(s) {bad}; allowed: {', '.join(EVALUATION_KEYS)}")

    def whole(v: Any, least: int) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= least

    checks = {"n_vehicles": (lambda v: whole(v, 2), "an integer >= 2"),
              "n_steps": (lambda v: whole(v, 1), "an integer >= 1 (absent: whole drives)"),
              "drives": (lambda v: isinstance(v, list) and v and all(whole(d, 1) for d in v),
                         "a non-empty list of evaluation drive indices >= 1"),
              "av_every": (lambda v: isinstance(v, list) and v and all(whole(d, 1) for d in v),
                           "a non-empty list of integers >= 1 (one AV every N vehicles)"),
              "lane_changes": (lambda v: isinstance(v, list) and v and all(isinstance(m, str) for m in v),
                               'a non-empty list of lane-change models ("none" for none)')}
    for key, (ok, allowed) in checks.items():
        if key in value and not ok(value[key]):
            raise SpecError(f"{path}: evaluation {key!r} must be {allowed}, got {value[key]!r}")
    return dict(value)


def _configs(path: Path, raw: dict, grid_name: str) -> list[GridConfig]:
    default_dir = _template(str(path), "dir", raw.get("dir", DEFAULT_DIR), ("grid", "config", "seed", "trial"))
    label = _template(str(path), "trial", raw.get("trial", DEFAULT_TRIAL), ("grid", "config", "seed"))
    label = label.replace("{grid}", grid_name)
    shared = _settings(str(path), raw.get("overrides", {}), "overrides")
    default_seeds = _seeds(str(path), raw["seeds"]) if "seeds" in raw else DEFAULT_SEEDS
    entries = raw.get("config", [])
    if not isinstance(entries, list) or not entries:
        raise SpecError(f"{path}: the file has no [[config]] entry")
    out = []
    for i, c in enumerate(entries):
        if not isinstance(c, dict):
            raise SpecError(f"{path}: config #{i + 1} must be a table, got {c!r}")
        name = c.get("name")
        where = f"{path}: config {name!r}" if name is not None else f"{path}: config #{i + 1}"
        if name is None and "product" not in c:
            raise SpecError(f"{where} has no name (only a config with a 'product' may go without)")
        if name is not None and (not isinstance(name, str) or not name or "/" in name):
            raise SpecError(f"{where}: 'name' must be a non-empty string without '/'")
        bad = sorted(set(c) - set(CONFIG_KEYS))
        if bad:
            raise SpecError(f"{where}: unknown key(s) {bad}; allowed: {', '.join(CONFIG_KEYS)}")
        own = _settings(where, c.get("overrides", {}), "overrides")
        seeds = _seeds(where, c["seeds"]) if "seeds" in c else default_seeds
        template = _template(where, "dir", c.get("dir", default_dir), ("grid", "config", "seed", "trial"))
        template = template.replace("{grid}", grid_name)
        combos = _product(where, c["product"]) if "product" in c else [{}]
        for combo in combos:
            clash = sorted(set(combo) & set(own))
            if clash:
                raise SpecError(f"{where}: {clash} both in 'overrides' and in 'product'")
            axes = ",".join(f"{k}={v}" for k, v in sorted(combo.items()))
            cname = ",".join(p for p in (name, axes) if p)
            overrides = {**shared, **own, **combo}
            for s in seeds:
                try:
                    TrainSettings(seed=s, **overrides).validate()
                except ValueError as e:
                    raise SpecError(f"{where}: {cname}: {e}") from None
            out.append(GridConfig(cname, overrides, seeds, template, label, combo))
    return out


def _check_distinct(path: Path, configs: list[GridConfig]) -> None:
    names = [c.name for c in configs]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SpecError(f"{path}: configuration names repeat: {repeated}")
    for what, key in (("trial names", lambda c, s: c.label(s)), ("trial folders", lambda c, s: c.out_dir(s))):
        seen: dict = {}
        for c in configs:
            for s in c.seeds:
                k = key(c, s)
                if k in seen:
                    raise SpecError(f"{path}: {what} repeat: {seen[k]} and {c.name} seed {s} both give {k} "
                                    f"(put {{config}} and {{seed}} in the template)")
                seen[k] = f"{c.name} seed {s}"


def load_grid(path: str | os.PathLike) -> Grid:
    """Read and check a spec file (TOML); nothing runs when it is bad (:class:`SpecError`, which names the file,
    the configuration and the key). A YAML sweep file of the former format is refused with the converted file's
    name."""
    path = Path(path)
    if path.suffix in (".yaml", ".yml"):
        raise SpecError(f"{path}: sweep files are TOML now, the same format as grid files (see grids/gap_closing.toml, "
                        f"the former sweeps/gap_closing.yaml, and README 'Grids and sweeps of trainings')")
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no grid file at {path}") from None
    except IsADirectoryError:
        raise SpecError(f"{path}: a folder, expected a grid file (TOML)") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    unknown = sorted(set(raw) - set(TOP_KEYS))
    if unknown:
        raise SpecError(f"{path}: unknown top-level key(s) {unknown}; allowed: {', '.join(TOP_KEYS)}")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name or any(ch in name for ch in "/\\ {}"):
        raise SpecError(f"{path}: 'name' must be a non-empty string without spaces, slashes or braces, "
                        f"got {name!r}")
    first = raw.get("first_seeds", DEFAULT_FIRST_SEEDS)
    if not isinstance(first, int) or isinstance(first, bool) or first < 0:
        raise SpecError(f"{path}: 'first_seeds' must be an integer >= 0, got {first!r}")
    configs = _configs(path, raw, name)
    _check_distinct(path, configs)
    results = _template(str(path), "results", raw.get("results", DEFAULT_RESULTS), ("grid",))
    return Grid(name, tuple(configs), first, path, _evaluation(path, raw.get("evaluation", {})),
                REPO_ROOT / results.format(grid=name))
