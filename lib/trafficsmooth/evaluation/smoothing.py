"""Smoothing measured along the platoon on the same part of the leader's drive for every vehicle.

A wave that the trajectory leader makes at time t reaches the vehicle n places behind it some seconds later.
Measured over one time window for every vehicle, the vehicles at the back see other waves than the front (the
leader's first deep stop may fall inside the window for them and not for the front). :func:`speed_lags`
estimates each vehicle's lag behind the leader (s) from the cross-correlation of the speeds of adjacent
vehicles, and :func:`lagged_smoothing` measures every vehicle over the window shifted by its own lag: the
leader over [t0, t0 + S], vehicle j over [t0 + lag_j, t0 + lag_j + S], with one span S for every run that is
compared (:func:`common_span`), so that all of them answer the same part of the leader's drive. Its ratios
compare each vehicle with the vehicle directly ahead of it, and each AV with the AV ahead of it (the
trajectory leader for the first AV), on those windows.

(The same stretch of road is no substitute here: waves travel upstream, so a vehicle that reaches a place
later meets other waves there; and on a 12-minute drive the road every one of 200 vehicles covers inside the
window is about 1 km.)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .metrics import Recorder

MAX_STEP_LAG_S = 30.0
"""Longest lag of a vehicle behind the one directly ahead searched for (s); one to two seconds in practice."""
LAGGED_METRICS = ("speed_std_lagged_m_s", "accel_rms_lagged_m_s2", "wave_std_lagged_m_s")
LAGGED_RATIOS = ("speed_std_lagged_vs_ahead", "speed_std_lagged_vs_av_ahead", "wave_std_lagged_vs_ahead",
                 "wave_std_lagged_vs_av_ahead")
LAGGED_COLUMNS = ("lag_s", "span_s", *LAGGED_METRICS, *LAGGED_RATIOS)
"""The columns of :func:`lagged_smoothing`."""


def window_indices(rec: Recorder, window: tuple[float, float]) -> tuple[int, int]:
    """The first and last sample of ``rec`` inside ``window`` (s)."""
    return int(np.ceil(window[0] / rec.dt - 1e-9)), min(int(np.floor(window[1] / rec.dt + 1e-9)), rec.n - 1)


def speed_lags(v: np.ndarray, dt: float, max_step_s: float = MAX_STEP_LAG_S) -> np.ndarray:
    """Lag (s) of each column of ``v`` ((n_samples, n_vehicles): speeds or their wave part; column 0 the leader,
    then the followers in platoon order) behind column 0: the sum of each vehicle's lag behind the one directly
    ahead, the shift in [0, max_step_s] that maximises the unbiased cross-correlation of their mean-removed
    series (one FFT per column). Adjacent vehicles drive nearly the same trace, so each peak is sharp, where a
    far follower's correlation with the leader itself can peak at a wrong lag."""
    z = v - v.mean(axis=0)
    n = len(z)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spectrum = np.fft.rfft(z, size, axis=0)
    # corr[k, j] = sum_t z_j(t) z_{j+1}(t + k): vehicle j + 1's speed k samples later matches vehicle j's now
    corr = np.fft.irfft(np.conj(spectrum[:, :-1]) * spectrum[:, 1:], size, axis=0)
    max_k = min(round(max_step_s / dt), n - 1)
    overlap = (n - np.arange(max_k + 1))[:, None]  # samples in each sum: without it small lags are favoured
    steps = np.argmax(corr[: max_k + 1] / overlap, axis=0)
    return np.r_[0, np.cumsum(steps)] * dt


def run_lags(rec: Recorder, window: tuple[float, float], wave: np.ndarray) -> np.ndarray:
    """:func:`speed_lags` (s) of a run's vehicles from their wave parts ``wave`` (speed minus its trend,
    (n_samples, n_vehicles), platoon order) inside ``window``: the slow trend correlates at any lag."""
    i0, i1 = window_indices(rec, window)
    return speed_lags(wave[i0:i1 + 1], rec.dt) if i1 - i0 >= 3 else np.zeros(wave.shape[1])


def common_span(recs: Sequence[Recorder], window: tuple[float, float], lags: Sequence[np.ndarray]) -> float:
    """The longest span S (s) such that every vehicle of every run, shifted by its lag, stays inside ``window``."""
    return min((window_indices(r, window)[1] - window_indices(r, window)[0]) * r.dt - float(np.max(lag))
               for r, lag in zip(recs, lags, strict=True))


def previous_av_values(values: np.ndarray, is_av: np.ndarray) -> np.ndarray:
    """For each AV (``is_av``), the value of the AV ahead of it, or of entry 0 (the trajectory leader) for the
    first AV; NaN for the others. ``values`` and ``is_av`` are in platoon order."""
    reference = np.flatnonzero(is_av | (np.arange(len(values)) == 0))  # the leader and the AVs, in order
    out = np.full(len(values), np.nan)
    out[reference[1:]] = values[reference[:-1]]
    return out


def lagged_smoothing(rec: Recorder, window: tuple[float, float], v: np.ndarray, a: np.ndarray, wave: np.ndarray,
                     lags: np.ndarray, span: float, av_number: np.ndarray) -> pd.DataFrame:
    """Per vehicle (columns of ``v``, ``a``, ``wave``: speed, acceleration and wave part, (n_samples, n_vehicles),
    platoon order, the trajectory leader first): its lag (``lag_s``), the smoothing metrics over its window
    [t0 + lag, t0 + lag + span] (:data:`LAGGED_METRICS`), and the ratios of speed std and wave std to the vehicle
    directly ahead (``*_vs_ahead``) and, for AVs (``av_number`` > 0), to the AV ahead or the leader
    (``*_vs_av_ahead``). NaN metrics where the span is under three samples."""
    i0 = window_indices(rec, window)[0]
    k = np.round(np.asarray(lags) / rec.dt).astype(int)
    m = int(np.floor(span / rec.dt + 1e-9)) + 1 if np.isfinite(span) else 0
    out = pd.DataFrame({"lag_s": k * rec.dt, "span_s": span})
    if m < 3:
        for c in (*LAGGED_METRICS, *LAGGED_RATIOS):
            out[c] = np.nan
        return out[list(LAGGED_COLUMNS)]
    rows = i0 + k[None, :] + np.arange(m)[:, None]  # (m, n_vehicles): each vehicle's own shifted window
    cols = np.arange(v.shape[1])[None, :]
    out["speed_std_lagged_m_s"] = v[rows, cols].std(axis=0)
    out["accel_rms_lagged_m_s2"] = np.sqrt((a[rows, cols] ** 2).mean(axis=0))
    out["wave_std_lagged_m_s"] = wave[rows, cols].std(axis=0)
    is_av = np.asarray(av_number) > 0
    for name in ("speed_std_lagged_m_s", "wave_std_lagged_m_s"):
        values = out[name].to_numpy(dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):  # a vehicle ahead at constant speed: inf, as it is
            out[name.replace("_m_s", "_vs_ahead")] = values / np.r_[np.nan, values[:-1]]
            out[name.replace("_m_s", "_vs_av_ahead")] = values / previous_av_values(values, is_av)
    return out[list(LAGGED_COLUMNS)]
