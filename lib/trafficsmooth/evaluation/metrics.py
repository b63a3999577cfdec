"""Recording a run and scoring it: system MPG, per-vehicle MPG, throughput, collisions, emissions table.

A :class:`Recorder` keeps preallocated arrays ``(n_steps + 1, capacity)`` of one environment's x, v, a,
kind and vehicle id after every step. :func:`by_vehicle` scatters them into arrays indexed by vehicle id,
so that vehicles entering and leaving (lane changes) are scored only while they are in the platoon.

System MPG = Σ distance / Σ fuel, in two named definitions (:data:`MPG_DEFINITIONS`):

- ``paper`` (the default, paper §IV: "the sum of the distances traveled by all the vehicles in the
  simulation, divided by the sum of their energy consumptions"): every vehicle, the trajectory leader
  included, every sample from the first step, as the authors' code counts it.
- ``x_ge_0``: the followers only, and only their samples at a position >= 0, i.e. after the warm-up
  during which AVs drive as humans (the controlled part of the run only; reported beside the paper's).

Each sample k >= 1 contributes distance ``v_k dt`` and fuel ``f(v_k, a_k) dt`` with ``a_k`` the
acceleration applied to reach ``v_k``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..sim.fuel import METERS_PER_MILE, SECONDS_PER_HOUR, FuelModel, load_fuel_model
from ..sim.safety import PAPER_GAP_CLOSING, GapClosing, failsafe_threshold, gap_closing_threshold
from ..sim.simulator import AV, EMPTY, LEADER, VEHICLE_LENGTH, Simulator

WARMUP_END = 0.0
"""Position (m) behind which AVs drive as humans (and the ``x_ge_0`` definition scores nothing)."""
MPG_DEFINITIONS = ("paper", "x_ge_0")
"""Named definitions of system MPG (module docstring); the first is the default."""
DEFAULT_MPG_DEFINITION = MPG_DEFINITIONS[0]


class Recorder:
    """Preallocated record of environment ``env`` of a simulator, one row per step (row 0 = initial)."""

    def __init__(self, sim: Simulator, n_steps: int, env: int = 0):
        cap = sim.state.capacity
        self.env = env
        self.dt = sim.dt
        self.x = np.empty((n_steps + 1, cap))
        self.v = np.empty((n_steps + 1, cap))
        self.a = np.empty((n_steps + 1, cap))
        self.kind = np.empty((n_steps + 1, cap), dtype=np.int8)
        self.vid = np.empty((n_steps + 1, cap), dtype=np.int32)
        self.n = 0
        self.record(sim)

    def record(self, sim: Simulator) -> None:
        s, e, k = sim.state, self.env, self.n
        self.x[k], self.v[k], self.a[k] = s.x[e], s.v[e], s.a[e]
        self.kind[k], self.vid[k] = s.kind[e], s.vid[e]
        self.n += 1

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n) * self.dt

    def gaps(self) -> np.ndarray:
        """Space gap of each slot to the one ahead (m), (n, capacity); NaN for the leader and empty slots."""
        g = np.full((self.n, self.x.shape[1]), np.nan)
        g[:, 1:] = self.x[: self.n, :-1] - self.x[: self.n, 1:] - VEHICLE_LENGTH
        g[self.kind[: self.n] == EMPTY] = np.nan
        return g


@dataclass
class VehicleSeries:
    """Time series by vehicle id: x, v, a, gap each (n_steps + 1, n_ids), NaN while a vehicle is absent."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    gap: np.ndarray
    kind: np.ndarray  # (n_ids,) kind of each vehicle id
    present: np.ndarray  # (n_steps + 1, n_ids) bool


def by_vehicle(rec: Recorder) -> VehicleSeries:
    """Scatter a record from slots to vehicle ids."""
    n = rec.n
    vid = rec.vid[:n]
    alive = vid >= 0
    n_ids = int(vid.max()) + 1
    rows = np.broadcast_to(np.arange(n)[:, None], vid.shape)[alive]
    cols = vid[alive]
    gaps = rec.gaps()
    out = {}
    for name, src in (("x", rec.x[:n]), ("v", rec.v[:n]), ("a", rec.a[:n]), ("gap", gaps)):
        arr = np.full((n, n_ids), np.nan)
        arr[rows, cols] = src[alive]
        out[name] = arr
    kind = np.full(n_ids, EMPTY, dtype=np.int8)
    kind[cols] = rec.kind[:n][alive]
    present = np.zeros((n, n_ids), dtype=bool)
    present[rows, cols] = True
    return VehicleSeries(t=rec.t, kind=kind, present=present, **out)


def throughput(series: VehicleSeries, positions) -> np.ndarray:
    """Vehicles per hour past each position (m): (n_crossing - 1) / (last - first crossing time).

    Only followers count, and only real crossings: a vehicle must be seen upstream of the position, in the
    platoon, the step before it is first seen at or past it (so a vehicle that cuts in downstream of the
    position is not counted). A position that some follower present at the end never reached gives NaN.
    """
    followers = series.kind != LEADER
    present = series.present[:, followers]
    x = np.where(present, series.x[:, followers], -np.inf)
    out = np.full(len(positions), np.nan)
    for i, p in enumerate(positions):
        reached = x >= p
        ever = reached.any(axis=0)
        if (present[-1] & ~ever).any():
            continue
        first = np.argmax(reached, axis=0)
        crossing = ever & (first > 0) & present[np.maximum(first - 1, 0), np.arange(len(first))]
        if crossing.sum() < 2:
            continue
        times = series.t[first[crossing]]
        span = times.max() - times.min()
        if span > 0:
            out[i] = (crossing.sum() - 1) / span * SECONDS_PER_HOUR
    return out


def default_throughput_positions(series: VehicleSeries, n: int = 4) -> np.ndarray:
    """``n`` positions evenly spread over [0, final position of the last follower] (m)."""
    followers = series.kind != LEADER
    last = np.nanmin(np.where(series.present[-1, followers], series.x[-1, followers], np.nan))
    return np.linspace(0.0, max(last, 0.0), n + 1)[:-1] if last > 0 else np.array([0.0])


def _miles_and_gallons(v: np.ndarray, a: np.ndarray, counted: np.ndarray, dt: float,
                       fuel: FuelModel) -> tuple[np.ndarray, np.ndarray]:
    """Miles and gallons per vehicle (n_ids,) over the ``counted`` samples of v (m/s), a (m/s^2), (n, n_ids)."""
    vc = np.where(counted, v, 0.0)
    miles = vc.sum(axis=0) * dt / METERS_PER_MILE
    rate = fuel.gallons_per_hour(vc, np.where(counted, a, 0.0))
    gallons = np.where(counted, rate, 0.0).sum(axis=0) * dt / SECONDS_PER_HOUR
    return miles, gallons


def _controlled_av_samples(rec: Recorder, warmup_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Space gap (m), speed and leader speed (m/s) of every sample of a controlled AV (an AV at position >=
    ``warmup_end``) after the first row, each (n_samples,)."""
    n = rec.n
    kind, x, v = rec.kind[1:n], rec.x[1:n], rec.v[1:n]
    gaps = rec.gaps()[1:n]
    v_lead = np.full_like(v, np.nan)
    v_lead[:, 1:] = v[:, :-1]
    controlled = (kind == AV) & (x >= warmup_end)
    return gaps[controlled], v[controlled], v_lead[controlled]


def av_failsafe_share(rec: Recorder, warmup_end: float = WARMUP_END, av_controlled: bool = True) -> float:
    """Share of the samples of controlled AVs (AVs at position >= ``warmup_end``) whose space gap is at or below
    the failsafe threshold h_min = 6 v_diff (the TTC failsafe brakes there); NaN without such samples: no AV,
    no AV past ``warmup_end``, or ``av_controlled=False`` (no AV was ever commanded, as with the all-IDM
    controller: its AVs drive as humans and have no failsafe, so the share would describe humans)."""
    if not av_controlled:
        return float("nan")
    gaps, v, v_lead = _controlled_av_samples(rec, warmup_end)
    return float(np.mean(gaps <= failsafe_threshold(v, v_lead))) if gaps.size else float("nan")


def av_gap_closing_share(rec: Recorder, gap_closing: GapClosing = PAPER_GAP_CLOSING, warmup_end: float = WARMUP_END,
                         av_controlled: bool = True) -> float:
    """Share of the samples of controlled AVs whose space gap is at or beyond the gap-closing threshold h_max =
    max(g, τ v) of ``gap_closing`` (the wrapper forces its acceleration there) and above the failsafe's h_min
    (which wins where both hold); NaN where :func:`av_failsafe_share` is."""
    if not av_controlled:
        return float("nan")
    gaps, v, v_lead = _controlled_av_samples(rec, warmup_end)
    if not gaps.size:
        return float("nan")
    return float(np.mean((gaps >= gap_closing_threshold(v, gap_closing)) & (gaps > failsafe_threshold(v, v_lead))))


def score(rec: Recorder, fuel: FuelModel | None = None, throughput_positions=None,
          warmup_end: float = WARMUP_END, mpg_definition: str = DEFAULT_MPG_DEFINITION,
          av_controlled: bool = True, gap_closing: GapClosing = PAPER_GAP_CLOSING) -> dict:
    """Metrics of one recorded run. Keys:

    ``system_mpg`` (mi/gal, by ``mpg_definition``), ``system_mpg_<definition>`` for every definition of
    :data:`MPG_DEFINITIONS`, ``mpg_definition``, ``total_miles``, ``total_gallons`` and ``mean_vehicle_mpg``
    and ``vehicle_mpg`` (array over vehicle ids, NaN where nothing counted) by ``mpg_definition``,
    ``throughput_veh_per_h`` (mean over positions), ``throughput_by_position`` (dict m -> veh/h),
    ``collisions`` (follower samples with a space gap <= 0), ``min_gap_m``, ``n_vehicles`` (distinct followers),
    ``av_failsafe_share`` (:func:`av_failsafe_share`; ``av_controlled=False`` when the AVs were never
    commanded) and ``av_gap_closing_share`` (:func:`av_gap_closing_share` under ``gap_closing``, the run's).
    """
    if mpg_definition not in MPG_DEFINITIONS:
        raise ValueError(f"mpg_definition must be one of {MPG_DEFINITIONS}, got {mpg_definition!r}")
    fuel = fuel or load_fuel_model()
    s = by_vehicle(rec)
    followers = s.kind != LEADER
    x, v, a, present = s.x[1:], s.v[1:], s.a[1:], s.present[1:]
    masks = {"paper": present, "x_ge_0": present & followers[None, :] & (np.nan_to_num(x, nan=-np.inf) >= warmup_end)}
    out: dict = {"mpg_definition": mpg_definition}
    for name, counted in masks.items():
        miles, gallons = _miles_and_gallons(v, a, counted, rec.dt, fuel)
        total = gallons.sum()
        out[f"system_mpg_{name}"] = float(miles.sum() / total) if total > 0 else float("nan")
        if name == mpg_definition:
            with np.errstate(divide="ignore", invalid="ignore"):
                vehicle_mpg = np.where(gallons > 0, miles / gallons, np.nan)
            out.update(total_miles=float(miles.sum()), total_gallons=float(total), vehicle_mpg=vehicle_mpg,
                       mean_vehicle_mpg=float(np.nanmean(vehicle_mpg)) if np.isfinite(vehicle_mpg).any()
                       else float("nan"))
    out["system_mpg"] = out[f"system_mpg_{mpg_definition}"]
    gaps = s.gap[:, followers]
    positions = default_throughput_positions(s) if throughput_positions is None else np.asarray(throughput_positions)
    tp = throughput(s, positions)
    out.update(
        throughput_veh_per_h=float(np.nanmean(tp)) if np.isfinite(tp).any() else float("nan"),
        throughput_by_position={float(p): float(q) for p, q in zip(positions, tp, strict=True)},
        collisions=int(np.sum(gaps <= 0.0)),
        min_gap_m=float(np.nanmin(gaps)),
        n_vehicles=int(followers.sum()),
        av_failsafe_share=av_failsafe_share(rec, warmup_end, av_controlled),
        av_gap_closing_share=av_gap_closing_share(rec, gap_closing, warmup_end, av_controlled),
    )
    return out


def emissions_table(rec: Recorder, fuel: FuelModel | None = None) -> pd.DataFrame:
    """One row per (step, vehicle present): time (s), vehicle id, kind, position (m), speed (m/s),
    acceleration (m/s^2), space gap (m, NaN for the leader), fuel rate (gal/h)."""
    fuel = fuel or load_fuel_model()
    n = rec.n
    alive = rec.vid[:n] >= 0
    k, _ = np.nonzero(alive)
    v, a = rec.v[:n][alive], rec.a[:n][alive]
    return pd.DataFrame({
        "time_s": k * rec.dt,
        "vehicle_id": rec.vid[:n][alive],
        "kind": np.array(["leader", "human", "av"])[rec.kind[:n][alive]],
        "position_m": rec.x[:n][alive],
        "speed_m_s": v,
        "accel_m_s2": a,
        "gap_m": rec.gaps()[alive],
        "fuel_gal_per_h": fuel.gallons_per_hour(v, a),
    })
