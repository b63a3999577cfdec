"""Beyond the paper: the evaluations a reader asks for next, each a table of whole-drive runs.

Every run is :func:`trafficsmooth.evaluation.jobs.run_job` of one controller against the all-IDM platoon on the
same drive (paper's MPG definition, ``mpg_gain_pct``; the ``x_ge_0`` variant beside it), without lane
changes. A controller is a :class:`ControllerSpec`: "rl" (a trained policy, ``model`` = its ``model.zip``,
``model_seed`` its seed), "fs" or "pi" (:mod:`trafficsmooth.controllers.classic`).

* :func:`controller_runs` - the RL seeds, the FollowerStopper and the PI controller on the same cells, with
  the physical bound of each drive (:mod:`trafficsmooth.evaluation.bounds`) and the share of it each run captures;
* :func:`penetration_runs` - the same controllers over penetration rates;
* :func:`gap_threshold_runs` - the policies under other gap-closing thresholds h_max = max(g, τ v), and
  :func:`retrained_threshold_runs` - policies retrained for some of them;
* :func:`generalisation_runs` - the policies on every drive they were not trained on, both directions;
  :func:`weakest_drives` - the drives where they gain least.

:func:`study_runs` runs any list of :class:`~trafficsmooth.evaluation.jobs.Job` through the evaluation engine
(:func:`trafficsmooth.evaluation.jobs.run_jobs`: ``workers`` processes, one torch thread each, a progress bar)
and gives one row per job, in the order of the jobs.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import cast

import numpy as np
import pandas as pd

from ..data.drives import catalogue, eval_drive, load_drive
from ..evaluation.bounds import captured_share, physical_bound
from ..evaluation.jobs import ControllerSpec, Job, JobResult, controller_of, rl_specs, run_jobs
from .cells import TABLE1_AV_EVERY, TABLE1_DRIVES
from .grid import load_grid

PENETRATIONS_PCT = (1, 2, 4, 7, 10, 15, 20, 100)
"""Penetration rates of the sweep (%); each is realised as one AV every round(100 / p) followers."""
GAP_THRESHOLDS = ((60.0, 3.0), (60.0, 6.0), (120.0, 3.0), (120.0, 6.0), (120.0, 9.0), (240.0, 6.0),
                  (240.0, 12.0))
"""(g m, τ s) of the gap-threshold sweep, around the paper's (120 m, 6 s)."""
RUN_METRICS = ("mpg_gain_pct", "mpg_gain_pct_x_ge_0", "system_mpg", "baseline_system_mpg", "throughput_change_pct",
               "distance_change_pct", "collisions", "min_gap_m", "av_failsafe_share", "av_gap_closing_share", "n_avs")


def penetration_av_every(pct: float) -> int:
    """One AV every N followers for a penetration of ``pct`` % (N = round(100 / pct))."""
    if not 0 < pct <= 100:
        raise ValueError(f"a penetration must be in (0, 100] %, got {pct}")
    return max(1, round(100.0 / pct))


def classic_specs(names: Iterable[str] = ("fs", "pi")) -> list[ControllerSpec]:
    return [ControllerSpec(n) for n in names]


def study_row(result: JobResult) -> dict:
    """The metrics row of one job: its tags, drive, controller, AV spacing, h_max and :data:`RUN_METRICS`."""
    job, m = result.job, result.metrics
    n_avs = len(range(0, job.n_vehicles, job.av_every))
    row = dict(job.tags)
    row.update(drive=result.drive, controller=job.controller.name,
               model_seed=job.controller.model_seed, av_every=job.av_every,
               penetration_pct=100.0 * n_avs / job.n_vehicles, n_vehicles=job.n_vehicles, n_steps=result.n_steps,
               gap_closing_min_m=result.gap_closing.min_gap, gap_closing_time_s=result.gap_closing.time_gap)
    row.update({k: m.get(k) for k in RUN_METRICS if k != "n_avs"}, n_avs=n_avs)
    return row


def study_runs(jobs: Sequence[Job], workers: int = 1, progress: bool = True, desc: str = "runs") -> pd.DataFrame:
    """:func:`~trafficsmooth.evaluation.jobs.run_jobs`, one :func:`study_row` per job, in order."""
    return pd.DataFrame([study_row(r) for r in run_jobs(jobs, workers, progress, desc)])


# ---------------------------------------------------------------------------------------------------------------
# Studies


def controller_runs(models: Mapping[int, str | os.PathLike], drives: Sequence[int] = TABLE1_DRIVES,
                    av_every: Sequence[int] = TABLE1_AV_EVERY, classic: Sequence[str] = ("fs", "pi"),
                    n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                    workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """Every controller on every (evaluation drive, AV spacing): the RL seeds of ``models`` and ``classic``.

    Adds the drive's physical bound (``bound_mpg``: followers at the leader's mean speed, leader as driven),
    ``share_of_bound`` (the share of the possible gain captured) and ``bound_gain_pct`` (the bound's gain
    over the all-IDM platoon).
    """
    specs = rl_specs(models) + classic_specs(classic)
    jobs = [Job(eval_drive(i), spec, k, n_vehicles, n_steps, data_root=data_root, tags=(("drive_index", i),))
            for i in drives for k in av_every for spec in specs]
    runs = study_runs(jobs, workers, progress, desc="controllers")
    bounds = {i: physical_bound(load_drive(eval_drive(i), data_root), n_vehicles,
                                n_steps)["followers_constant_speed_mpg"] for i in drives}
    runs["bound_mpg"] = runs["drive_index"].map(bounds)
    runs["bound_gain_pct"] = 100.0 * (runs["bound_mpg"] / runs["baseline_system_mpg"] - 1.0)
    runs["share_of_bound"] = [captured_share(m, b, u) for m, b, u in
                              zip(runs["system_mpg"], runs["baseline_system_mpg"], runs["bound_mpg"], strict=True)]
    return runs


PLANNER_TARGET_SOURCES = ("drive", "constant", "other drive")
"""What the planner policies see in :func:`planner_use_runs`: their own drive's targets (the paper's), the
constant 33 m/s of the no-planner policies, or another evaluation drive's targets."""


def other_drive_index(index: int) -> int:
    """The evaluation drive whose targets replace drive ``index``'s: free-flow drive 1's, drive 6's for drive 1."""
    return 6 if index == 1 else 1


def planner_use_runs(models: Mapping[int, str | os.PathLike], drives: Sequence[int] = (6,),
                     av_every: Sequence[int] = (25,), n_vehicles: int = 200, n_steps: int | None = None,
                     data_root: str | None = None, workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """Do the planner policies use the planner? Each model seed on each drive with its own drive's targets,
    the constant 33 m/s target, and another drive's targets (:func:`other_drive_index`); column
    ``targets`` says which (:data:`PLANNER_TARGET_SOURCES`), ``targets_drive`` the drive the targets came from."""
    jobs = []
    for i in drives:
        sources = {"drive": None, "constant": "constant", "other drive": eval_drive(other_drive_index(i))}
        for name, source in sources.items():
            for spec in rl_specs(models):
                options = (("targets_from", source),) if source is not None else ()
                spec = ControllerSpec(spec.name, spec.model, spec.model_seed, options)
                tags = (("drive_index", i), ("targets", name),
                        ("targets_drive", {"drive": i, "constant": -1}.get(name, other_drive_index(i))))
                jobs += [Job(eval_drive(i), spec, k, n_vehicles, n_steps, data_root=data_root, tags=tags)
                         for k in av_every]
    return study_runs(jobs, workers, progress, desc="planner targets")


def planner_pair_runs(with_planner: Mapping[int, str | os.PathLike], without_planner: Mapping[int, str | os.PathLike],
                      drives: Sequence[int] = TABLE1_DRIVES, av_every: Sequence[int] = (25,),
                      n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                      workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """The planner ablation's runs for its confidence intervals: every model seed of both arms (``{seed:
    model.zip}`` trained with and without the speed planner) on every drive and AV spacing, one lane, column
    ``speed_planner`` the arm (:func:`planner_ablation_ci` pairs them by model seed)."""
    jobs = [Job(eval_drive(i), spec, k, n_vehicles, n_steps, data_root=data_root,
                tags=(("drive_index", i), ("speed_planner", arm)))
            for arm, models in ((True, with_planner), (False, without_planner))
            for spec in rl_specs(models) for i in drives for k in av_every]
    return study_runs(jobs, workers, progress, desc="planner ablation pairs")


PLANNER_CI_COLUMNS = ("index", "penetration_pct", "n_pairs", "mean_diff_pp", "ci_low_pp", "ci_high_pp",
                      "std_diff_pp", "mean_with_pct", "mean_without_pct")
"""Columns of :func:`planner_ablation_ci` (``figures/planner_ablation_ci.csv``)."""


def planner_ablation_ci(runs: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Per (drive, AV spacing) of :func:`planner_pair_runs`: the paired difference of the MPG gain with minus
    without the planner (pp) over the model seeds both arms have, with its Student-t ``confidence`` interval
    (mean ± t_{n-1} s / sqrt(n); NaN bounds below 2 pairs): :data:`PLANNER_CI_COLUMNS`."""
    from scipy import stats

    rows = []
    for key, cell in runs.groupby(["drive_index", "av_every"], sort=True):
        i, k = cast(tuple[int, int], key)
        arms = cell.pivot_table(index="model_seed", columns="speed_planner", values="mpg_gain_pct")
        pairs = arms.dropna() if {True, False} <= set(arms.columns) else arms.iloc[0:0]
        diff = (pairs[True] - pairs[False]).to_numpy(dtype=float) if len(pairs) else np.array([])
        n = diff.size
        mean = float(diff.mean()) if n else math.nan
        sd = float(diff.std(ddof=1)) if n > 1 else math.nan
        half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * sd / math.sqrt(n)) if n > 1 else math.nan
        rows.append({"index": int(i), "penetration_pct": round(100.0 / int(k), 1), "n_pairs": n,
                     "mean_diff_pp": mean, "ci_low_pp": mean - half, "ci_high_pp": mean + half, "std_diff_pp": sd,
                     "mean_with_pct": float(pairs[True].mean()) if n else math.nan,
                     "mean_without_pct": float(pairs[False].mean()) if n else math.nan})
    return pd.DataFrame(rows, columns=list(PLANNER_CI_COLUMNS))


AUTHORS_KNOWN_INDICES = (3, 4, 6)
"""Evaluation drives known to be the authors' (data/splits.json's description); indices 1, 2 and 5 are ours."""


def candidate_drives(data_root: str | None = None) -> pd.DataFrame:
    """The candidate evaluation drives: the west drives with real INRIX that are not training drives, with their
    waviness (data/catalogue's definition), their role (``eval <i>`` or ``left out``) and whether the authors are
    known to have used them (:data:`AUTHORS_KNOWN_INDICES`)."""
    from ..data.drives import load_splits

    cat = catalogue("west", data_root)
    splits = load_splits()
    cand = cat[cat["has_inrix"] & ~cat["drive"].isin(splits["train"])].copy()
    index = {name: i for i, name in enumerate(splits["eval"], start=1)}
    cand["drive_index"] = cand["drive"].map(index).astype("Int64")
    cand["role"] = [f"eval {index[d]}" if d in index else "left out" for d in cand["drive"]]
    cand["known_from_authors"] = cand["drive_index"].isin(AUTHORS_KNOWN_INDICES).fillna(False).astype(bool)
    cols = ["drive", "role", "drive_index", "known_from_authors", "waviness_m_s_per_s", "mean_speed_m_s",
            "duration_s"]
    return cand.sort_values("waviness_m_s_per_s")[cols].reset_index(drop=True)


def drive_runs(models: Mapping[int, str | os.PathLike], drives: Sequence[str],
               av_every: Sequence[int] = TABLE1_AV_EVERY, n_vehicles: int = 200, n_steps: int | None = None,
               data_root: str | None = None, workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """The RL seeds of ``models`` on drives given by name (Table I's cells without lane changes, any drive)."""
    jobs = [Job(d, spec, k, n_vehicles, n_steps, data_root=data_root) for d in drives for k in av_every
            for spec in rl_specs(models)]
    return study_runs(jobs, workers, progress, desc="drives")


def summarize_controllers(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (drive, penetration, controller): mean and std over model seeds (one run for FS, PI)."""
    g = runs.groupby(["drive_index", "av_every", "controller"], sort=True)
    out = g.agg(penetration_pct=("penetration_pct", "first"), mpg_gain_pct_mean=("mpg_gain_pct", "mean"),
                mpg_gain_pct_std=("mpg_gain_pct", "std"), mpg_gain_pct_x_ge_0_mean=("mpg_gain_pct_x_ge_0", "mean"),
                throughput_change_pct_mean=("throughput_change_pct", "mean"),
                distance_change_pct_mean=("distance_change_pct", "mean"),
                share_of_bound_mean=("share_of_bound", "mean"),
                av_failsafe_share_mean=("av_failsafe_share", "mean"), bound_gain_pct=("bound_gain_pct", "first"),
                collisions=("collisions", "sum"), n_runs=("mpg_gain_pct", "count")).reset_index()
    return out


def controller_layout(summary: pd.DataFrame) -> pd.DataFrame:
    """The controllers side by side in Table I's layout: one row per drive, one column per (penetration,
    controller), each cell "MPG gain [± std] (throughput change)"."""
    order = {"rl": 0, "fs": 1, "pi": 2}
    names = {"rl": "RL", "fs": "FS", "pi": "PI"}
    rows = []
    for i, sub in summary.groupby("drive_index", sort=True):
        row: dict = {"Index": int(cast(int, i)), "bound gain": f"{sub['bound_gain_pct'].iloc[0]:+.2f}%"}
        for _, r in sub.sort_values(["av_every", "controller"], key=lambda c: c.map(order) if c.name == "controller"
                                    else c).iterrows():
            cell = f"{r['mpg_gain_pct_mean']:+.2f}%"
            if r["n_runs"] > 1 and math.isfinite(r["mpg_gain_pct_std"]):
                cell += f" ± {r['mpg_gain_pct_std']:.2f}"
            cell += f" ({r['throughput_change_pct_mean']:+.1f}% veh/h)"
            row[f"{r['penetration_pct']:.0f}% {names.get(r['controller'], r['controller'])}"] = cell
        rows.append(row)
    return pd.DataFrame(rows)


def penetration_runs(models: Mapping[int, str | os.PathLike], penetrations: Sequence[float] = PENETRATIONS_PCT,
                     drives: Sequence[int] = TABLE1_DRIVES, classic: Sequence[str] = ("fs",),
                     n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                     workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """The controllers at every penetration rate on every evaluation drive (column ``target_pct``)."""
    specs = rl_specs(models) + classic_specs(classic)
    jobs = [Job(eval_drive(i), spec, penetration_av_every(p), n_vehicles, n_steps, data_root=data_root,
                tags=(("drive_index", i), ("target_pct", float(p))))
            for i in drives for p in penetrations for spec in specs]
    return study_runs(jobs, workers, progress, desc="penetrations")


PENETRATION_SUMMARY = ("penetration_pct", "mpg_gain_pct", "mpg_gain_pct_x_ge_0", "throughput_change_pct",
                       "distance_change_pct", "collisions", "av_failsafe_share")
"""The columns of :func:`summarize_penetration`, each the mean over the drives (and seeds)."""


def summarize_penetration(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (controller, target penetration) of :func:`penetration_runs`: the means of
    :data:`PENETRATION_SUMMARY` (``figures/penetration_sweep_summary.csv``)."""
    return runs.groupby(["controller", "target_pct"], sort=True)[list(PENETRATION_SUMMARY)].mean().reset_index()


def summarize_thresholds(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per gap-closing threshold (g m, τ s) of :func:`gap_threshold_runs`: mean gains and changes, the
    collisions summed, the number of runs (``figures/gap_threshold_summary.csv``)."""
    return runs.groupby(["gap_closing_min_m", "gap_closing_time_s"], sort=True).agg(
        mpg_gain_pct_mean=("mpg_gain_pct", "mean"), mpg_gain_pct_x_ge_0_mean=("mpg_gain_pct_x_ge_0", "mean"),
        throughput_change_pct_mean=("throughput_change_pct", "mean"),
        distance_change_pct_mean=("distance_change_pct", "mean"), collisions=("collisions", "sum"),
        n_runs=("mpg_gain_pct", "count")).reset_index()


def gap_threshold_runs(models: Mapping[int, str | os.PathLike],
                       thresholds: Sequence[tuple[float, float]] = GAP_THRESHOLDS,
                       drives: Sequence[int] = TABLE1_DRIVES, av_every: int = 25, n_vehicles: int = 200,
                       n_steps: int | None = None, data_root: str | None = None, workers: int = 1,
                       progress: bool = True) -> pd.DataFrame:
    """The policies under each h_max = max(g, τ v) of ``thresholds`` (applied by the wrapper and shown to the
    policy in its observation), at evaluation time only; each keeps the forced acceleration it was trained
    with."""
    for g, tau in thresholds:
        if not (g > 0 and tau > 0):
            raise ValueError(f"thresholds: every (g, τ) must be positive, got ({g}, {tau})")
    specs = rl_specs(models)
    trained = {spec: controller_of(spec, data_root).gap_closing for spec in specs}
    jobs = [Job(eval_drive(i), spec, av_every, n_vehicles, n_steps, data_root=data_root,
                gap_closing=replace(trained[spec], min_gap=float(g), time_gap=float(tau)), tags=(("drive_index", i),))
            for i in drives for g, tau in thresholds for spec in specs]
    return study_runs(jobs, workers, progress, desc="gap thresholds")


def retrained_threshold_runs(grid_file: str | os.PathLike, drives: Sequence[int] = TABLE1_DRIVES,
                             av_every: int = 25, n_vehicles: int = 200, n_steps: int | None = None,
                             data_root: str | None = None, workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """The finished models of a grid file of h_max retrainings (``grids/gap_threshold.toml``), each evaluated
    under the threshold it was trained with (column ``trained_for``: the configuration's name). Empty when
    no model of the grid is finished."""
    grid = load_grid(grid_file)
    jobs = [Job(eval_drive(i), ControllerSpec("rl", str(path), seed), av_every, n_vehicles, n_steps,
                data_root=data_root, tags=(("drive_index", i), ("trained_for", cfg.name)))
            for cfg in grid.configs for seed, path in cfg.finished_models(data_root).items() for i in drives]
    return study_runs(jobs, workers, progress, desc="retrained") if jobs else pd.DataFrame()


def generalisation_drives(directions: Sequence[str] = ("west", "east"), data_root: str | None = None,
                          include_training: bool = False) -> pd.DataFrame:
    """The drives of ``directions`` with their role (train / eval N / unseen), waviness and INRIX availability."""
    frames = [catalogue(d, data_root) for d in directions]
    table = pd.concat(frames, ignore_index=True)
    table["role"] = table["role"].replace("", "unseen")
    if not include_training:
        table = table[table["role"] != "train"]
    return table.reset_index(drop=True)


def generalisation_runs(models: Mapping[int, str | os.PathLike], drives: pd.DataFrame, av_every: int = 25,
                        n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                        workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """The policies on every drive of ``drives`` (a :func:`generalisation_drives` table), with its columns."""
    info = drives.set_index("drive")
    jobs = [Job(name, spec, av_every, n_vehicles, n_steps, data_root=data_root,
                tags=(("direction", info.at[name, "direction"]), ("role", info.at[name, "role"]),
                      ("waviness_m_s_per_s", float(cast(float, info.at[name, "waviness_m_s_per_s"]))),
                      ("mean_speed_m_s", float(cast(float, info.at[name, "mean_speed_m_s"]))),
                      ("has_inrix", bool(info.at[name, "has_inrix"]))))
            for name in drives["drive"] for spec in rl_specs(models)]
    return study_runs(jobs, workers, progress, desc="drives")


def weakest_drives(runs: pd.DataFrame, n: int = 5) -> pd.DataFrame:
    """Every drive whose mean gain over seeds is negative, and at least the ``n`` smallest gains, with what
    may explain them: waviness (a drive in the lowest quarter is called free flow), mean speed, whether real
    INRIX reached the planner, the throughput and distance changes. Column ``negative`` marks the former."""
    g = runs.groupby("drive", sort=False).agg(
        direction=("direction", "first"), role=("role", "first"), waviness_m_s_per_s=("waviness_m_s_per_s", "first"),
        mean_speed_m_s=("mean_speed_m_s", "first"), has_inrix=("has_inrix", "first"),
        mpg_gain_pct_mean=("mpg_gain_pct", "mean"), mpg_gain_pct_min=("mpg_gain_pct", "min"),
        throughput_change_pct_mean=("throughput_change_pct", "mean"),
        distance_change_pct_mean=("distance_change_pct", "mean"), n_seeds=("mpg_gain_pct", "count")).reset_index()
    g = g.sort_values("mpg_gain_pct_mean").reset_index(drop=True)
    g["negative"] = g["mpg_gain_pct_mean"] < 0
    out = g[g["negative"] | (g.index < n)].copy()
    free_flow = out["waviness_m_s_per_s"] < np.nanpercentile(g["waviness_m_s_per_s"], 25)
    out["likely_reason"] = np.where(free_flow, "free flow: little wave energy to remove",
                                    "waves, but the policy removes little of them")
    return out.reset_index(drop=True)
