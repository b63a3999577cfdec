"""Single scenarios of Figs. 2, 4 and 5: one platoon on one evaluation drive (:func:`run_scenario`), and the
time series and smoothness of one vehicle in it."""

from __future__ import annotations

import os

import numpy as np

from ..controllers.base import Controller, IDMController
from ..data.drives import eval_drive, load_drive
from ..sim.simulator import AV, VEHICLE_LENGTH, Platoon
from .evaluate import make_controller, simulate
from .metrics import by_vehicle, score


def run_scenario(drive_index: int, controller: str = "rl", model_path: str | os.PathLike | None = None,
                 n_vehicles: int = 200, av_every: int | None = 25, lane_changes: str | None = None,
                 n_steps: int | None = None, seed: int = 0, data_root: str | None = None,
                 throughput_positions=None):
    """Simulate one platoon on evaluation drive ``drive_index`` and return (RunResult, VehicleSeries).

    ``controller`` "idm" makes every vehicle a human (``av_every`` is then ignored). The run's metrics are
    rescored at ``throughput_positions`` (m) when given, so that panels share throughput lines.
    """
    drive = load_drive(eval_drive(drive_index), data_root)
    ctrl: Controller
    if controller == "idm":
        platoon, ctrl = Platoon.build(n_vehicles), IDMController()
    else:
        platoon = Platoon.build(n_vehicles, av_every=av_every)
        ctrl = make_controller("rl", str(model_path), data_root=data_root)
    run = simulate(drive, platoon, ctrl, lane_changes=lane_changes, seed=seed, n_steps=n_steps)
    assert run.recorder is not None  # simulate always records
    if throughput_positions is not None:
        extra = score(run.recorder, throughput_positions=throughput_positions)
        run.metrics["throughput_by_position"] = extra["throughput_by_position"]
        run.metrics["throughput_veh_per_h"] = extra["throughput_veh_per_h"]
    return run, by_vehicle(run.recorder)


def av_ids(series) -> np.ndarray:
    """Vehicle ids of the AVs of a :class:`~trafficsmooth.evaluation.metrics.VehicleSeries`, in platoon order."""
    return np.flatnonzero(series.kind == AV)


def vehicle_and_leader(rec, vid: int) -> dict[str, np.ndarray]:
    """Time series of vehicle ``vid`` and of whoever is directly ahead of it (lane changes may change that):
    ``t`` (s), ``x`` (m), ``v`` (m/s), ``v_lead`` (m/s), ``gap`` (m, space gap), ``present`` (bool), each (n,)."""
    n = rec.n
    mask = rec.vid[:n] == vid
    present = mask.any(axis=1)
    slot = np.argmax(mask, axis=1)
    rows = np.arange(n)
    lead = np.maximum(slot - 1, 0)
    ok = present & (slot > 0)
    nan = np.full(n, np.nan)
    x = np.where(present, rec.x[rows, slot], nan)
    v = np.where(present, rec.v[rows, slot], nan)
    x_lead = np.where(ok, rec.x[rows, lead], nan)
    v_lead = np.where(ok, rec.v[rows, lead], nan)
    return {"t": rec.t, "x": x, "v": v, "v_lead": v_lead, "gap": x_lead - x - VEHICLE_LENGTH, "present": present}


def smoothness(t: np.ndarray, v: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """Speed standard deviation (m/s), RMS acceleration (m/s^2) and minimum speed (m/s) of one speed trace,
    over the samples where ``mask`` (default: all finite ones)."""
    v = np.asarray(v, dtype=float)
    m = np.isfinite(v) if mask is None else (np.asarray(mask, bool) & np.isfinite(v))
    if m.sum() < 3:
        return {"speed_std_m_s": float("nan"), "accel_rms_m_s2": float("nan"), "min_speed_m_s": float("nan")}
    dt = float(t[1] - t[0])
    a = np.diff(v) / dt
    am = m[1:] & m[:-1]
    return {"speed_std_m_s": float(np.std(v[m])), "accel_rms_m_s2": float(np.sqrt(np.mean(a[am] ** 2))),
            "min_speed_m_s": float(np.min(v[m]))}


