"""A side-by-side comparison of named controllers on Table I's cells: the shared engine of the ACC comparison
(issue 22, :mod:`trafficsmooth.studies.acc_comparison`) and the multi-agent one (issue 23,
:mod:`trafficsmooth.studies.multiagent_comparison`).

A :class:`Comparison` names its entries (name -> legend label, in display order), says which of them are trained
policies (one run per model seed, given as ``{name: {seed: model.zip}}``) and which are fixed controllers (a
:class:`~trafficsmooth.evaluation.jobs.ControllerSpec` each), and the column that holds the entry's name
(``controller`` or ``variant``). Every run is one whole drive of Table I's layout (200 vehicles, the paper's MPG
definition, the start state and lane-change seed of Table I) through :func:`trafficsmooth.evaluation.jobs.run_jobs`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..data.drives import eval_drive
from ..evaluation.jobs import ControllerSpec, Job, keep_record, run_jobs
from .cells import TABLE1_AV_EVERY, TABLE1_DRIVES, TABLE1_LANE_CHANGES, cell_jobs, table1_cells
from .fidelity import common_window, slot_smoothing
from .studies import study_row
from .table1 import lane_change_label

_LANE_ORDER = {"none": 0, "paper": 1}

Models = Mapping[str, Mapping[int, "str | os.PathLike"]]
"""Trained entries: name -> {model seed: model.zip}."""


@dataclass(frozen=True)
class Comparison:
    """The entries of one comparison and the name of their column."""

    entries: Mapping[str, str]
    """name -> legend label, in display order."""
    trained: tuple[str, ...]
    """the entries that are trained policies (one run per model seed)."""
    fixed: Mapping[str, ControllerSpec] = field(default_factory=dict)
    """the entries that are fixed controllers."""
    column: str = "controller"
    """the column of the entry's name in the runs and tables."""
    desc: str = "comparison"
    """the progress bar's label."""

    @property
    def table_columns(self) -> tuple[str, ...]:
        """The columns of :meth:`table` (issues 22 and 23)."""
        return ("index", "penetration_pct", "lane_changes", self.column, "mean_pct", "std_pct", "n_seeds",
                "throughput_change_pct")

    def specs(self, models: Models, fixed: Sequence[str] | None = None) -> list[tuple[str, ControllerSpec]]:
        """(entry name, spec) of every run's controller, in display order: one per model seed of each entry of
        ``models`` and one for each of the ``fixed`` entries (default: all). ValueError for a name this comparison
        does not have, or a trained entry given as fixed (and the reverse)."""
        fixed = tuple(self.fixed) if fixed is None else tuple(fixed)
        for name in list(models) + list(fixed):
            if name not in self.entries or (name in models) != (name in self.trained):
                raise ValueError(f"unknown {self.column} {name!r} here; trained: {self.trained}, "
                                 f"fixed: {tuple(self.fixed)}")
        out = []
        for name in self.entries:
            if name in models:
                out += [(name, ControllerSpec("rl", str(p), int(s))) for s, p in models[name].items()]
            elif name in fixed:
                out.append((name, self.fixed[name]))
        return out

    def jobs(self, models: Models, drives: Sequence[int] = TABLE1_DRIVES, av_every: Sequence[int] = TABLE1_AV_EVERY,
             lane_changes: Sequence[str | None] = TABLE1_LANE_CHANGES, n_vehicles: int = 200,
             n_steps: int | None = None, data_root: str | None = None,
             fixed: Sequence[str] | None = None) -> list[Job]:
        """One job per (run of :meth:`specs`, drive index, AV spacing, lane-change set), tagged with the entry's
        name and ``index``; the lane-change seed is Table I's (0)."""
        runs = [((("entry", name),), spec) for name, spec in self.specs(models, fixed)]
        return cell_jobs(runs, table1_cells(drives, av_every, lane_changes), index_tag="index", n_vehicles=n_vehicles,
                         n_steps=n_steps, data_root=data_root)

    def runs(self, models: Models, drives: Sequence[int] = TABLE1_DRIVES, av_every: Sequence[int] = TABLE1_AV_EVERY,
             lane_changes: Sequence[str | None] = TABLE1_LANE_CHANGES, n_vehicles: int = 200,
             n_steps: int | None = None, data_root: str | None = None, workers: int = 1, progress: bool = True,
             fixed: Sequence[str] | None = None) -> pd.DataFrame:
        """Every run of :meth:`jobs`: :func:`~trafficsmooth.studies.studies.study_row` columns, the entry's name in
        :attr:`column` (first; or, when that is ``controller``, in its place, the registered controller then in
        ``controller_kind``), ``lane_changes`` ("none" or the set), ``cut_ins``."""
        jobs = self.jobs(models, drives, av_every, lane_changes, n_vehicles, n_steps, data_root, fixed)
        rows = []
        for result in run_jobs(jobs, workers, progress, desc=self.desc):
            row = study_row(result)
            entry = row.pop("entry")
            if self.column == "controller":  # the entry's name takes the column's place
                row["controller_kind"] = row["controller"]
                row["controller"] = entry
            else:
                row = {self.column: entry, **row}
            row["lane_changes"] = result.job.lane_changes or "none"
            row["cut_ins"] = result.metrics.get("cut_ins")
            rows.append(row)
        return pd.DataFrame(rows)

    def _ordered(self, frame: pd.DataFrame) -> pd.DataFrame:
        order = {name: i for i, name in enumerate(self.entries)}
        return (frame.assign(_c=frame[self.column].map(order),
                             _l=frame["lane_changes"].map(lambda s: _LANE_ORDER.get(s, 9)))
                .sort_values(["index", "av_every", "_l", "_c"]).drop(columns=["_c", "_l"]).reset_index(drop=True))

    def table(self, runs: pd.DataFrame) -> pd.DataFrame:
        """One row per (drive index, penetration, lane changes, entry): the MPG gain over the all-IDM platoon
        (paper's definition) as mean and std over model seeds (std NaN for one run), the number of runs and the
        mean throughput change. Columns :attr:`table_columns`."""
        g = runs.groupby(["index", "av_every", "lane_changes", self.column], sort=False)
        out = g.agg(penetration_pct=("penetration_pct", "first"), mean_pct=("mpg_gain_pct", "mean"),
                    std_pct=("mpg_gain_pct", "std"), n_seeds=("mpg_gain_pct", "count"),
                    throughput_change_pct=("throughput_change_pct", "mean")).reset_index()
        return self._ordered(out)[list(self.table_columns)]

    def shares(self, runs: pd.DataFrame) -> pd.DataFrame:
        """Per (entry, penetration, lane changes): the mean share of controlled-AV samples at the TTC failsafe and
        at the gap closing (%), collisions (sum), runs, over drives and seeds; and the same over everything per
        entry (``penetration_pct`` and ``lane_changes`` "all")."""
        def agg(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
            return frame.groupby(keys, sort=False).agg(
                failsafe_share_pct=("av_failsafe_share", lambda s: 100 * s.mean()),
                gap_closing_share_pct=("av_gap_closing_share", lambda s: 100 * s.mean()),
                collisions=("collisions", "sum"), n_runs=("mpg_gain_pct", "count")).reset_index()

        cells = agg(runs, [self.column, "penetration_pct", "lane_changes"])
        total = agg(runs, [self.column]).assign(penetration_pct="all", lane_changes="all")
        out = pd.concat([cells.astype({"penetration_pct": object}), total], ignore_index=True)
        order = {name: i for i, name in enumerate(self.entries)}
        return out.sort_values(self.column, key=lambda c: c.map(order), kind="stable").reset_index(drop=True)

    def beats(self, table: pd.DataFrame, winner: str, loser: str, drives: Sequence[int] = (2, 3, 4, 5, 6),
              lane_changes: str = "none") -> pd.DataFrame:
        """Per (drive, penetration) of ``drives``: ``winner``'s mean gain minus ``loser``'s (pp) in :meth:`table`
        rows with ``lane_changes``, and whether it is positive (``beats``; empty if either is absent)."""
        sub = table[(table["lane_changes"] == lane_changes) & table["index"].isin(drives)]
        wide = sub.pivot_table(index=["index", "penetration_pct"], columns=self.column, values="mean_pct")
        if winner not in wide or loser not in wide:
            return pd.DataFrame(columns=["index", "penetration_pct", "difference_pp", "beats"])
        diff = (wide[winner] - wide[loser]).rename("difference_pp").reset_index()
        diff["beats"] = diff["difference_pp"] > 0
        return diff

    def dot_data(self, runs: pd.DataFrame) -> tuple[list[str], dict, dict]:
        """For a dot plot per cell (as ``table1_dots``): the cell labels ("6 · 4% w/o LC"), in Table I's order, and
        per entry present in ``runs`` (display order) its runs' gains per cell (a list per cell, one value per
        seed) and its mean per cell (NaN where it has no run)."""
        keys = ["index", "av_every", "lane_changes"]
        cells = runs[keys].drop_duplicates()
        cells = cells.assign(_l=cells["lane_changes"].map(lambda s: _LANE_ORDER.get(s, 9))).sort_values(
            ["index", "av_every", "_l"])[keys]
        labels = [f"{i} · {100 / k:.0f}% {lane_change_label(None if lc == 'none' else lc)}"
                  for i, k, lc in cells.itertuples(index=False)]
        values: dict = {}
        means: dict = {}
        for name in [c for c in self.entries if c in set(runs[self.column])]:
            values[name], means[name] = [], []
            for i, k, lc in cells.itertuples(index=False):
                sel = runs[(runs[self.column] == name) & (runs["index"] == i) & (runs["av_every"] == k)
                           & (runs["lane_changes"] == lc)]["mpg_gain_pct"]
                values[name].append(sel.tolist())
                means[name].append(float(sel.mean()) if len(sel) else float("nan"))
        return labels, values, means

    def per_av_smoothing(self, specs: Sequence[tuple[str, ControllerSpec]], drive_index: int = 6,
                         av_every: int = 25, n_vehicles: int = 200, n_steps: int | None = None,
                         data_root: str | None = None, workers: int = 1, progress: bool = True) -> pd.DataFrame:
        """Fig. 2's smoothing per AV for each (entry name, spec) of ``specs`` on one cell without lane changes:
        every slot's speed std and acceleration RMS over one window common to all runs (from the latest time at
        which every AV is past the warm-up line), and each vehicle's metrics over its own window shifted by its lag
        behind the leader with the ratios to the vehicle ahead and to the AV ahead
        (:func:`trafficsmooth.studies.fidelity.slot_smoothing`). One row per (run, slot), with the entry's name in
        :attr:`column` and the run's ``model_seed`` (-1 for a fixed controller)."""
        jobs = [Job(eval_drive(drive_index), spec, av_every, n_vehicles, n_steps, data_root=data_root,
                    record_hook=keep_record) for _, spec in specs]
        recs = [r.extra for r in run_jobs(jobs, workers, progress, desc="per-AV smoothing")]
        window = common_window(recs, list(range(1, n_vehicles + 1, av_every)))
        frames = [slot_smoothing(rec, window).assign(**{self.column: name}, model_seed=spec.model_seed,
                                                     window_start_s=window[0], window_end_s=window[1])
                  for (name, spec), rec in zip(specs, recs, strict=True)]
        return pd.concat(frames, ignore_index=True)


def first_runs(specs: Sequence[tuple[str, ControllerSpec]]) -> list[tuple[str, ControllerSpec]]:
    """The first run of each entry of ``specs`` (seed order as given)."""
    seen: dict[str, ControllerSpec] = {}
    for name, spec in specs:
        seen.setdefault(name, spec)
    return list(seen.items())


def per_av_mean(smoothing: pd.DataFrame, column: str, metric: str) -> pd.DataFrame:
    """Per (entry in ``column``, AV number): ``metric``'s mean, std over the runs (NaN for one) and run count, from
    :meth:`Comparison.per_av_smoothing` rows of kind "av"."""
    avs = smoothing[smoothing["kind"] == "av"]
    out = avs.groupby([column, "av_number"], sort=False)[metric].agg(["mean", "std", "count"]).reset_index()
    return out.rename(columns={"count": "n_runs"})


def falls_every_step(values: Sequence[float] | np.ndarray, tolerance: Sequence[float] | np.ndarray | float = 0.0
                     ) -> tuple[int, int]:
    """(steps that do not rise, steps) of a per-AV sequence: step j passes when values[j + 1] <= values[j] +
    hypot(tolerance[j], tolerance[j + 1]), the two values' seed noise combined (a std per value, or one for all;
    0: strictly no rise; a NaN tolerance counts as 0, e.g. the std of one seed). A step with a NaN value is not
    counted."""
    v = np.asarray(values, dtype=float)
    tol = np.broadcast_to(np.asarray(tolerance, dtype=float), v.shape)
    if v.size < 2:
        return 0, 0
    known = np.isfinite(v[1:]) & np.isfinite(v[:-1])
    ok = v[1:] <= v[:-1] + np.nan_to_num(np.hypot(tol[1:], tol[:-1]))
    return int((ok & known).sum()), int(known.sum())
