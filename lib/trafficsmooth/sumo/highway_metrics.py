"""Scoring a multi-lane run (:class:`~trafficsmooth.sumo.highway.HighwayRecord`): lane-change events, MPG,
throughput, collisions.

* **Cut-in in front of a follower** at step k -> k+1: the follower keeps its lane and its new leader is a
  vehicle that changed lanes in that step. Its **gap ratio** is the follower's space gap after / before.
  **Cut-out**: the follower keeps its lane and its leader of step k changed lanes. Rates are per vehicle-hour of
  followers present (leaders excluded), as the project's lane-change model counts them per ego vehicle.
* **MPG** by the paper's definition: every vehicle present (leaders included) over every step after the first,
  as :func:`trafficsmooth.evaluation.metrics.score`; the ``x_ge_0`` variant counts followers at positions >= the
  warm-up end only.
* **Collisions**: SUMO's reports, attributed to the follower's kind (``av_follower``, ``human_follower``) and to
  ``at_lane_change`` when the collider or the victim changed lanes in the last second; plus the samples with a
  space gap <= 0 (``gap_le_0``), which SUMO's report would miss if it teleported (it never does here).
"""

from __future__ import annotations

import numpy as np

from ..evaluation.metrics import VehicleSeries, default_throughput_positions, throughput
from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, FuelModel, load_fuel_model
from ..sim.simulator import AV, HUMAN, LEADER
from .highway import HighwayRecord

LANE_CHANGE_MEMORY_S = 1.0
"""A collision within this time (s) after the collider or the victim changed lanes counts as at a lane change."""


def lane_changed(rec: HighwayRecord) -> np.ndarray:
    """(n_steps, n_ids) bool: the vehicle is in another lane at step k+1 than at step k."""
    a, b = rec.lane[:-1], rec.lane[1:]
    return (a >= 0) & (b >= 0) & (a != b)


def lane_events(rec: HighwayRecord) -> dict[str, np.ndarray]:
    """Cut-ins and cut-outs (module docstring): ``cut_in`` and ``cut_out`` (n_steps, n_ids) bool over followers
    (the ego), ``gap_ratio`` of every cut-in (1-D)."""
    changed = lane_changed(rec)
    ego_kept = (rec.lane[:-1] >= 0) & (rec.lane[1:] == rec.lane[:-1]) & (rec.kind != LEADER)[None, :]
    old, new = rec.leader[:-1], rec.leader[1:]
    steps = np.arange(changed.shape[0])[:, None]
    new_changed = np.where(new >= 0, changed[steps, np.maximum(new, 0)], False)
    old_changed = np.where(old >= 0, changed[steps, np.maximum(old, 0)], False)
    cut_in = ego_kept & (new != old) & (new >= 0) & new_changed
    cut_out = ego_kept & (old >= 0) & old_changed
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = rec.gap[1:][cut_in] / rec.gap[:-1][cut_in]
    return {"cut_in": cut_in, "cut_out": cut_out, "gap_ratio": ratio[np.isfinite(ratio)]}


def vehicle_hours(rec: HighwayRecord, kinds: tuple[int, ...] = (HUMAN, AV)) -> float:
    """Hours the vehicles of ``kinds`` were present (h)."""
    mask = np.isin(rec.kind, kinds)
    return float(rec.present[1:, mask].sum() * rec.dt / SECONDS_PER_HOUR)


def _mpg(rec: HighwayRecord, counted: np.ndarray, fuel: FuelModel) -> float:
    v = np.where(counted, rec.v[1:], 0.0)
    a = np.where(counted, rec.a[1:], 0.0)
    miles = v.sum() * rec.dt / METERS_PER_MILE
    gallons = np.where(counted, fuel.gallons_per_hour(v, a), 0.0).sum() * rec.dt / SECONDS_PER_HOUR
    return float(miles / gallons) if gallons > 0 else float("nan")


def series(rec: HighwayRecord) -> VehicleSeries:
    """The record as the project's by-vehicle series (for :func:`~trafficsmooth.evaluation.metrics.throughput`)."""
    n = rec.x.shape[0]
    return VehicleSeries(t=np.arange(n) * rec.dt, x=rec.x, v=rec.v, a=rec.a, gap=rec.gap, kind=rec.kind,
                         present=rec.present)


def collisions(rec: HighwayRecord) -> dict[str, int]:
    """SUMO's collisions by who was the follower and whether a lane change was involved, and gap <= 0 samples."""
    changed = lane_changed(rec)
    memory = max(1, round(LANE_CHANGE_MEMORY_S / rec.dt))
    out = {"collisions": len(rec.collisions), "av_follower": 0, "human_follower": 0, "at_lane_change": 0}
    for t, collider, victim, _ in rec.collisions:
        k = round(t / rec.dt)
        if collider >= 0:
            out["av_follower" if rec.kind[collider] == AV else "human_follower"] += 1
        recent = slice(max(0, k - memory), k)
        if any(i >= 0 and changed[recent, i].any() for i in (collider, victim)):
            out["at_lane_change"] += 1
    followers = rec.kind != LEADER
    out["gap_le_0"] = int(np.sum(rec.gap[:, followers] <= 0.0))
    return out


def score_highway(rec: HighwayRecord, warmup_end: float = 0.0, fuel: FuelModel | None = None) -> dict:
    """Metrics of one multi-lane run (module docstring): system MPG (paper, x >= 0), throughput (veh/h over the
    lanes), lane-change rates per vehicle-hour (all followers; in front of AVs), mean gap ratio, collisions,
    escapes, the minimum gap and the number of vehicles."""
    fuel = fuel or load_fuel_model()
    present = rec.present[1:]
    followers = rec.kind != LEADER
    x_ge = present & followers[None, :] & (np.nan_to_num(rec.x[1:], nan=-np.inf) >= warmup_end)
    ev = lane_events(rec)
    hours, av_hours = vehicle_hours(rec), vehicle_hours(rec, (AV,))
    avs = rec.kind == AV
    s = series(rec)
    tp = throughput(s, default_throughput_positions(s))
    out = dict(system_mpg=_mpg(rec, present, fuel), system_mpg_x_ge_0=_mpg(rec, x_ge, fuel),
               throughput_veh_per_h=float(np.nanmean(tp)) if np.isfinite(tp).any() else float("nan"),
               cut_ins=int(ev["cut_in"].sum()), cut_outs=int(ev["cut_out"].sum()),
               cut_ins_per_veh_h=float(ev["cut_in"].sum() / hours) if hours else float("nan"),
               cut_outs_per_veh_h=float(ev["cut_out"].sum() / hours) if hours else float("nan"),
               cut_ins_av=int(ev["cut_in"][:, avs].sum()),
               cut_ins_per_av_h=float(ev["cut_in"][:, avs].sum() / av_hours) if av_hours else float("nan"),
               gap_ratio_mean=float(ev["gap_ratio"].mean()) if ev["gap_ratio"].size else float("nan"),
               lane_changes=int(lane_changed(rec).sum()), escaped=len(rec.escaped),
               min_gap_m=float(np.nanmin(rec.gap[:, followers])), vehicles=int(followers.sum()))
    out.update(collisions(rec))
    return out
