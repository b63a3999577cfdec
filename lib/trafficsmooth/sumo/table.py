"""The controllers in both engines, one lane: ``figures/sumo_crosscheck.csv`` (issue 21).

Every (drive, controller, model seed, penetration) of :class:`TableSpec` runs in the project's simulator and in
SUMO, each against its own engine's all-IDM platoon on the same drive (run once per drive and engine), and
:func:`crosscheck_rows` puts them side by side: each engine's MPG gain by the paper's definition (and the
x >= 0 variant), the collisions of each engine, the largest speed difference on the AVs and the humans, the
minimum gaps. :func:`summary` gives, per drive, controller and penetration, the project's gains over the model
seeds (mean, min, max), SUMO's, and whether SUMO's mean lies inside the project's seed spread.

The project's humans obey its safe-speed bound by default (``human_safe_speed``, the authors' humans); SUMO's
follow pure IDM. That difference alone moves the all-IDM MPG by up to 1.7 % on drives 3-6 (README "SUMO"), so
the table is also made with the bound off (a named variant: ``--human-safe-speed off``), where the humans of
both engines compute the same IDM.

The work goes drive by drive; each finished drive's rows are appended to ``<out>.partial.jsonl`` (with the
spec), so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from ..common.paths import FIGURES_DIR, MODELS_DIR, OUTPUT_DIR
from ..common.variants import VARIANTS, variant_name
from ..data.drives import eval_drive, load_drive
from ..evaluation.jobs import models_idm_set
from .crosscheck import compare_runs, metrics_of
from .runner import EngineRun, Job, run_sumo_jobs

TABLE_COLUMNS = ("index", "drive", "controller", "seed", "penetration_pct", "av_every", "human_safe_speed",
                 "project_mpg_gain_pct", "sumo_mpg_gain_pct", "gain_diff_pp", "project_mpg_gain_pct_x_ge_0",
                 "sumo_mpg_gain_pct_x_ge_0", "project_collisions", "sumo_collisions", "sumo_reported_collisions",
                 "project_mpg", "sumo_mpg", "project_baseline_mpg", "sumo_baseline_mpg", "max_dv_avs",
                 "max_dv_humans", "project_min_gap_m", "sumo_min_gap_m", "project_wall_s", "sumo_wall_s")
"""Columns of the table, one row per drive, controller, model seed (-1: none) and penetration."""


@dataclass(frozen=True)
class TableSpec:
    """What the table covers: evaluation drives ``drives`` (1..6), AV spacings ``av_every`` (25 = 4 %, 10 = 10 %),
    the RL policies ``models_dir/planner_seed<s>/model.zip`` of ``seeds``, the classic controllers ``classic``,
    ``n_vehicles`` followers, whole drives unless ``n_steps``, the project's human safe-speed bound
    ``human_safe_speed``; ``data_root`` the I-24 folder (None: the default)."""

    drives: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    av_every: tuple[int, ...] = (25, 10)
    seeds: tuple[int, ...] = (0, 1, 2, 3)
    classic: tuple[str, ...] = ("fs", "pi")
    n_vehicles: int = 200
    n_steps: int | None = None
    human_safe_speed: bool = True
    models_dir: str = str(MODELS_DIR)
    data_root: str | None = field(default=None, compare=False)

    def models(self) -> dict[int, str]:
        """``{seed: model.zip}``; FileNotFoundError naming the first missing one."""
        out = {s: str(Path(self.models_dir) / f"planner_seed{s}" / "model.zip") for s in self.seeds}
        for s, p in out.items():
            if not Path(p).is_file():
                raise FileNotFoundError(f"model of seed {s} not found: {p} (train it, or pass other --seeds)")
        return out

    def controllers(self) -> list[tuple[str, str | None, int]]:
        """(controller, model file, model seed) of every row of a drive and penetration."""
        return [("rl", p, s) for s, p in self.models().items()] + [(c, None, -1) for c in self.classic]

    def record(self) -> dict[str, Any]:
        """The spec as JSON-ready parameters (the data folder left out: it does not change the numbers)."""
        d = asdict(self)
        d.pop("data_root")
        d["models_dir"] = os.path.relpath(self.models_dir) if os.path.isabs(self.models_dir) else self.models_dir
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def _gain(new: float, old: float) -> float:
    return float(100.0 * (new / old - 1.0)) if old and math.isfinite(old) and math.isfinite(new) else float("nan")


def drive_jobs(spec: TableSpec, index: int) -> list[Job]:
    """The jobs of one evaluation drive, in pairs (project, SUMO): the all-IDM baseline first, then every
    controller, model seed and penetration."""
    drive = load_drive(eval_drive(index), spec.data_root)
    idm = models_idm_set(spec.models())
    common: dict[str, Any] = dict(n_steps=spec.n_steps, idm=idm, human_safe_speed=spec.human_safe_speed,
                                  data_root=spec.data_root)
    jobs = [Job(e, drive, spec.n_vehicles, label="baseline", **common) for e in ("project", "sumo")]
    for k in spec.av_every:
        for name, model, seed in spec.controllers():
            for e in ("project", "sumo"):
                jobs.append(Job(e, drive, spec.n_vehicles, controller=name, av_every=k, model=model,
                                label=f"{name}:{seed}", **common))
    return jobs


def crosscheck_rows(spec: TableSpec, index: int, runs: Sequence[EngineRun]) -> list[dict]:
    """The rows of one drive from the runs of :func:`drive_jobs` (same order)."""
    base = {r.job.engine: metrics_of(r) for r in runs[:2]}
    rows = []
    for project, sumo in zip(runs[2::2], runs[3::2], strict=True):
        c = compare_runs(project, sumo)
        mp, ms = metrics_of(project), metrics_of(sumo)
        k = project.job.av_every
        assert k is not None
        name, seed = project.job.label.split(":")
        row = dict(index=index, drive=project.job.drive.name, controller=name, seed=int(seed),
                   penetration_pct=round(100.0 / k, 3), av_every=k, human_safe_speed=spec.human_safe_speed,
                   project_mpg_gain_pct=_gain(mp["system_mpg"], base["project"]["system_mpg"]),
                   sumo_mpg_gain_pct=_gain(ms["system_mpg"], base["sumo"]["system_mpg"]),
                   project_mpg_gain_pct_x_ge_0=_gain(mp["system_mpg_x_ge_0"], base["project"]["system_mpg_x_ge_0"]),
                   sumo_mpg_gain_pct_x_ge_0=_gain(ms["system_mpg_x_ge_0"], base["sumo"]["system_mpg_x_ge_0"]),
                   project_collisions=int(c["project_collisions"]), sumo_collisions=int(c["sumo_collisions"]),
                   sumo_reported_collisions=int(c["sumo_reported_collisions"]),
                   project_mpg=c["project_mpg"], sumo_mpg=c["sumo_mpg"],
                   project_baseline_mpg=base["project"]["system_mpg"], sumo_baseline_mpg=base["sumo"]["system_mpg"],
                   max_dv_avs=c.get("max_dv_avs", float("nan")), max_dv_humans=c.get("max_dv_humans", float("nan")),
                   project_min_gap_m=c["project_min_gap_m"], sumo_min_gap_m=c["sumo_min_gap_m"],
                   project_wall_s=c["project_wall_s"], sumo_wall_s=c["sumo_wall_s"])
        row["gain_diff_pp"] = row["sumo_mpg_gain_pct"] - row["project_mpg_gain_pct"]
        rows.append(row)
    return rows


def _done_drives(path: Path, record: dict) -> dict[int, list[dict]]:
    """The rows of the drives a former run of the same spec finished (none when the file is another spec's)."""
    if not path.is_file():
        return {}
    lines = path.read_text().splitlines()
    if not lines or json.loads(lines[0]).get("spec") != record:
        return {}
    done: dict[int, list[dict]] = {}
    for line in lines[1:]:
        entry = json.loads(line)
        done[int(entry["index"])] = entry["rows"]
    return done


def rows_by_drive(record: dict, drives: Sequence[int], stem: str | os.PathLike,
                  run_drive: Callable[[int], list[dict]]) -> list[dict]:
    """``run_drive(index)`` for every drive not already in ``<stem>.partial.jsonl`` of the same spec ``record``,
    each drive's rows appended there as it finishes (an interrupted run resumes); every drive's rows in order."""
    partial = partial_path(stem)
    done = _done_drives(partial, record)
    if not done:
        partial.parent.mkdir(parents=True, exist_ok=True)
        partial.write_text(json.dumps({"spec": record}) + "\n")
    for index in drives:
        if index not in done:
            rows = run_drive(index)
            with partial.open("a") as f:
                f.write(json.dumps({"index": index, "rows": rows}) + "\n")
            done[index] = rows
    return [r for i in drives for r in done[i]]


def tabulate_by_drive(record: dict, drives: Sequence[int], stem: str | os.PathLike,
                      jobs_of: Callable[[int], list], run: Callable[[list], Iterable],
                      rows_of: Callable[[int, list, list], list[dict]], desc: str, progress: bool = True) -> list[dict]:
    """The rows of every drive (:func:`rows_by_drive`, with resume): ``rows_of(index, jobs, results)`` of the
    results of ``run(jobs_of(index))``, with one progress bar over every job."""
    bar = tqdm(total=len(drives) * len(jobs_of(drives[0])), desc=desc, disable=not progress)

    def run_drive(index: int) -> list[dict]:
        jobs = jobs_of(index)
        results = []
        for r in run(jobs):
            results.append(r)
            bar.update()
        return rows_of(index, jobs, results)

    try:
        return rows_by_drive(record, drives, stem, run_drive)
    finally:
        bar.close()


def crosscheck_table(spec: TableSpec, stem: str | os.PathLike, workers: int = 1,
                     progress: bool = True) -> pd.DataFrame:
    """Every row of :class:`TableSpec` (columns :data:`TABLE_COLUMNS`), drive by drive, resuming from
    ``<stem>.partial.jsonl`` (module docstring); the caller saves the table and removes the partial file."""
    rows = tabulate_by_drive(spec.record(), spec.drives, stem, lambda i: drive_jobs(spec, i),
                             lambda jobs: run_sumo_jobs(jobs, workers),
                             lambda i, _, runs: crosscheck_rows(spec, i, runs), "SUMO cross-check runs", progress)
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per drive, controller and penetration: each engine's gain over the model seeds (mean, min, max), the
    difference of the means (pp), and whether SUMO's mean lies within the project's seed range (None for a
    controller of one seed)."""
    g = table.groupby(["index", "controller", "penetration_pct"], sort=False)
    out = g.agg(seeds=("seed", "nunique"),
                project_gain_mean=("project_mpg_gain_pct", "mean"), project_gain_min=("project_mpg_gain_pct", "min"),
                project_gain_max=("project_mpg_gain_pct", "max"), sumo_gain_mean=("sumo_mpg_gain_pct", "mean"),
                sumo_gain_min=("sumo_mpg_gain_pct", "min"), sumo_gain_max=("sumo_mpg_gain_pct", "max"),
                project_collisions=("project_collisions", "sum"), sumo_collisions=("sumo_collisions", "sum"))
    out = out.reset_index()
    out["gain_diff_pp"] = out["sumo_gain_mean"] - out["project_gain_mean"]
    within = (out["sumo_gain_mean"] >= out["project_gain_min"]) & (out["sumo_gain_mean"] <= out["project_gain_max"])
    out["within_seed_range"] = within.astype(object).where(out["seeds"] > 1, None)  # no range of one seed
    return out


def partial_path(stem: str | os.PathLike) -> Path:
    """Where :func:`rows_by_drive` keeps the finished drives of an unfinished run: ``<stem>.partial.jsonl``."""
    stem = Path(stem)
    return stem.with_name(stem.name + ".partial.jsonl")



TABLE_NAME = "sumo_crosscheck"


def output_stem(spec: TableSpec, out: str | os.PathLike | None = None, smoke: bool = False) -> Path:
    """Where the table goes (:func:`stem_for`, with :class:`TableSpec`'s defaults)."""
    return stem_for(TABLE_NAME, spec.record(), TableSpec().record(), out, smoke)


def stem_for(name: str, record: dict, default: dict, out: str | os.PathLike | None = None,
             smoke: bool = False) -> Path:
    """Where table ``name`` goes: ``out`` when given; a smoke run in ``output/smoke/<name>/``; the default spec in
    ``figures/<name>``; any other in ``figures/variants/<name>/<settings>/`` (never over the default output)."""
    if out is not None:
        return Path(out).with_suffix("") if Path(out).suffix in (".csv", ".md", ".json") else Path(out)
    if smoke:
        return OUTPUT_DIR / "smoke" / name / name
    changed = {k: v for k, v in record.items() if v != default.get(k)}
    if not changed:
        return FIGURES_DIR / name
    for k, v in changed.items():
        if isinstance(v, bool):
            changed[k] = "on" if v else "off"
    return FIGURES_DIR / VARIANTS / name / variant_name(changed) / name
