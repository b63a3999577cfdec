"""Smoothing measured along the platoon on the same stretch of road for every vehicle.

A wave that the trajectory leader meets at time t reaches the vehicle n places behind it later. Measured over
one time window for every vehicle, the vehicles at the back see other waves than the front (the leader's
first deep stop may fall inside the window for them and not for the front). :func:`road_smoothing` measures
every vehicle over the same stretch of road instead, [x_0, x_1]: from where the trajectory leader is when the
time window opens to where the last vehicle is when it closes, so that every vehicle drives all of it inside
the window. Its ratios compare each vehicle with the vehicle directly ahead of it, and each AV with the AV
ahead of it (the trajectory leader for the first AV), on that stretch.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .metrics import Recorder

ROAD_METRICS = ("speed_std_road_m_s", "accel_rms_road_m_s2", "wave_std_road_m_s")
ROAD_RATIOS = ("speed_std_road_vs_ahead", "speed_std_road_vs_av_ahead", "wave_std_road_vs_ahead",
               "wave_std_road_vs_av_ahead")
ROAD_COLUMNS = ("road_from_m", "road_to_m", *ROAD_METRICS, *ROAD_RATIOS)
"""The columns of :func:`road_smoothing`."""


def previous_av_values(values: np.ndarray, is_av: np.ndarray) -> np.ndarray:
    """For each AV (``is_av``), the value of the AV ahead of it, or of entry 0 (the trajectory leader) for the
    first AV; NaN for the others. ``values`` and ``is_av`` are in platoon order."""
    reference = np.flatnonzero(is_av | (np.arange(len(values)) == 0))  # the leader and the AVs, in order
    out = np.full(len(values), np.nan)
    out[reference[1:]] = values[reference[:-1]]
    return out


def road_stretch(recs, window: tuple[float, float]) -> tuple[float, float]:
    """The stretch of road (m) that every vehicle of every run of ``recs`` (records of one drive, no lane changes)
    drives inside ``window`` (s): from the furthest position of the trajectory leader when the window opens to
    the nearest position of a last vehicle when it closes."""
    x0 = max(float(r.x[window_indices(r, window)[0], 0]) for r in recs)
    x1 = min(float(r.x[window_indices(r, window)[1], _last_slot(r)]) for r in recs)
    return x0, x1


def window_indices(rec: Recorder, window: tuple[float, float]) -> tuple[int, int]:
    """The first and last sample of ``rec`` inside ``window`` (s)."""
    return (int(np.ceil(window[0] / rec.dt - 1e-9)), min(int(np.floor(window[1] / rec.dt + 1e-9)), rec.n - 1))


def _last_slot(rec: Recorder) -> int:
    return int(np.flatnonzero(rec.kind[0] >= 0)[-1]) if hasattr(rec, "kind") else rec.x.shape[1] - 1


def road_smoothing(rec: Recorder, window: tuple[float, float], trend: np.ndarray, cols: np.ndarray,
                   av_number: np.ndarray, road: tuple[float, float] | None = None) -> pd.DataFrame:
    """Per slot of ``cols`` (slot 0 the trajectory leader, then the followers in order; a run without lane
    changes): the stretch of road [``road_from_m``, ``road_to_m``] (the leader's position at the window's
    start, the last vehicle's at its end), the smoothing metrics of each vehicle's samples on it
    (:data:`ROAD_METRICS`), and the ratios of speed std and wave std to the vehicle directly ahead
    (``*_vs_ahead``) and, for AVs (``av_number`` > 0), to the AV ahead or the leader (``*_vs_av_ahead``).

    ``trend`` is each slot's moving-average speed (the wave metric removes it), (n_samples, len(cols));
    ``window`` is [t0, t1] in s; ``road`` the stretch (m), by default this run's own (:func:`road_stretch`):
    pass the common stretch of the runs that are compared. NaN metrics where the last vehicle never reaches the
    stretch's start.
    """
    n = rec.n
    i0, i1 = window_indices(rec, window)
    x, v, a = (getattr(rec, f)[:n][:, cols] for f in ("x", "v", "a"))
    out = pd.DataFrame(index=range(len(cols)))
    x0, x1 = (road if road is not None else (x[i0, 0], x[i1, -1])) if i1 > i0 else (np.nan, np.nan)
    out["road_from_m"], out["road_to_m"] = x0, x1
    on_road = (x >= x0) & (x <= x1)
    on_road[:i0] = on_road[i1 + 1:] = False
    enough = on_road.sum(axis=0) >= 3
    with np.errstate(invalid="ignore", divide="ignore"):
        for name, series in (("speed_std_road_m_s", v), ("wave_std_road_m_s", v - trend)):
            out[name] = np.where(enough, np.nanstd(np.where(on_road, series, np.nan), axis=0), np.nan) \
                if enough.any() else np.nan
        out["accel_rms_road_m_s2"] = np.where(enough, np.sqrt(np.nanmean(np.where(on_road, a * a, np.nan), axis=0)),
                                              np.nan) if enough.any() else np.nan
        for m in ("speed_std_road_m_s", "wave_std_road_m_s"):
            values = out[m].to_numpy(dtype=float)
            out[m.replace("_m_s", "_vs_ahead")] = values / np.r_[np.nan, values[:-1]]
            out[m.replace("_m_s", "_vs_av_ahead")] = values / previous_av_values(values, np.asarray(av_number) > 0)
    return out[list(ROAD_COLUMNS)]
