"""Issue 22: the policies that drive through adaptive cruise control (ACC) beside the ACC as sold, the
FollowerStopper and the acceleration policy, in Table I's layout.

Controllers (:data:`CONTROLLERS`, the ``controller`` column), each on every cell of Table I (6 drives x {10 %, 4 %}
x {without, with the paper's lane changes}, 200 vehicles, whole drives, the paper's MPG definition, the start
state and lane-change seed of Table I):

* ``rl_set_speed`` - the set-speed policy (``--action acc_set_speed_planner``: the set speed around the speed
  planner's target, 1.1 s gap setting), one run per model seed;
* ``rl_set_speed_gap`` - its variant that chooses the gap setting too (``acc_set_speed_planner_gap``);
* ``rl_set_speed_own`` - the first set-speed policy, around the AV's own speed (``acc_set_speed``);
* ``acc_limit`` and ``acc_planner`` - the ACC alone at the 35 m/s set speed and at the planner's target (1.1 s);
* ``fs`` - the FollowerStopper (:mod:`trafficsmooth.controllers.classic`);
* ``rl_accel`` - the paper's acceleration policy.

:func:`acc_runs` runs them (:func:`trafficsmooth.studies.studies.study_runs`), :func:`acc_table1` gives the table
of the issue (one row per cell and controller), :func:`acc_shares` the wrappers' shares (how often the failsafe
and the gap closing act), :func:`per_av_smoothing` Fig. 2's measure per AV on one cell, and
:func:`set_speed_trace` what a set-speed policy commands against what its AV drives.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..controllers.acc import ACCController
from ..data.drives import eval_drive, load_drive
from ..evaluation.evaluate import simulate
from ..evaluation.jobs import ControllerSpec, Job, keep_record, run_jobs
from ..rl.policy import BasePolicyController, PolicyController
from ..sim.simulator import Platoon, Simulator
from .fidelity import common_window, slot_smoothing
from .studies import study_row
from .table1 import lane_change_label

CONTROLLERS = {
    "rl_set_speed": "set-speed policy (around the planner's target)",
    "rl_set_speed_gap": "set-speed + gap-setting policy",
    "rl_set_speed_own": "set-speed policy (around the AV's speed)",
    "acc_limit": "ACC alone, 35 m/s",
    "acc_planner": "ACC alone, planner's target",
    "fs": "FollowerStopper",
    "rl_accel": "acceleration policy (paper's)",
}
"""The controllers of the comparison, in display order, with their legend labels."""
RL_CONTROLLERS = ("rl_set_speed", "rl_set_speed_gap", "rl_set_speed_own", "rl_accel")
"""Those that are trained policies, one run per model seed."""
FIXED_SPECS = {
    "acc_limit": ControllerSpec("acc", options=(("set_speed", "limit"),)),
    "acc_planner": ControllerSpec("acc", options=(("set_speed", "planner"),)),
    "fs": ControllerSpec("fs"),
}
TABLE_COLUMNS = ("index", "penetration_pct", "lane_changes", "controller", "mean_pct", "std_pct", "n_seeds",
                 "throughput_change_pct")
"""The columns of :func:`acc_table1` (issue 22)."""


def controller_specs(models: Mapping[str, Mapping[int, str | os.PathLike]],
                     fixed: Sequence[str] = tuple(FIXED_SPECS)) -> list[tuple[str, ControllerSpec]]:
    """(controller name, spec) of every run's controller: one per model seed of each of ``models`` (name ->
    {seed: model.zip}, names from :data:`RL_CONTROLLERS`), then the ``fixed`` ones (:data:`FIXED_SPECS`), in the
    order of :data:`CONTROLLERS`."""
    for name in list(models) + list(fixed):
        if name not in CONTROLLERS or (name in models) != (name in RL_CONTROLLERS):
            raise ValueError(f"unknown controller {name!r} here; trained: {RL_CONTROLLERS}, "
                             f"fixed: {tuple(FIXED_SPECS)}")
    out = []
    for name in CONTROLLERS:
        if name in models:
            out += [(name, ControllerSpec("rl", str(p), int(s))) for s, p in models[name].items()]
        elif name in fixed:
            out.append((name, FIXED_SPECS[name]))
    return out


def acc_jobs(models: Mapping[str, Mapping[int, str | os.PathLike]], drives: Sequence[int] = (1, 2, 3, 4, 5, 6),
             av_every: Sequence[int] = (10, 25), lane_changes: Sequence[str | None] = (None, "paper"),
             n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
             fixed: Sequence[str] = tuple(FIXED_SPECS)) -> list[Job]:
    """One job per (controller run of :func:`controller_specs`, drive index, AV spacing, lane-change set), tagged
    with ``controller`` and ``index``; the lane-change seed is Table I's (0)."""
    return [Job(eval_drive(i), spec, k, n_vehicles, n_steps, data_root=data_root, lane_changes=lc,
                tags=(("controller_variant", name), ("index", i)))
            for name, spec in controller_specs(models, fixed) for i in drives for k in av_every for lc in lane_changes]


def acc_runs(models: Mapping[str, Mapping[int, str | os.PathLike]], drives: Sequence[int] = (1, 2, 3, 4, 5, 6),
             av_every: Sequence[int] = (10, 25), lane_changes: Sequence[str | None] = (None, "paper"),
             n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None, workers: int = 1,
             progress: bool = True, fixed: Sequence[str] = tuple(FIXED_SPECS)) -> pd.DataFrame:
    """Every run of :func:`acc_jobs`: :func:`~trafficsmooth.studies.studies.study_row` columns (``controller`` is
    the comparison's name, ``controller_kind`` the registered controller), ``lane_changes`` ("none" or the
    set), ``cut_ins``."""
    jobs = acc_jobs(models, drives, av_every, lane_changes, n_vehicles, n_steps, data_root, fixed)
    rows = []
    for result in run_jobs(jobs, workers, progress, desc="ACC comparison"):
        row = study_row(result)
        row["controller_kind"] = row["controller"]
        row["controller"] = row.pop("controller_variant")
        row["lane_changes"] = result.job.lane_changes or "none"
        row["cut_ins"] = result.metrics.get("cut_ins")
        rows.append(row)
    return pd.DataFrame(rows)


def _ordered(frame: pd.DataFrame) -> pd.DataFrame:
    order = {name: i for i, name in enumerate(CONTROLLERS)}
    lc = {"none": 0, "paper": 1}
    return (frame.assign(_c=frame["controller"].map(order), _l=frame["lane_changes"].map(lambda s: lc.get(s, 9)))
            .sort_values(["index", "av_every", "_l", "_c"]).drop(columns=["_c", "_l"]).reset_index(drop=True))


def acc_table1(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (drive index, penetration, lane changes, controller): the MPG gain over the all-IDM platoon
    (paper's definition) as mean and std over model seeds (std NaN for one run), the number of runs and the mean
    throughput change. Columns :data:`TABLE_COLUMNS`."""
    g = runs.groupby(["index", "av_every", "lane_changes", "controller"], sort=False)
    out = g.agg(penetration_pct=("penetration_pct", "first"), mean_pct=("mpg_gain_pct", "mean"),
                std_pct=("mpg_gain_pct", "std"), n_seeds=("mpg_gain_pct", "count"),
                throughput_change_pct=("throughput_change_pct", "mean")).reset_index()
    return _ordered(out)[list(TABLE_COLUMNS)]


def acc_shares(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (controller, penetration, lane changes): the mean share of controlled-AV samples at the TTC failsafe
    and at the gap closing (%), collisions (sum), runs, over drives and seeds; and the same over everything per
    controller (``penetration_pct`` and ``lane_changes`` "all")."""
    def agg(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
        return frame.groupby(keys, sort=False).agg(
            failsafe_share_pct=("av_failsafe_share", lambda s: 100 * s.mean()),
            gap_closing_share_pct=("av_gap_closing_share", lambda s: 100 * s.mean()),
            collisions=("collisions", "sum"), n_runs=("mpg_gain_pct", "count")).reset_index()

    cells = agg(runs, ["controller", "penetration_pct", "lane_changes"])
    total = agg(runs, ["controller"]).assign(penetration_pct="all", lane_changes="all")
    out = pd.concat([cells.astype({"penetration_pct": object}), total], ignore_index=True)
    order = {name: i for i, name in enumerate(CONTROLLERS)}
    return out.sort_values("controller", key=lambda c: c.map(order), kind="stable").reset_index(drop=True)


def beats(table: pd.DataFrame, winner: str, loser: str, drives: Sequence[int] = (2, 3, 4, 5, 6),
          lane_changes: str = "none") -> pd.DataFrame:
    """Per (drive, penetration) of ``drives``: ``winner``'s mean gain minus ``loser``'s (pp) in :func:`acc_table1`
    rows with ``lane_changes``, and whether it is positive."""
    sub = table[(table["lane_changes"] == lane_changes) & table["index"].isin(drives)]
    wide = sub.pivot_table(index=["index", "penetration_pct"], columns="controller", values="mean_pct")
    if winner not in wide or loser not in wide:
        return pd.DataFrame(columns=["index", "penetration_pct", "difference_pp", "beats"])
    diff = (wide[winner] - wide[loser]).rename("difference_pp").reset_index()
    diff["beats"] = diff["difference_pp"] > 0
    return diff


def dot_data(runs: pd.DataFrame) -> tuple[list[str], dict, dict]:
    """For a dot plot per cell (as ``table1_dots``): the cell labels ("6 · 4% w/o LC"), in Table I's order, and per
    controller of :data:`CONTROLLERS` present in ``runs`` its runs' gains per cell (a list per cell, one value per
    seed) and its mean per cell (NaN where it has no run)."""
    keys = ["index", "av_every", "lane_changes"]
    cells = runs[keys].drop_duplicates()
    cells = cells.assign(_l=cells["lane_changes"].map(lambda s: {"none": 0, "paper": 1}.get(s, 9))).sort_values(
        ["index", "av_every", "_l"])[keys]
    labels = [f"{i} · {100 / k:.0f}% {lane_change_label(None if lc == 'none' else lc)}"
              for i, k, lc in cells.itertuples(index=False)]
    values: dict = {}
    means: dict = {}
    for name in [c for c in CONTROLLERS if c in set(runs["controller"])]:
        values[name], means[name] = [], []
        for i, k, lc in cells.itertuples(index=False):
            sel = runs[(runs["controller"] == name) & (runs["index"] == i) & (runs["av_every"] == k)
                       & (runs["lane_changes"] == lc)]["mpg_gain_pct"]
            values[name].append(sel.tolist())
            means[name].append(float(sel.mean()) if len(sel) else float("nan"))
    return labels, values, means


def per_av_smoothing(specs: Mapping[str, ControllerSpec], drive_index: int = 6, av_every: int = 25,
                     n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None,
                     workers: int = 1, progress: bool = True) -> pd.DataFrame:
    """Fig. 2's smoothing per AV for each controller of ``specs`` (name -> spec) on one cell without lane changes:
    every slot's speed std and acceleration RMS over one window common to all runs (from the latest time at which
    every AV is past the warm-up line), and each vehicle's metrics over its own window shifted by its lag behind
    the leader with the ratios to the vehicle ahead and to the AV ahead
    (:func:`trafficsmooth.studies.fidelity.slot_smoothing`). One row per (controller, slot)."""
    jobs = [Job(eval_drive(drive_index), spec, av_every, n_vehicles, n_steps, data_root=data_root,
                tags=(("controller_variant", name),), record_hook=keep_record) for name, spec in specs.items()]
    results = run_jobs(jobs, workers, progress, desc="per-AV smoothing")
    recs = [r.extra for r in results]
    av_slots = list(range(1, n_vehicles + 1, av_every))
    window = common_window(recs, av_slots)
    frames = []
    for name, rec in zip(specs, recs, strict=True):
        frames.append(slot_smoothing(rec, window).assign(controller=name, window_start_s=window[0],
                                                         window_end_s=window[1]))
    return pd.concat(frames, ignore_index=True)


def set_speed_trace(model: str | os.PathLike, drive_index: int = 6, av_every: int = 25, av_number: int = 1,
                    n_vehicles: int = 200, n_steps: int | None = None, data_root: str | None = None) -> pd.DataFrame:
    """What a set-speed policy (``model``, an ACC action type) commands against what its AV drives, on one cell
    without lane changes: per step (``t_s``), AV ``av_number``'s (1 = the first) set speed, its speed, the
    speed of the vehicle ahead, its gap setting (s), and the same for the ACC alone at the planner's target
    (``acc_*`` columns, same AV)."""
    drive = load_drive(eval_drive(drive_index), data_root)
    policy = PolicyController.load(Path(model), data_root=data_root)
    if policy.action_type == "accel":
        raise ValueError(f"{model}: set_speed_trace needs a set-speed policy; this one's action is 'accel'")
    columns: dict[str, list] = {}
    n_avs = len(range(0, n_vehicles, av_every))
    if not 1 <= av_number <= n_avs:
        raise ValueError(f"av_number must be in 1..{n_avs}, got {av_number}")
    j = av_number - 1

    def record(prefix: str):
        def hook(sim: Simulator, controller) -> None:
            v, v_lead, _, x = sim.av_view()
            if isinstance(controller, BasePolicyController):
                assert controller.acc is not None
                set_speed, time_gap = controller.acc.set_speed, controller.acc.time_gap
            else:  # the ACC alone: its set speed at the new time (the planner's target moves slowly)
                set_speed, time_gap = controller.set_speeds(sim, x), controller.time_gap
            if prefix == "":
                columns.setdefault("t_s", []).append(sim.k * sim.dt)
            for key, value in (("set_speed_m_s", set_speed), ("speed_m_s", v), ("leader_speed_m_s", v_lead),
                               ("time_gap_s", time_gap)):
                columns.setdefault(prefix + key, []).append(float(np.broadcast_to(value, v.shape)[j]))
        return hook

    platoon = Platoon.build(n_vehicles, av_every=av_every)
    simulate(drive, platoon, policy, n_steps=n_steps, on_step=record(""))
    simulate(drive, platoon, ACCController(set_speed="planner", data_root=data_root), n_steps=n_steps,
             on_step=record("acc_"))
    return pd.DataFrame(columns)
