"""LC2013 parameters of the SUMO humans, fitted so that the multi-lane highway's lane changes match the project's
calibrated lane-change model (``data/lane_change_calibrated.json``, fitted on the I-24 radar data).

Targets (:func:`targets`), on the **training drives only** (never the evaluation drives): the cut-ins in front of
a follower and the cut-outs per vehicle-hour of the project's all-IDM platoon under the calibrated model
(:func:`trafficsmooth.evaluation.evaluate.simulate`, ``lane_changes="calibrated"``), and the mean cut-in gap ratio
of that model (the radar data's, ``inserted_vehicle.gap_ratio.mean``).

Fit (:func:`calibrate`): a grid (:data:`GRID`) over ``lcSpeedGain`` (how eagerly a human changes lanes to drive
faster) and ``lcAssertive`` (how small a gap it accepts: the gap ratio), the other LC2013 parameters at SUMO's
defaults; each point runs the all-human highway over every
whole training drive; the loss is
(log r_in/r_in*)^2 + (log r_out/r_out*)^2 + ((q - q*)/0.1)^2 with r the rates and q the mean gap ratio. The best
point and every point's residuals are written to ``data/sumo_lc2013_calibrated.json``.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..common.outputs import provenance, write_json
from ..common.paths import DATA_DIR
from ..controllers.base import IDMController
from ..data.drives import load_drive, load_splits
from ..evaluation.evaluate import simulate
from ..sim.fuel import SECONDS_PER_HOUR
from ..sim.lanes import load_lane_change_params
from ..sim.simulator import EMPTY, LEADER, Platoon
from .highway import DEFAULT_LC2013, HighwayJob, run_highway
from .highway_metrics import score_highway, vehicle_hours
from .runner import in_processes

CALIBRATED_FILE = DATA_DIR / "sumo_lc2013_calibrated.json"
GRID: dict[str, tuple[float, ...]] = {"lcSpeedGain": (2.0, 4.0, 7.0), "lcAssertive": (1.5, 3.0)}
"""The fit's grid, over whole training drives. SUMO's defaults (all 1) give about 1 cut-in per vehicle-hour in the
first 150 s against the target's 10.7. Earlier fits on those first 150 s (1,500 steps) of the same drives:
lcSpeedGain 1-4 x lcAssertive 0.75-1.5 stayed below 4.5 per vehicle-hour; lcSpeedGain (10, 30, 60) x lcKeepRight
(1, 30) x lcAssertive (1.5, 3) gave 2.7-27, the same for both lcKeepRight (left at 1); lcSpeedGain 10-30 x
lcAssertive 2-3 fitted (15, 3) at 10.3 cut-ins per vehicle-hour (target 10.7), but on whole evaluation drives
those humans changed lanes 25-52 times per vehicle-hour against the project's 11.7: the rate grows once the waves
come, so the fit now runs over whole drives."""
GAP_RATIO_SCALE = 0.1
"""Gap-ratio difference that weighs as much as a factor e in a rate."""


def targets(n_vehicles: int = 200, n_steps: int | None = None, seed: int = 0,
            data_root: str | None = None) -> dict[str, float]:
    """The project's calibrated model on the training drives: cut-ins and cut-outs per vehicle-hour of
    followers, and the model's mean gap ratio."""
    cut_ins = cut_outs = 0
    hours = 0.0
    for name in load_splits()["train"]:
        run = simulate(load_drive(name, data_root), Platoon.build(n_vehicles), IDMController(),
                       lane_changes="calibrated", seed=seed, n_steps=n_steps)
        rec = run.recorder
        assert rec is not None
        kind = rec.kind[1: rec.n]
        hours += float(((kind != LEADER) & (kind != EMPTY)).sum() * rec.dt / SECONDS_PER_HOUR)
        cut_ins += run.metrics["cut_ins"]
        cut_outs += run.metrics["cut_outs"]
    ratio = load_lane_change_params("calibrated").ratio_mean
    return {"cut_ins_per_veh_h": cut_ins / hours, "cut_outs_per_veh_h": cut_outs / hours, "gap_ratio_mean": ratio,
            "vehicle_hours": hours}


def _run(job: HighwayJob) -> dict[str, Any]:
    rec = run_highway(job, IDMController())
    m = score_highway(rec)
    return {k: m[k] for k in ("cut_ins", "cut_outs", "escaped", "collisions")} | {
        "hours": vehicle_hours(rec), "gap_ratio_sum": m["gap_ratio_mean"] * m["cut_ins"] if m["cut_ins"] else 0.0}


def loss(measured: dict[str, float], target: dict[str, float]) -> float:
    """The fit's loss (module docstring); inf when a rate is 0."""
    terms = []
    for key in ("cut_ins_per_veh_h", "cut_outs_per_veh_h"):
        if not measured[key] > 0:
            return math.inf
        terms.append(math.log(measured[key] / target[key]) ** 2)
    q = measured["gap_ratio_mean"]
    terms.append(((q - target["gap_ratio_mean"]) / GAP_RATIO_SCALE) ** 2 if math.isfinite(q) else math.inf)
    return float(sum(terms))


def calibrate(n_per_lane: int = 70, n_steps: int | None = None, workers: int = 1, data_root: str | None = None,
              grid: Mapping[str, Sequence[float]] = GRID, out: str | Path | None = CALIBRATED_FILE) -> dict[str, Any]:
    """Fit (module docstring) over the product of ``grid`` (LC2013 parameter -> values); the record (targets, every
    grid point, the best) written to ``out``."""
    target = targets(n_steps=n_steps, data_root=data_root)
    drives = [load_drive(n, data_root) for n in load_splits()["train"]]
    names = list(grid)
    points = [dict(zip(names, values, strict=True)) for values in itertools.product(*grid.values())]
    base = HighwayJob(drives[0], n_per_lane=n_per_lane, n_steps=n_steps, data_root=data_root)
    jobs = [replace(base, drive=d, lane_change=tuple({**DEFAULT_LC2013, **p}.items())) for p in points for d in drives]
    results = list(in_processes(_run, jobs, workers))
    rows = []
    for n, point in enumerate(points):
        rs = results[n * len(drives): (n + 1) * len(drives)]
        hours = sum(r["hours"] for r in rs)
        ins, outs = sum(r["cut_ins"] for r in rs), sum(r["cut_outs"] for r in rs)
        measured = {"cut_ins_per_veh_h": ins / hours, "cut_outs_per_veh_h": outs / hours,
                    "gap_ratio_mean": sum(r["gap_ratio_sum"] for r in rs) / ins if ins else float("nan")}
        rows.append({**point, **measured, "cut_ins": ins, "cut_outs": outs,
                     "escaped": sum(r["escaped"] for r in rs), "collisions": sum(r["collisions"] for r in rs),
                     "loss": loss(measured, target)})
    best = min(rows, key=lambda p: p["loss"])
    record = {"targets": target, "grid": rows, "best": best,
              "lane_change": {**DEFAULT_LC2013, **{k: best[k] for k in names}},
              "residual": {k: best[k] - target[k] for k in ("cut_ins_per_veh_h", "cut_outs_per_veh_h",
                                                             "gap_ratio_mean")},
              "provenance": provenance({"n_per_lane": n_per_lane, "n_steps": n_steps, "drives": "train",
                                        "grid": {k: list(v) for k, v in grid.items()}}, data_root=data_root)}
    if out is not None:
        write_json(out, record)
    return record


def calibrated_lane_change(path: str | Path = CALIBRATED_FILE) -> tuple[tuple[str, float], ...]:
    """The fitted LC2013 parameters; SUMO's defaults (:data:`DEFAULT_LC2013`) when the fit has not been run."""
    p = Path(path)
    if not p.is_file():
        return tuple(DEFAULT_LC2013.items())
    return tuple((k, float(v)) for k, v in json.loads(p.read_text())["lane_change"].items())

