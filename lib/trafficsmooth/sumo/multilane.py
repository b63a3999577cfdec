"""The controllers on the multi-lane SUMO highway: ``figures/sumo_multilane.csv`` (issue 21).

Every (evaluation drive, controller, model seed, penetration) of :class:`MultilaneSpec` runs on the highway of
:mod:`trafficsmooth.sumo.highway` (3 lanes, a leader per lane, SUMO humans with the fitted LC2013 parameters of
``data/sumo_lc2013_calibrated.json``, AVs that keep their lane) against the all-human highway of the same drive
and settings, and is scored by :func:`~trafficsmooth.sumo.highway_metrics.score_highway`. Columns: MPG gain by the
paper's definition (and x >= 0), throughput change, cut-ins in front of AVs per AV-hour and of all followers per
vehicle-hour, collisions (all, with an AV as the follower, with a human as the follower, at a lane change; gap
<= 0 samples), vehicles escaped past every leader, the minimum gap. Runs go drive by drive, resuming from
``<out>.partial.jsonl`` (:func:`trafficsmooth.sumo.table.rows_by_drive`).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from ..common.paths import MODELS_DIR
from ..data.drives import eval_drive, load_drive
from ..evaluation.evaluate import make_controller
from ..evaluation.jobs import models_idm_set
from .highway import HighwayJob, HighwayRecord, run_highway
from .highway_metrics import score_highway
from .lc_calibration import calibrated_lane_change
from .runner import in_processes
from .table import tabulate_by_drive

MULTILANE_COLUMNS = ("index", "drive", "controller", "seed", "penetration_pct", "av_every", "leaders", "shift_s",
                     "mpg_gain_pct", "mpg_gain_pct_x_ge_0", "throughput_change_pct", "cut_ins_per_av_h",
                     "cut_ins_per_veh_h", "cut_outs_per_veh_h", "baseline_cut_ins_per_veh_h", "collisions",
                     "av_follower", "human_follower", "at_lane_change", "gap_le_0", "baseline_collisions",
                     "escaped", "baseline_escaped", "min_gap_m", "mpg", "baseline_mpg", "vehicles", "wall_s")


@dataclass(frozen=True)
class MultilaneSpec:
    """What the table covers: evaluation drives, AV spacings (per lane), RL seeds
    (``models_dir/planner_seed<s>/model.zip``), classic controllers, followers per lane, lanes, the leaders'
    setting (:data:`~trafficsmooth.sumo.highway.LEADER_MODES`) and shift, whole drives unless ``n_steps``."""

    drives: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    av_every: tuple[int, ...] = (25, 10)
    seeds: tuple[int, ...] = (0, 1, 2, 3)
    classic: tuple[str, ...] = ("fs",)
    n_per_lane: int = 70
    lanes: int = 3
    leaders: str = "shifted"
    shift_s: float = 60.0
    n_steps: int | None = None
    models_dir: str = str(MODELS_DIR)
    data_root: str | None = field(default=None, compare=False)

    def models(self) -> dict[int, str]:
        out = {s: str(Path(self.models_dir) / f"planner_seed{s}" / "model.zip") for s in self.seeds}
        for s, p in out.items():
            if not Path(p).is_file():
                raise FileNotFoundError(f"model of seed {s} not found: {p} (train it, or pass other --seeds)")
        return out

    def record(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("data_root")
        d["models_dir"] = os.path.relpath(self.models_dir) if os.path.isabs(self.models_dir) else self.models_dir
        d["lane_change"] = dict(calibrated_lane_change())
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def drive_jobs(spec: MultilaneSpec, index: int) -> list[HighwayJob]:
    """The all-human run of one drive, then every controller, seed and penetration."""
    drive = load_drive(eval_drive(index), spec.data_root)
    models = spec.models()
    base = HighwayJob(drive, n_per_lane=spec.n_per_lane, lanes=spec.lanes, n_steps=spec.n_steps,
                      idm=models_idm_set(models), leaders=spec.leaders, shift_s=spec.shift_s,
                      lane_change=calibrated_lane_change(), data_root=spec.data_root, label="idm:-1")
    jobs = [base]
    controllers = [("rl", p, s) for s, p in models.items()] + [(c, None, -1) for c in spec.classic]
    for k in spec.av_every:
        for name, model, seed in controllers:
            jobs.append(replace(base, av_every=k, controller=name, model=model, label=f"{name}:{seed}"))
    return jobs


def run_scored(job: HighwayJob) -> dict[str, Any]:
    """Run and score one job in this process (a worker's: one SUMO simulation per process)."""
    rec = _record_worker(job)
    return score_highway(rec, job.warmup_end) | {"wall_s": rec.wall["total"]}


def _pct(new: float, old: float) -> float:
    return float(100.0 * (new / old - 1.0)) if old else float("nan")


def multilane_rows(index: int, jobs: list[HighwayJob], results: list[dict[str, Any]]) -> list[dict]:
    base = results[0]
    rows = []
    for job, m in zip(jobs[1:], results[1:], strict=True):
        name, seed = job.label.split(":")
        assert job.av_every is not None
        rows.append(dict(
            index=index, drive=job.drive.name, controller=name, seed=int(seed),
            penetration_pct=round(100.0 / job.av_every, 3), av_every=job.av_every, leaders=job.leaders,
            shift_s=job.shift_s, mpg_gain_pct=_pct(m["system_mpg"], base["system_mpg"]),
            mpg_gain_pct_x_ge_0=_pct(m["system_mpg_x_ge_0"], base["system_mpg_x_ge_0"]),
            throughput_change_pct=_pct(m["throughput_veh_per_h"], base["throughput_veh_per_h"]),
            cut_ins_per_av_h=m["cut_ins_per_av_h"], cut_ins_per_veh_h=m["cut_ins_per_veh_h"],
            cut_outs_per_veh_h=m["cut_outs_per_veh_h"], baseline_cut_ins_per_veh_h=base["cut_ins_per_veh_h"],
            collisions=m["collisions"], av_follower=m["av_follower"], human_follower=m["human_follower"],
            at_lane_change=m["at_lane_change"], gap_le_0=m["gap_le_0"], baseline_collisions=base["collisions"],
            escaped=m["escaped"], baseline_escaped=base["escaped"], min_gap_m=m["min_gap_m"], mpg=m["system_mpg"],
            baseline_mpg=base["system_mpg"], vehicles=m["vehicles"], wall_s=m["wall_s"]))
    return rows


def multilane_table(spec: MultilaneSpec, stem: str | os.PathLike, workers: int = 1,
                    progress: bool = True) -> pd.DataFrame:
    """Every row of ``spec`` (columns :data:`MULTILANE_COLUMNS`), drive by drive with resume."""
    rows = tabulate_by_drive(spec.record(), spec.drives, stem, lambda i: drive_jobs(spec, i),
                             lambda jobs: in_processes(run_scored, jobs, workers), multilane_rows,
                             "SUMO multi-lane runs", progress)
    return pd.DataFrame(rows, columns=list(MULTILANE_COLUMNS))


def multilane_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per drive, controller and penetration: mean (min, max) MPG gain over seeds, throughput change, cut-ins in
    front of AVs per AV-hour, collisions with an AV as the follower and in all."""
    g = table.groupby(["index", "controller", "penetration_pct"], sort=False)
    return g.agg(seeds=("seed", "nunique"), mpg_gain_mean=("mpg_gain_pct", "mean"),
                 mpg_gain_min=("mpg_gain_pct", "min"), mpg_gain_max=("mpg_gain_pct", "max"),
                 throughput_change_mean=("throughput_change_pct", "mean"),
                 cut_ins_per_av_h=("cut_ins_per_av_h", "mean"), av_follower_collisions=("av_follower", "sum"),
                 collisions=("collisions", "sum"), escaped=("escaped", "sum")).reset_index()


def _record_worker(job: HighwayJob) -> HighwayRecord:
    extra = {"data_root": job.data_root} if job.controller != "idm" else {}
    return run_highway(job, make_controller(job.controller, job.model, **extra))


def run_record(job: HighwayJob) -> HighwayRecord:
    """The record of one multi-lane run, made in a worker process (libsumo holds one simulation per process)."""
    return next(in_processes(_record_worker, [job]))
