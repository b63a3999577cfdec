"""How close a set of trained policies comes to the paper: Table I cells, smoothing along the platoon, and
one distance to the paper per configuration.

* :func:`evaluate_models` runs every (model seed, drive, penetration, lane-change set) of Table I against the
  all-IDM platoon (the rows of :func:`trafficsmooth.studies.table1.table1`, both MPG definitions), and, for the
  runs without lane changes, the smoothing metrics of every platoon slot (:func:`slot_smoothing`).
* :func:`table1_cells`: one row per cell and MPG definition, the machine-readable Table I.
* :func:`distance_to_paper`: mean |ours - paper| over the 24 cells, the cells within tolerance, and the
  paper's trends as pass counts (computed for the paper's own numbers too, as the reference).

Smoothing metrics of one vehicle over the common window [t0, end of drive] (:func:`common_window`):
``speed_std_m_s`` (standard deviation of speed), ``accel_rms_m_s2`` (RMS of the applied acceleration) and
``wave_std_m_s``: the standard deviation of speed minus its own centred :data:`WAVE_TREND_S`-second moving
average, i.e. the stop-and-go part of the speed once the slow trend of the traffic is removed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import cast

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ..common.outputs import atomic_path, write_json
from ..controllers.base import IDMController
from ..data.drives import eval_drive, file_sha256, load_drive
from ..evaluation.evaluate import simulate
from ..evaluation.jobs import keep_record, models_human_accel, models_idm_set, run_jobs
from ..evaluation.metrics import MPG_DEFINITIONS, Recorder
from ..evaluation.smoothing import LAGGED_COLUMNS, common_span, lagged_smoothing, run_lags
from ..sim.idm import idm_params
from ..sim.simulator import AV, Platoon
from .cells import TABLE1_AV_EVERY, TABLE1_DRIVES, TABLE1_LANE_CHANGES
from .table1 import PAPER_TABLE1, RUN_COLUMNS, table1_jobs, table1_row

WAVE_TREND_S = 120.0
"""Length (s) of the moving average removed from a speed trace before its wave amplitude is measured."""
TABLE1_INDICES = TABLE1_DRIVES
"""The evaluation drives (:data:`~trafficsmooth.studies.cells.TABLE1_DRIVES`, by this module's older name)."""
CELL_COLUMNS = ("index", "penetration_pct", "lane_changes", "mpg_definition", "mean_pct", "std_pct", "n_seeds",
                "paper_pct")
SMOOTHING_METRICS = ("speed_std_m_s", "accel_rms_m_s2", "wave_std_m_s")


# ---------------------------------------------------------------------------------------------------------------
# Smoothing along the platoon


def controlled_since(rec: Recorder, slots: Sequence[int]) -> float:
    """First time (s) at which every vehicle in ``slots`` is at a position >= 0 (AVs control from there on);
    +inf if that never happens."""
    x = rec.x[: rec.n][:, list(slots)]
    ok = np.flatnonzero((x >= 0.0).all(axis=1))
    return float(ok[0] * rec.dt) if ok.size else math.inf


def common_window(recs: Sequence[Recorder], slots: Sequence[int]) -> tuple[float, float]:
    """The window (s) over which runs of one drive are compared: from the latest :func:`controlled_since` of
    ``slots`` over the runs to the end of the shortest run."""
    t0 = max(controlled_since(r, slots) for r in recs)
    t1 = min((r.n - 1) * r.dt for r in recs)
    return t0, t1


def slot_series(rec: Recorder) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The slots of a run without lane changes in platoon order (0 = trajectory leader) and their speed,
    acceleration and wave part (speed minus its centred :data:`WAVE_TREND_S` moving average), (n_samples,
    n_slots) each, and their kinds."""
    n, dt = rec.n, rec.dt
    kinds = rec.kind[0]
    cols = np.flatnonzero(kinds >= 0)
    v, a = rec.v[:n][:, cols], rec.a[:n][:, cols]
    trend = pd.DataFrame(v).rolling(round(WAVE_TREND_S / dt), center=True, min_periods=1).mean().to_numpy()
    return cols, v, a, v - trend, kinds[cols]


def slot_smoothing(rec: Recorder, window: tuple[float, float], lags: np.ndarray | None = None,
                   span: float | None = None) -> pd.DataFrame:
    """Smoothing metrics of every slot (0 = trajectory leader) of a run without lane changes, over ``window``,
    and over each vehicle's window shifted by its lag behind the leader (``lags``, s, per slot; by default the
    run's own, :func:`~trafficsmooth.evaluation.smoothing.run_lags`) for ``span`` s (by default the longest that
    fits).

    Columns: ``slot``, ``kind`` (leader / human / av), ``av_number`` (1, 2, ... for AVs, 0 otherwise),
    :data:`SMOOTHING_METRICS`, and the lagged metrics with the ratios to the vehicle ahead and to the AV ahead
    (:func:`trafficsmooth.evaluation.smoothing.lagged_smoothing`,
    :data:`~trafficsmooth.evaluation.smoothing.LAGGED_COLUMNS`). Empty when the window is empty.
    """
    t = np.arange(rec.n) * rec.dt
    sel = (t >= window[0]) & (t <= window[1])
    if sel.sum() < 3:
        return pd.DataFrame(columns=["slot", "kind", "av_number", *SMOOTHING_METRICS, *LAGGED_COLUMNS])
    cols, v, a, wave, kinds = slot_series(rec)
    av_number = np.cumsum(kinds == AV) * (kinds == AV)
    table = pd.DataFrame({
        "slot": cols,
        "kind": np.array(["leader", "human", "av"])[kinds],
        "av_number": av_number,
        "speed_std_m_s": v[sel].std(axis=0),
        "accel_rms_m_s2": np.sqrt((a[sel] ** 2).mean(axis=0)),
        "wave_std_m_s": wave[sel].std(axis=0),
    })
    lags = run_lags(rec, window, wave) if lags is None else lags
    span = common_span([rec], window, [lags]) if span is None else span
    return pd.concat([table, lagged_smoothing(rec, window, v, a, wave, lags, span, av_number)], axis=1)


# ---------------------------------------------------------------------------------------------------------------
# Evaluation of a configuration


def evaluation_spawn(idm: str, drives: Sequence[int] = TABLE1_INDICES, data_root: str | None = None) -> str:
    """The start-gap rule of an evaluation with humans of IDM set ``idm``: the IDM equilibrium, or the authors' rule
    when the set has no equilibrium at some drive's first speed."""
    first_speeds = [load_drive(eval_drive(i), data_root).v[0] for i in drives]
    return "equilibrium" if all(v < idm_params(idm).v0 for v in first_speeds) else "authors"


def evaluate_models(models: Mapping[int, str | os.PathLike], drives: Sequence[int] = TABLE1_INDICES,
                    av_every: Sequence[int] = TABLE1_AV_EVERY,
                    lane_changes: Sequence[str | None] = TABLE1_LANE_CHANGES, n_vehicles: int = 200,
                    n_steps: int | None = None, lc_seed: int = 0, idm: str | None = None,
                    data_root: str | None = None, progress: bool = True,
                    spawn: str | None = None, human_accel: str | None = None,
                    workers: int = 1) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Table I runs and per-slot smoothing of the models ``{seed: model.zip}`` of one configuration, in ``workers``
    processes (:func:`~trafficsmooth.evaluation.jobs.run_jobs`; the same rows in the same order for any number).

    Returns ``(runs, smoothing)``: ``runs`` has the columns of :data:`trafficsmooth.studies.table1.RUN_COLUMNS`
    (``spawn`` is the start-gap rule used); ``smoothing`` one row per (controller, model seed, drive, AV
    spacing, slot) for the runs without lane changes, ``controller`` "idm" (model seed -1) or "rl". The
    humans follow ``idm`` (default: the models' IDM set); the start gaps follow ``spawn`` (default: the IDM
    equilibrium, or the authors' rule for an IDM set without equilibrium at some drive's first speed;
    column ``spawn``); every follower's acceleration bounds follow ``human_accel`` (default: the models' training
    setting, :func:`~trafficsmooth.evaluation.jobs.models_human_accel`).
    """
    idm = models_idm_set(models) if idm is None else idm
    human_accel = models_human_accel(models) if human_accel is None else human_accel
    spawn = evaluation_spawn(idm, drives, data_root) if spawn is None else spawn
    bar = tqdm(total=len(models) * len(av_every) * len(lane_changes) * len(drives), desc="fidelity runs", unit="run",
               disable=not progress)
    rows, smooth = [], []
    for i in drives:  # one drive at a time, so that only its records are held for the smoothing metrics
        jobs = [replace(job, record_hook=keep_record if job.lane_changes is None else None)
                for k in av_every for lc in lane_changes
                for job in table1_jobs(models, [i], [k], [lc], n_vehicles, n_steps, lc_seed, idm, spawn, data_root,
                                       human_accel=human_accel)]
        rl_recs: dict[tuple[int, int], Recorder] = {}
        for r in run_jobs(jobs, workers, progress=False):
            # these runs tables count the distinct followers scored (cut-ins included) in n_vehicles
            rows.append(table1_row(r.job, r.drive, r.n_steps, r.metrics) | {"n_vehicles": r.metrics["n_vehicles"]})
            if r.extra is not None:
                rl_recs[(r.job.controller.model_seed, r.job.av_every)] = r.extra
            bar.update(1)
        if rl_recs:
            smooth.extend(_drive_smoothing(load_drive(eval_drive(i), data_root), i, rl_recs, n_vehicles,
                                           dict(idm=idm, seed=lc_seed, n_steps=n_steps, spawn=spawn,
                                                human_accel=human_accel)))
    bar.close()
    runs = pd.DataFrame(rows, columns=[*RUN_COLUMNS])
    smoothing = pd.concat(smooth, ignore_index=True) if smooth else pd.DataFrame()
    return runs, smoothing


def _drive_smoothing(drive, drive_index: int, rl_recs: Mapping[tuple[int, int], Recorder], n_vehicles: int,
                     kw: dict) -> list[pd.DataFrame]:
    """Per-slot smoothing of one drive's RL runs ``{(seed, av_every): record}`` and of its all-IDM platoon,
    over their common window, and over each vehicle's lag-shifted window of one common span."""
    idm_rec = simulate(drive, Platoon.build(n_vehicles), IDMController(), **kw).recorder
    assert idm_rec is not None  # simulate always records
    av_slots = sorted({int(c) for r in rl_recs.values() for c in np.flatnonzero(r.kind[0] == AV)})
    window = common_window([idm_rec, *rl_recs.values()], av_slots)
    extra = dict(drive_index=drive_index, window_start_s=window[0], window_end_s=window[1])
    recs = [idm_rec, *rl_recs.values()]
    lags: list[np.ndarray | None] = [None] * len(recs)
    span: float | None = None
    if np.isfinite(window[0]):  # else some AV never reached x >= 0 (a short run): slot_smoothing gives empty tables
        found = [run_lags(r, window, slot_series(r)[3]) for r in recs]
        lags, span = list(found), common_span(recs, window, found)  # one span for all runs: the same part of the drive
    base = slot_smoothing(idm_rec, window, lags[0], span)
    out = [base.assign(controller="idm", model_seed=-1, av_every=k, **extra) for k in sorted({k for _, k in rl_recs})]
    out += [slot_smoothing(r, window, lag, span).assign(controller="rl", model_seed=s, av_every=k, **extra)
            for ((s, k), r), lag in zip(rl_recs.items(), lags[1:], strict=True)]
    return out


# ---------------------------------------------------------------------------------------------------------------
# Table I cells and the distance to the paper


def table1_cells(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per Table I cell and MPG definition: :data:`CELL_COLUMNS` (``mpg_definition`` is ``paper``
    or ``x_ge_0``; ``lane_changes`` ``none``, ``paper`` or ``calibrated``; percentages in %)."""
    out = []
    for d in MPG_DEFINITIONS:
        col = f"mpg_gain_pct_{d}"
        g = runs.groupby(["drive_index", "av_every", "lane_changes"], sort=True)[col]
        agg = g.agg(["mean", "std", "count"]).reset_index()
        paper = runs.groupby(["drive_index", "av_every", "lane_changes"], sort=True)["paper_mpg_gain_pct"].first()
        out.append(pd.DataFrame({
            "index": agg["drive_index"].astype(int),
            "penetration_pct": (100.0 / agg["av_every"]).round(1),
            "lane_changes": agg["lane_changes"],
            "mpg_definition": d,
            "mean_pct": agg["mean"],
            "std_pct": agg["std"],
            "n_seeds": agg["count"].astype(int),
            "paper_pct": paper.to_numpy(),
        }))
    cells = pd.concat(out, ignore_index=True)
    return cells[list(CELL_COLUMNS)]


def _ordered_pairs_pass(values: Sequence[float] | np.ndarray, increasing: bool = True) -> tuple[int, int]:
    """How many adjacent pairs of ``values`` move in the stated direction, out of how many (NaN pairs skipped)."""
    v = np.asarray(values, dtype=float)
    d = np.diff(v)
    d = d[np.isfinite(d)]
    ok = d >= 0 if increasing else d <= 0
    return int(ok.sum()), len(d)


def trend_counts(cells: pd.DataFrame, column: str = "mean_pct") -> dict[str, tuple[int, int]]:
    """The paper's Table I trends as (passes, of how many) for ``column`` of paper-definition cells.

    ``10pct_ge_4pct``: 10 % >= 4 % on drives 2-6, with and without lane changes (10 comparisons);
    ``without_ge_with_lc``: without >= with lane changes, every drive and penetration (12);
    ``increasing_with_index``: gain increasing from drive 1 to drive 6, adjacent pairs in every column (20).
    """
    c = cells[(cells["mpg_definition"] == "paper") & cells["lane_changes"].isin(["none", "paper"])]
    val = {(int(r["index"]), float(r["penetration_pct"]), r["lane_changes"]): r[column] for _, r in c.iterrows()}
    def count(pairs) -> tuple[int, int]:
        ok = [(a, b) for a, b in pairs if a is not None and b is not None and np.isfinite(a) and np.isfinite(b)]
        return sum(a >= b for a, b in ok), len(ok)

    out = {
        "10pct_ge_4pct": count((val.get((i, 10.0, lc)), val.get((i, 4.0, lc)))
                               for i in range(2, 7) for lc in ("none", "paper")),
        "without_ge_with_lc": count((val.get((i, p, "none")), val.get((i, p, "paper")))
                                    for i in range(1, 7) for p in (10.0, 4.0)),
        "increasing_with_index": count((val.get((i + 1, p, lc)), val.get((i, p, lc)))
                                       for p in (10.0, 4.0) for lc in ("none", "paper") for i in range(1, 6)),
    }
    return out


def av_speed_std_trend(smoothing: pd.DataFrame, drive_index: int = 6, av_every: int = 25,
                       metric: str = "speed_std_m_s") -> tuple[int, int]:
    """Adjacent AV pairs (AV 1 -> AV 2 -> ...) whose seed-mean ``metric`` decreases, on one drive and spacing."""
    s = smoothing[(smoothing["controller"] == "rl") & (smoothing["drive_index"] == drive_index)
                  & (smoothing["av_every"] == av_every) & (smoothing["kind"] == "av")]
    if s.empty:
        return (0, 0)
    means = s.groupby("av_number")[metric].mean().sort_index()
    return _ordered_pairs_pass(means.to_numpy(), increasing=False)


def distance_to_paper(cells: pd.DataFrame, smoothing: pd.DataFrame | None = None) -> dict:
    """One configuration's distance to the paper (paper MPG definition, the 24 cells of Table I).

    Keys: ``mean_abs_diff_pp``, ``max_abs_diff_pp``, ``cells``, ``within_1std_or_2pp``,
    ``within_1std_or_3pp``, the trends of :func:`trend_counts` as ``<trend>_pass`` / ``<trend>_of`` (and
    ``paper_<trend>_pass`` for the paper's own numbers), ``av_std_decreasing_pass`` / ``_of`` (drive 6, 4 %),
    ``min_cell_pct`` (the smallest gain on drives 2-6, where there are waves to smooth).
    """
    c = cells[(cells["mpg_definition"] == "paper") & cells["paper_pct"].notna()]
    diff = (c["mean_pct"] - c["paper_pct"]).abs()
    std = c["std_pct"].fillna(0.0)
    out = {
        "cells": len(c),
        "mean_abs_diff_pp": float(diff.mean()),
        "max_abs_diff_pp": float(diff.max()),
        "within_1std_or_2pp": int((diff <= np.maximum(std, 2.0)).sum()),
        "within_1std_or_3pp": int((diff <= np.maximum(std, 3.0)).sum()),
        "min_cell_pct": float(c.loc[c["index"] >= 2, "mean_pct"].min()),
    }
    ours, paper = trend_counts(cells), trend_counts(cells, "paper_pct")
    for k, (p, n) in ours.items():
        out[f"{k}_pass"], out[f"{k}_of"], out[f"paper_{k}_pass"] = p, n, paper[k][0]
    if smoothing is not None and len(smoothing):
        out["av_std_decreasing_pass"], out["av_std_decreasing_of"] = av_speed_std_trend(smoothing)
    return out


# ---------------------------------------------------------------------------------------------------------------
# A whole grid


def _model_sha(paths: Mapping[int, os.PathLike]) -> dict[str, str]:
    return {str(s): file_sha256(p) for s, p in sorted(paths.items())}


def evaluate_grid(grid, out_dir: str | os.PathLike, data_root: str | None = None, n_vehicles: int = 200,
                  n_steps: int | None = None, configs: Sequence[str] | None = None, lc_seed: int = 0,
                  progress: bool = True, eval_spawn_authors: Sequence[str] = (),
                  eval_idm: Mapping[str, str] | None = None,
                  workers: int = 1) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Evaluate every configuration of ``grid`` (a :class:`trafficsmooth.studies.grid.Grid`) whose models exist.

    Per configuration, ``out_dir/<config>/runs.csv`` and ``smoothing.csv`` are written, with ``result.json``
    (the models' checksums and the evaluation settings); a configuration whose ``result.json`` matches its
    models and settings is read back, not rerun; a configuration just evaluated is read back from what was written
    too, so that the tables are the same whether or not the cache was there. Returns (runs, smoothing, summary) over
    all of them, with a ``configuration`` column; ``summary`` has one row per configuration:
    :func:`distance_to_paper` (paper MPG definition), its seeds and its overrides.

    The configurations named in ``eval_spawn_authors`` are evaluated a second time with the authors' start
    gaps in the evaluation platoon too (an evaluation convention the paper does not state), reported as
    ``<configuration> [eval spawn: authors]``. A configuration named in ``eval_idm`` (``{configuration: IDM
    set}``) is also evaluated with humans of that IDM set (not the one its models were trained with), reported as
    ``<configuration> [eval idm: <set>]``. The runs of a configuration not read back go in ``workers`` processes.
    """
    import json
    from pathlib import Path

    out_dir = Path(out_dir)
    all_runs, all_smooth, summary = [], [], []
    eval_idm = dict(eval_idm or {})
    jobs = ([(cfg, None, None) for cfg in grid.configs]
            + [(cfg, "authors", None) for cfg in grid.configs if cfg.name in eval_spawn_authors]
            + [(cfg, None, eval_idm[cfg.name]) for cfg in grid.configs if cfg.name in eval_idm])
    for cfg, spawn, idm in jobs:
        if configs is not None and cfg.name not in configs:
            continue
        models = cfg.finished_models(data_root)
        if not models:
            continue
        name, folder = cfg.name, out_dir / cfg.name
        if spawn is not None:
            name, folder = f"{cfg.name} [eval spawn: {spawn}]", out_dir / f"{cfg.name}__eval_spawn_{spawn}"
        if idm is not None:
            name, folder = f"{cfg.name} [eval idm: {idm}]", out_dir / f"{cfg.name}__eval_idm_{idm}"
        human_accel = models_human_accel(models)
        key = {"models_sha256": _model_sha(models), "n_vehicles": n_vehicles, "n_steps": n_steps,
               "lc_seed": lc_seed, "overrides": cfg.overrides, **({"eval_spawn": spawn} if spawn else {}),
               **({"eval_idm": idm} if idm else {}), **({"human_accel": human_accel} if human_accel != "none" else {})}
        eval_idm_set = idm or models_idm_set(models)
        if (spawn or evaluation_spawn(eval_idm_set, data_root=data_root)) == "authors":
            # a cached run from before the baselines started where the controlled platoon starts (the authors'
            # rule gives AV slots other gaps) is stale: this entry makes it rerun
            key["baseline_start"] = "controlled platoon"
        result = folder / "result.json"
        if not (result.is_file() and json.loads(result.read_text()).get("key") == json.loads(json.dumps(key))):
            fresh, fresh_smoothing = evaluate_models(models, n_vehicles=n_vehicles, n_steps=n_steps, lc_seed=lc_seed,
                                                     idm=idm, data_root=data_root, progress=progress, spawn=spawn,
                                                     human_accel=human_accel, workers=workers)
            folder.mkdir(parents=True, exist_ok=True)
            for frame, fname in ((fresh, "runs.csv"), (fresh_smoothing, "smoothing.csv")):
                with atomic_path(folder / fname) as tmp:
                    frame.to_csv(tmp, index=False, float_format="%.6g")
            write_json(result, {"key": key, "configuration": name, "seeds": sorted(models)})
        # always the cache as written (6 digits), so that a run that makes it and one that reads it back give the
        # same tables and figures
        runs = pd.read_csv(folder / "runs.csv", keep_default_na=False, na_values=[""])
        smoothing = pd.read_csv(folder / "smoothing.csv")
        runs = runs.assign(configuration=name)
        smoothing = smoothing.assign(configuration=name)
        dist = distance_to_paper(table1_cells(runs), smoothing)
        summary.append({"configuration": name, "seeds": " ".join(map(str, sorted(models))),
                        "n_seeds": len(models), **dist, "collisions": int(np.nansum(runs["collisions"])),
                        "overrides": json.dumps(cfg.overrides, sort_keys=True)})
        all_runs.append(runs)
        all_smooth.append(smoothing)
    return _concat(all_runs), _concat(all_smooth), pd.DataFrame(summary)


def _concat(frames: list[pd.DataFrame]) -> pd.DataFrame:
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


# ---------------------------------------------------------------------------------------------------------------
# Shapes for the figures


RUN_LABELS = {10: "10 %", 25: "4 %"}


def smoothing_profiles(smoothing: pd.DataFrame, drive_index: int, metric: str = "wave_std_m_s",
                       av_every: Sequence[int] = (25, 10)) -> tuple[dict, dict]:
    """Per platoon slot, ``metric`` mean and std over model seeds for all-IDM and each AV spacing on one drive.

    Returns (profiles, av_slots) for :func:`trafficsmooth.viz.study_plots.smoothing_profile`: ``{label: (slot, mean,
    std)}`` with labels "all IDM", "4 %", "10 %", and ``{label: AV slots}``.
    """
    s = smoothing[smoothing["drive_index"] == drive_index]
    profiles: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    av_slots: dict[str, np.ndarray] = {}
    base = s[s["controller"] == "idm"].drop_duplicates("slot").sort_values("slot")
    if len(base):
        profiles["all IDM"] = (base["slot"].to_numpy(), base[metric].to_numpy(), np.zeros(len(base)))
    for k in av_every:
        r = s[(s["controller"] == "rl") & (s["av_every"] == k)]
        if r.empty:
            continue
        g = r.groupby("slot")[metric]
        label = RUN_LABELS.get(k, f"{100 / k:.3g} %")
        profiles[label] = (g.mean().index.to_numpy(), g.mean().to_numpy(), g.std().to_numpy())
        av_slots[label] = np.sort(r.loc[r["kind"] == "av", "slot"].unique())
    return profiles, av_slots


def av_table(smoothing: pd.DataFrame, drive_index: int = 6, av_every: int = 25) -> pd.DataFrame:
    """The Fig. 2 table: the trajectory leader and each AV (in platoon order), every smoothing metric as mean
    and std over model seeds, with the same slot's value in the all-IDM platoon beside it; each vehicle's
    metrics over its lag-shifted window and the ratios to the vehicle ahead and the AV ahead too (where the
    smoothing table has them: :func:`trafficsmooth.evaluation.smoothing.lagged_smoothing`)."""
    s = smoothing[(smoothing["drive_index"] == drive_index) & (smoothing["av_every"] == av_every)]
    rl = s[(s["controller"] == "rl") & s["kind"].isin(["leader", "av"])]
    base = s[s["controller"] == "idm"].drop_duplicates("slot").set_index("slot")
    rows = []
    for slot, g in rl.groupby("slot", sort=True):
        n = int(g["av_number"].iloc[0])
        row = {"vehicle": "trajectory leader" if n == 0 else f"AV {n}", "slot": int(cast(int, slot)), "n_seeds": len(g)}
        for m in (*SMOOTHING_METRICS, *(c for c in LAGGED_COLUMNS if c in s.columns)):
            row[f"{m}_mean"] = float(g[m].mean())
            row[f"{m}_std"] = float(g[m].std()) if len(g) > 1 else float("nan")
            row[f"{m}_all_idm"] = float(base[m].get(slot, np.nan)) if len(base) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def dot_plot_data(runs: pd.DataFrame, definition: str = "paper") -> tuple[list[str], dict, dict]:
    """Cells of Table I in the paper's order as labels ("6 · 4% w/o LC"), the per-seed gains of each cell
    (by ``definition``) and the paper's value, for :func:`trafficsmooth.viz.study_plots.table1_dots`."""
    col = f"mpg_gain_pct_{definition}"
    labels, values, paper = [], {}, {}
    for config in PAPER_TABLE1:
        for i in TABLE1_INDICES:
            label = f"{i} · {config}"
            sel = runs[(runs["config"] == config) & (runs["drive_index"] == i)]
            labels.append(label)
            values[label] = sel[col].to_numpy(dtype=float)
            paper[label] = PAPER_TABLE1[config][i - 1]
    return labels, values, paper
