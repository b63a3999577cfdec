"""Table I (§IV): the paper's numbers (:data:`PAPER_TABLE1`, :data:`PAPER_PLANNER_ABLATION`), the runs behind
every cell (:func:`table1`: each (model seed, drive, penetration, lane-change set) a job of the evaluation engine,
:mod:`trafficsmooth.evaluation.jobs`), and their shapes: :func:`summarize_table1`, :func:`paper_layout`,
:func:`mpg_by_seed`, :func:`planner_ablation`, :func:`planner_ablation_by_seed` (of two runs tables read by
:func:`read_runs`)."""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from ..data.drives import load_drive
from ..evaluation.jobs import ControllerSpec, Job, models_idm_set, run_jobs
from ..sim.idm import DEFAULT_IDM
from ..sim.lanes import load_lane_change_params
from .cells import TABLE1_AV_EVERY, TABLE1_DRIVES, TABLE1_ROBUSTNESS_LANE_CHANGES, cell_jobs, table1_cells

PAPER_TABLE1: dict[str, tuple[float, ...]] = {
    "10% w/o LC": (7.33, 10.87, 14.65, 15.02, 22.58, 28.98),
    "10% w/ LC": (8.39, 12.63, 14.48, 13.19, 15.77, 18.55),
    "4% w/o LC": (4.29, 7.04, 9.02, 9.23, 17.05, 19.96),
    "4% w/ LC": (6.12, 9.42, 7.23, 8.54, 8.37, 15.40),
}
"""Table I of the paper (Lichtlé et al., ITSC 2023, §IV): system-MPG improvement (%) of 200 vehicles over the
all-IDM platoon, by evaluation drive 1..6 (entry i-1 is drive i), AV share and lane changes."""

PAPER_PLANNER_ABLATION = {"with_planner": 19.96, "without_planner": 16.87}
"""§IV: MPG improvement (%) on drive 6 at 4 % without lane changes, with and without the speed planner."""

PAPER_THROUGHPUT_DRIVE6_4PCT_LC = -5.0
"""§IV: "reducing throughput by 5 %" on drive 6 at 4 % with lane changes (%)."""

PENETRATIONS: dict[int, str] = {10: "10%", 25: "4%"}
"""AV every N vehicles -> the paper's name of the penetration rate."""

LANE_CHANGE_LABELS: dict[str | None, str] = {None: "w/o LC", "paper": "w/ LC", "calibrated": "w/ LC (calibrated)"}


def penetration_label(av_every: int) -> str:
    return PENETRATIONS.get(int(av_every), f"{100.0 / av_every:.3g}%")


def lane_change_label(lane_changes: str | None) -> str:
    return LANE_CHANGE_LABELS.get(lane_changes, f"w/ LC ({lane_changes})")


def config_label(av_every: int, lane_changes: str | None) -> str:
    """The paper's column name, e.g. ``"4% w/ LC"``."""
    return f"{penetration_label(av_every)} {lane_change_label(lane_changes)}"


def paper_value(drive_index: int, av_every: int, lane_changes: str | None) -> float:
    """The paper's Table I entry (%), NaN where the paper has none (e.g. calibrated lane changes)."""
    col = PAPER_TABLE1.get(config_label(av_every, lane_changes))
    if col is None or not 1 <= drive_index <= len(col):
        return float("nan")
    return col[drive_index - 1]





RUN_COLUMNS = ("model_seed", "drive_index", "drive", "av_every", "penetration", "lane_changes", "config",
               "system_mpg", "baseline_system_mpg", "mpg_gain_pct", "mpg_gain_pct_paper", "mpg_gain_pct_x_ge_0",
               "system_mpg_x_ge_0", "baseline_system_mpg_x_ge_0", "paper_mpg_gain_pct", "throughput_veh_per_h",
               "throughput_change_pct", "collisions", "baseline_collisions", "min_gap_m", "cut_ins", "cut_outs",
               "n_vehicles", "n_steps", "lc_seed", "idm", "spawn", "note")


TABLE1_METRICS = ("system_mpg", "baseline_system_mpg", "mpg_gain_pct", "mpg_gain_pct_paper", "mpg_gain_pct_x_ge_0",
                  "system_mpg_x_ge_0", "baseline_system_mpg_x_ge_0", "throughput_veh_per_h", "throughput_change_pct",
                  "collisions", "baseline_collisions", "min_gap_m", "cut_ins", "cut_outs")
"""Columns of :data:`RUN_COLUMNS` that come from a run's metrics."""


def table1_jobs(models: Mapping[int, str | os.PathLike], drives: Sequence[int], av_every: Sequence[int],
                lane_changes: Sequence[str | None], n_vehicles: int = 200, n_steps: int | None = None,
                lc_seed: int = 0, idm: str = DEFAULT_IDM, spawn: str = "equilibrium", data_root: str | None = None,
                record_hook=None, human_accel: str | None = None) -> list[Job]:
    """One :class:`~trafficsmooth.evaluation.jobs.Job` per (model seed, drive index, AV spacing, lane-change set),
    in that order (:func:`~trafficsmooth.studies.cells.cell_jobs`); the drive index is the job's tag
    ``drive_index``."""
    runs = [((), ControllerSpec("rl", str(p), int(s))) for s, p in models.items()]
    return cell_jobs(runs, table1_cells(drives, av_every, lane_changes), n_vehicles=n_vehicles, n_steps=n_steps,
                     data_root=data_root, lc_seed=lc_seed, idm=idm, spawn=spawn, record_hook=record_hook,
                     human_accel=human_accel)


def table1_row(job: Job, drive: str, n_steps: int, metrics: Mapping[str, Any] | None = None, note: str = "") -> dict:
    """A row of :data:`RUN_COLUMNS` for ``job`` (made by :func:`table1_jobs`) on the drive named ``drive``
    over ``n_steps`` steps; its metric columns from ``metrics`` (None: a run that could not be made, NaN, with
    the reason in ``note``)."""
    i, k, lc = dict(job.tags)["drive_index"], job.av_every, job.lane_changes
    row = dict(model_seed=job.controller.model_seed, drive_index=i, drive=drive, av_every=k,
               penetration=penetration_label(k), lane_changes=lc or "none", config=config_label(k, lc),
               paper_mpg_gain_pct=paper_value(i, k, lc), n_vehicles=job.n_vehicles, n_steps=n_steps,
               lc_seed=job.lc_seed, idm=job.idm, spawn=job.spawn, note=note)
    if metrics is not None:
        row.update({c: metrics.get(c) for c in TABLE1_METRICS})
    return row


def unavailable_lane_changes(lane_changes: Sequence[str | None]) -> dict[str | None, str]:
    """Why each lane-change set of ``lane_changes`` that cannot be loaded (e.g. "calibrated" before its
    calibration has been run) is unavailable, by set (warned too); the loadable ones are absent."""
    out: dict[str | None, str] = {}
    for lc in lane_changes:
        if lc is None:
            continue
        try:
            load_lane_change_params(lc)
        except (ImportError, ValueError, OSError) as e:
            out[lc] = f"lane-change set {lc!r} unavailable: {e}"
            warnings.warn(out[lc], stacklevel=3)
    return out


def table1(models: Mapping[int, str | os.PathLike], drives: Sequence[int] = TABLE1_DRIVES,
           av_every: Sequence[int] = TABLE1_AV_EVERY,
           lane_changes: Sequence[str | None] = TABLE1_ROBUSTNESS_LANE_CHANGES,
           n_vehicles: int = 200, n_steps: int | None = None, seed: int = 0, data_root: str | None = None,
           progress: bool = True, idm: str | None = None, spawn: str = "equilibrium",
           workers: int = 1, human_accel: str | None = None) -> pd.DataFrame:
    """Every run behind Table I: one row per (model seed, drive index, AV spacing, lane-change set).

    ``mpg_gain_pct`` is by the paper's MPG definition; ``mpg_gain_pct_x_ge_0`` by the x >= 0 variant (see
    :mod:`trafficsmooth.evaluation.metrics`). The humans follow ``idm`` (default: the IDM set the models were trained
    with, which must then be the same for all of them); ``spawn`` is the start-gap rule of every run.

    ``models`` maps model seed -> ``model.zip``. Each row is a job of the evaluation engine
    (:func:`trafficsmooth.evaluation.jobs.run_jobs`, in ``workers`` processes): the RL platoon against the all-IDM
    one (same drive, same lane-change seed ``seed``), whole drives unless ``n_steps``. A lane-change set that
    cannot be loaded (e.g. "calibrated" before its calibration has been run) gives rows of NaN with the reason
    in ``note``. Columns: :data:`RUN_COLUMNS`.
    """
    unavailable = unavailable_lane_changes(lane_changes)
    idm = models_idm_set(models) if idm is None else idm
    jobs = table1_jobs(models, drives, av_every, lane_changes, n_vehicles, n_steps, seed, idm, spawn, data_root,
                       human_accel=human_accel)
    results = iter(run_jobs([j for j in jobs if j.lane_changes not in unavailable], workers, progress,
                            desc="Table I runs"))
    rows = []
    for job in jobs:
        if job.lane_changes in unavailable:
            d = load_drive(job.drive, data_root)
            rows.append(table1_row(job, d.name, n_steps if n_steps is not None else d.n_steps - 1,
                                   note=unavailable[job.lane_changes]))
        else:
            r = next(results)
            rows.append(table1_row(job, r.drive, r.n_steps, r.metrics))
    return pd.DataFrame(rows, columns=list(RUN_COLUMNS))


def summarize_table1(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (drive index, penetration, lane changes): our MPG gain over model seeds (mean, std, min,
    max), the paper's, the difference (percentage points), whether the paper lies beyond one std of ours
    (``beyond_1std``), throughput change, collisions and cut-ins."""
    keys = ["drive_index", "av_every", "penetration", "lane_changes", "config"]
    g = runs.groupby(keys, sort=False, dropna=False)
    out = g.agg(
        mpg_gain_pct_mean=("mpg_gain_pct", "mean"),
        mpg_gain_pct_std=("mpg_gain_pct", "std"),
        mpg_gain_pct_min=("mpg_gain_pct", "min"),
        mpg_gain_pct_max=("mpg_gain_pct", "max"),
        paper_mpg_gain_pct=("paper_mpg_gain_pct", "first"),
        throughput_change_pct_mean=("throughput_change_pct", "mean"),
        collisions_total=("collisions", lambda c: float(np.nansum(c.astype(float))) if c.notna().any() else np.nan),
        cut_ins_mean=("cut_ins", "mean"),
        n_seeds=("mpg_gain_pct", "count"),
        note=("note", "first"),
    ).reset_index()
    out.insert(cast(int, out.columns.get_loc("paper_mpg_gain_pct")) + 1, "difference_pp",
               out["mpg_gain_pct_mean"] - out["paper_mpg_gain_pct"])
    out.insert(cast(int, out.columns.get_loc("difference_pp")) + 1, "beyond_1std", beyond_one_std(out))
    order = {k: i for i, k in enumerate(["none", "paper", "calibrated"])}
    out["_lc"] = out["lane_changes"].map(lambda s: order.get(s, 9))
    out = out.sort_values(["drive_index", "av_every", "_lc"]).drop(columns="_lc").reset_index(drop=True)
    return out


def beyond_one_std(summary: pd.DataFrame) -> pd.Series:
    """Per row of :func:`summarize_table1`: whether the paper's value lies more than one standard deviation
    (over our seeds) from our mean; False where either is unknown (one seed, or no paper value)."""
    diff, std = summary["difference_pp"].abs(), summary["mpg_gain_pct_std"]
    return (diff > std) & diff.notna() & std.notna()


BEYOND_MARK = " †"
"""Appended to a cell of :func:`paper_layout` whose paper value lies beyond one std of ours."""


def _pct(x: float, digits: int = 2) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:+.{digits}f}%"


def paper_layout(summary: pd.DataFrame) -> pd.DataFrame:
    """Table I as in the paper (Index x configuration), each cell "ours (paper)" as text; ours is the mean
    over model seeds, ± the standard deviation when there are several, and a dagger (:data:`BEYOND_MARK`)
    marks the cells whose paper value lies beyond one standard deviation of ours."""
    configs = list(dict.fromkeys(summary["config"]))
    rows = []
    for i, sub in summary.groupby("drive_index", sort=True):
        row: dict[str, Any] = {"Index": int(cast(int, i))}
        for c in configs:
            r = sub[sub["config"] == c]
            if r.empty:
                row[c] = ""
                continue
            r = r.iloc[0]
            ours = _pct(r["mpg_gain_pct_mean"])
            if r["n_seeds"] > 1 and math.isfinite(r["mpg_gain_pct_std"]):
                ours += f" ± {r['mpg_gain_pct_std']:.2f}"
            paper = r["paper_mpg_gain_pct"]
            row[c] = ours + (f" ({_pct(paper)})" if math.isfinite(paper) else "")
            row[c] += BEYOND_MARK if bool(r.get("beyond_1std", False)) else ""
        rows.append(row)
    return pd.DataFrame(rows)


def mpg_by_seed(runs: pd.DataFrame, av_every: int = 25, lane_changes: str = "none") -> pd.DataFrame:
    """MPG improvement (%) and collisions per drive (rows) and model seed (columns) for one configuration
    (default 4 % without lane changes), with the mean and standard deviation over seeds and the paper's value."""
    sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
    gain = sel.pivot_table(index="drive_index", columns="model_seed", values="mpg_gain_pct", aggfunc="first")
    coll = sel.pivot_table(index="drive_index", columns="model_seed", values="collisions", aggfunc="first")
    out = pd.DataFrame({"drive_index": gain.index.astype(int)})
    for s in gain.columns:
        out[f"mpg_gain_pct_seed{s}"] = gain[s].to_numpy()
    out["mpg_gain_pct_mean"] = gain.mean(axis=1).to_numpy()
    out["mpg_gain_pct_std"] = gain.std(axis=1).to_numpy() if gain.shape[1] > 1 else np.nan
    out["paper_mpg_gain_pct"] = [paper_value(int(i), av_every, None if lane_changes == "none" else lane_changes)
                                 for i in gain.index]
    for s in coll.columns:
        out[f"collisions_seed{s}"] = coll[s].to_numpy()
    return out


def lane_change_seed_spread(runs: pd.DataFrame, default_lc_seed: int = 0) -> pd.DataFrame:
    """Per (drive, penetration, lane-change set) of runs over several lane-change seeds (column ``lc_seed``)
    and model seeds: the mean gain (%) over all runs, the standard deviation across lane-change seeds (of
    their means over model seeds) and across model seeds (of their means over lane-change seeds), the
    default protocol's value (lane-change seed ``default_lc_seed``, mean over model seeds), its difference
    from the mean (pp) and the paper's value."""
    rows = []
    keys = ["drive_index", "av_every", "penetration", "lane_changes", "config"]
    for key, cell in runs.groupby(keys, sort=True):
        by_lc = cell.groupby("lc_seed")["mpg_gain_pct"].mean()
        by_model = cell.groupby("model_seed")["mpg_gain_pct"].mean()
        default = float(by_lc.get(default_lc_seed, np.nan))
        mean = float(cell["mpg_gain_pct"].mean())
        rows.append({**dict(zip(keys, key, strict=True)), "mpg_gain_pct_mean": mean,
                     "std_across_lc_seeds": float(by_lc.std()) if len(by_lc) > 1 else np.nan,
                     "std_across_model_seeds": float(by_model.std()) if len(by_model) > 1 else np.nan,
                     "default_protocol_pct": default, "mean_minus_default_pp": mean - default,
                     "paper_mpg_gain_pct": float(cell["paper_mpg_gain_pct"].iloc[0]),
                     "n_lc_seeds": len(by_lc), "n_model_seeds": len(by_model)})
    return pd.DataFrame(rows)


LC_PERCENTILE_COLUMNS = ("index", "penetration_pct", "lane_changes", "n_runs", "n_lc_seeds", "n_model_seeds",
                         "mean_pct", "p05_pct", "p50_pct", "p95_pct", "paper_pct", "paper_percentile")
"""Columns of :func:`lane_change_percentiles` (``figures/table1_lc_percentiles.csv``)."""


def lane_change_percentiles(runs: pd.DataFrame) -> pd.DataFrame:
    """Where the paper's value falls in each "w/ LC" cell's distribution of runs (every lane-change seed x model
    seed, column ``lc_seed`` and ``model_seed``): :data:`LC_PERCENTILE_COLUMNS`, one row per (drive,
    penetration, lane-change set). ``paper_percentile`` is the share (%) of runs whose gain is below the paper's,
    counting a tie as half (the mid-rank percentile: 0 below every run, 100 above every run); ``p05_pct``,
    ``p50_pct`` and ``p95_pct`` are the runs' 5th, 50th and 95th percentiles (linear interpolation)."""
    rows = []
    for key, cell in runs.groupby(["drive_index", "av_every", "lane_changes"], sort=True):
        i, k, lc = cast(tuple[int, int, str], key)
        gains = cell["mpg_gain_pct"].to_numpy(dtype=float)
        paper = float(cell["paper_mpg_gain_pct"].iloc[0])
        below, ties = float(np.sum(gains < paper)), float(np.sum(gains == paper))
        p05, p50, p95 = np.percentile(gains, [5, 50, 95])
        rows.append({"index": int(i), "penetration_pct": round(100.0 / int(k), 1), "lane_changes": lc,
                     "n_runs": int(gains.size), "n_lc_seeds": int(cell["lc_seed"].nunique()),
                     "n_model_seeds": int(cell["model_seed"].nunique()), "mean_pct": float(gains.mean()),
                     "p05_pct": float(p05), "p50_pct": float(p50), "p95_pct": float(p95), "paper_pct": paper,
                     "paper_percentile": 100.0 * (below + 0.5 * ties) / gains.size})
    return pd.DataFrame(rows, columns=list(LC_PERCENTILE_COLUMNS))


def lane_change_seed_dots(runs: pd.DataFrame) -> tuple[list[str], dict, dict]:
    """Cells as labels ("6 · 4% w/ LC"), per cell the mean gain of each lane-change seed over model seeds,
    and the paper's value: the inputs of :func:`trafficsmooth.viz.study_plots.table1_dots`."""
    labels, values, paper = [], {}, {}
    for (i, _k, config), cell in runs.groupby(["drive_index", "av_every", "config"], sort=True):
        label = f"{i} · {config}"
        labels.append(label)
        values[label] = cell.groupby("lc_seed")["mpg_gain_pct"].mean().to_numpy(dtype=float)
        paper[label] = float(cell["paper_mpg_gain_pct"].iloc[0])
    return labels, values, paper


RUNS_REQUIRED = ("model_seed", "drive_index", "drive", "av_every", "lane_changes", "mpg_gain_pct", "n_vehicles",
                 "n_steps", "lc_seed")
"""Columns of a runs table (``table1_runs*.csv``) that the planner ablation reads."""


def read_runs(path: str | os.PathLike, name: str = "runs") -> pd.DataFrame:
    """A runs table written by notebooks/table1_mpg.ipynb; errors name the parameter ``name`` and the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{name}: no runs table {path}; run notebooks/table1_mpg.ipynb first (make figures; "
                                "-p speed_planner False writes the runs without the planner)")
    runs = pd.read_csv(path, keep_default_na=False, na_values=[""])
    missing = [c for c in RUNS_REQUIRED if c not in runs.columns]
    if missing:
        raise ValueError(f"{name}: {path} is not a Table I runs table (no columns {missing})")
    return runs


def check_comparable_runs(runs_a: pd.DataFrame, runs_b: pd.DataFrame, name_a: str = "runs_with",
                          name_b: str = "runs_without") -> None:
    """ValueError unless both runs tables simulated the same platoons (vehicles, steps, lane-change seed)."""
    for col in ("n_vehicles", "n_steps", "lc_seed"):
        va, vb = sorted(set(runs_a[col])), sorted(set(runs_b[col]))
        if va != vb:
            raise ValueError(f"{name_a} and {name_b} were run with different {col} ({va} vs {vb}); rerun both "
                             "Table I runs with the same settings")


def planner_ablation(runs_with: pd.DataFrame, runs_without: pd.DataFrame, av_every: int = 25,
                     lane_changes: str = "none") -> pd.DataFrame:
    """MPG improvement with and without the speed planner per drive (mean over model seeds), at 4 % without
    lane changes by default, next to the paper's (it gives the ablation for drive 6 only)."""
    def mean_gain(runs):
        sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
        return sel.groupby("drive_index")["mpg_gain_pct"].agg(["mean", "count"])

    w, wo = mean_gain(runs_with), mean_gain(runs_without)
    idx = sorted(set(w.index) | set(wo.index))
    lc = None if lane_changes == "none" else lane_changes
    out = pd.DataFrame({
        "drive_index": idx,
        "mpg_gain_pct_with_planner": [w["mean"].get(i, np.nan) for i in idx],
        "mpg_gain_pct_without_planner": [wo["mean"].get(i, np.nan) for i in idx],
        "paper_with_planner": [paper_value(i, av_every, lc) for i in idx],
        "paper_without_planner": [PAPER_PLANNER_ABLATION["without_planner"]
                                  if (i == 6 and av_every == 25 and lc is None) else np.nan for i in idx],
        "n_seeds_with": [int(w["count"].get(i, 0)) for i in idx],
        "n_seeds_without": [int(wo["count"].get(i, 0)) for i in idx],
    })
    out.insert(3, "difference_pp", out["mpg_gain_pct_with_planner"] - out["mpg_gain_pct_without_planner"])
    return out


def planner_ablation_by_seed(runs_with: pd.DataFrame, runs_without: pd.DataFrame, av_every: int = 25,
                             lane_changes: str = "none") -> pd.DataFrame:
    """The planner ablation seed by seed: per (drive, model seed) the MPG gain with and without the planner
    (paper's definition; the same seed number is a different training run in each, started from the same
    random state), their difference, and over seeds the mean and std of each in rows with ``model_seed``
    "mean" and "std"."""
    def gains(runs):
        sel = runs[(runs["av_every"] == av_every) & (runs["lane_changes"] == lane_changes)]
        return sel.pivot_table(index="drive_index", columns="model_seed", values="mpg_gain_pct", aggfunc="first")

    w, wo = gains(runs_with), gains(runs_without)
    rows = []
    for i in sorted(set(w.index) | set(wo.index)):
        seeds = sorted(set(w.columns) | set(wo.columns))
        a = np.array([w.loc[i].get(s, np.nan) if i in w.index else np.nan for s in seeds], dtype=float)
        b = np.array([wo.loc[i].get(s, np.nan) if i in wo.index else np.nan for s in seeds], dtype=float)
        for s, x, y in zip(seeds, a, b, strict=True):
            rows.append(dict(drive_index=int(i), model_seed=str(s), with_planner_pct=x, without_planner_pct=y,
                             difference_pp=x - y))
        for name, f in (("mean", np.nanmean), ("std", lambda z: np.nanstd(z, ddof=1))):
            rows.append(dict(drive_index=int(i), model_seed=name, with_planner_pct=f(a), without_planner_pct=f(b),
                             difference_pp=f(a - b)))
    return pd.DataFrame(rows)
