"""The lane-change detector: transitions of the radar gap that no relative velocity explains (see the
package docstring), with their exposure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ...data.drives import DT
from .radar import DEFAULT_DETECTOR, DetectorConfig, RadarSeries


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) ends of the runs of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def _window_all(ok: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each pair, whether ``ok[lo:hi]`` is all True (False when the window leaves the array)."""
    n = len(ok)
    c = np.concatenate([[0], np.cumsum(~ok)])
    inside = (lo >= 0) & (hi <= n) & (lo <= hi)
    lo_c, hi_c = np.clip(lo, 0, n), np.clip(hi, 0, n)
    return inside & (c[hi_c] - c[lo_c] == 0)


def _nanmedian(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else float("nan")


def _track_mode(track: np.ndarray, lo: int, hi: int) -> float:
    """Most frequent integer TrackID in rows [lo, hi) (fractional, interpolated ones ignored); NaN if none."""
    seg = track[max(lo, 0):max(hi, 0)]
    seg = seg[np.isfinite(seg) & (np.abs(seg - np.round(seg)) < 1e-6)]
    if seg.size == 0:
        return float("nan")
    vals, counts = np.unique(seg, return_counts=True)
    return float(vals[np.argmax(counts)])


@dataclass
class Detection:
    """What :func:`detect_lane_changes` found in one series.

    ``events``: one row per accepted cut-in/cut-out (columns in :data:`EVENT_COLUMNS`); ``candidates``: every
    transition with the reason it was kept or rejected; ``exposure_gap`` (m) and ``exposure_v_lead`` (m/s):
    the state at each exposure step, each (n_exposure,); ``residual``: res per step (m), (n - 1,).
    """

    name: str
    events: pd.DataFrame
    candidates: pd.DataFrame
    exposure_gap: np.ndarray
    exposure_v_lead: np.ndarray
    residual: np.ndarray
    valid_rows: int
    skipped: str = ""

    @property
    def n_exposure(self) -> int:
        return len(self.exposure_gap)


EVENT_COLUMNS = (
    "drive", "kind", "row_before", "row_after", "t_before", "gap_before", "gap_after", "jump", "ratio",
    "v_ego", "v_lead_before", "v_lead_after", "rel_v_before", "rel_v_after", "track_before", "track_after",
    "track_changed", "lateral_before", "lateral_after", "duration_steps",
)


_TEXT_COLUMNS = ("drive", "kind", "reason")
_INT_COLUMNS = ("row_before", "row_after", "duration_steps")


def _empty_candidates() -> pd.DataFrame:
    """A candidates table with no rows but the column types of a full one."""
    def dtype(c: str):
        return object if c in _TEXT_COLUMNS else (np.int64 if c in _INT_COLUMNS else
                                                   (bool if c == "track_changed" else float))
    return pd.DataFrame({c: pd.Series(dtype=dtype(c)) for c in (*EVENT_COLUMNS, "reason")})


def _empty_detection(series: RadarSeries, reason: str) -> Detection:
    cand = _empty_candidates()
    return Detection(series.name, cand[list(EVENT_COLUMNS)].copy(), cand, np.zeros(0), np.zeros(0),
                     np.full(max(series.n - 1, 0), np.nan), 0, reason)


def valid_rows(series: RadarSeries, config: DetectorConfig) -> tuple[np.ndarray, np.ndarray]:
    """(valid, held) per row, each (n,): the row is usable; the row repeats the previous gap exactly."""
    g, rv, v = series.gap, series.rel_v, series.v_ego
    ok = series.valid & np.isfinite(g) & np.isfinite(rv) & np.isfinite(v) & (g > 0) & (g < config.max_gap)
    held = np.zeros(series.n, dtype=bool)
    held[1:] = g[1:] == g[:-1]
    starts, ends = _runs(held)
    for s, e in zip(starts, ends, strict=True):
        if e - s > config.max_hold_steps:
            ok[s - 1:e] = False
    return ok, held


def residuals(series: RadarSeries, held: np.ndarray) -> np.ndarray:
    """Per-step residual (m), (n - 1,): gap change not explained by the trapezoidal integral of rel_v.

    A held row (``held[k+1]``: gap[k+1] == gap[k]) gets 0; the step that ends a hold carries the residual
    accumulated since the hold began.
    """
    g, rv = series.gap, series.rel_v
    n = series.n
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (rv[1:] + rv[:-1]) * DT)])  # (n,)
    # anchor[k] = first row of the hold run that row k belongs to (k itself when not held)
    idx = np.where(held, 0, np.arange(n))
    anchor = np.maximum.accumulate(idx)
    k = np.arange(n - 1)
    a = anchor[k]
    res = g[k + 1] - g[a] - (integral[k + 1] - integral[a])
    res[held[1:]] = 0.0
    return res


def detect_lane_changes(series: RadarSeries, config: DetectorConfig = DEFAULT_DETECTOR) -> Detection:
    """Find the cut-ins and cut-outs of one drive's radar series; see the module docstring for the rules."""
    if series.n < config.pre_steps + config.persist_steps + 3:
        return _empty_detection(series, f"too short ({series.n} rows)")
    if not series.has_rel_v:
        return _empty_detection(series, "no RelativeVelocity values")
    ok, held = valid_rows(series, config)
    res = residuals(series, held)
    step_ok = ok[:-1] & ok[1:] & np.isfinite(res)
    anomalous = step_ok & (np.abs(res) > config.res_tol)

    # transitions: runs of anomalous steps, merged across short ordinary stretches
    a_starts, a_ends = _runs(anomalous)
    if a_starts.size:
        new = np.concatenate([[True], a_starts[1:] - a_ends[:-1] > config.merge_steps])
        t_first = a_starts[new]
        t_last = np.maximum.reduceat(a_ends, np.flatnonzero(new)) - 1  # last anomalous step
    else:
        t_first = t_last = np.zeros(0, dtype=np.int64)
    in_transition = np.zeros(len(res), dtype=bool)
    for f, last in zip(t_first, t_last, strict=True):
        in_transition[f + 1:last + 1] = True

    # exposure: the steps at which an event would have been accepted as far as the data allow: valid rows
    # around, a clean pre window, and not inside a transition (its first step counts)
    k = np.arange(len(res))
    exposure = (_window_all(ok, k - config.pre_steps, k + 2 + config.persist_steps)
                & _window_all(~anomalous, k - config.pre_steps, k) & ~in_transition)
    if config.require_track_change:  # a radar record (integer TrackID) before and after, as for events
        tid = series.track_id
        record = np.isfinite(tid) & (np.abs(tid - np.round(tid)) < 1e-6)
        c = np.concatenate([[0], np.cumsum(record)])
        before = c[k + 1] - c[np.clip(k - config.pre_steps, 0, None)]
        after = c[np.clip(k + 2 + config.persist_steps, None, series.n)] - c[k + 1]
        exposure &= (before > 0) & (after > 0)
    v_lead = series.v_ego + series.rel_v
    exp_gap, exp_v = series.gap[:-1][exposure], v_lead[:-1][exposure]

    # candidate transitions: row s (last before) to row e (first after)
    s_row, e_row = t_first.copy(), t_last + 1
    held_start = np.maximum.accumulate(np.where(held, 0, np.arange(series.n)))
    s_row = held_start[s_row]  # a hold just before the transition belongs to it
    duration = e_row - s_row
    rv = series.rel_v
    rv_pre = np.array([_nanmedian(rv[max(a - config.pre_steps, 0):a + 1]) for a in s_row])
    rv_post = np.array([_nanmedian(rv[b:b + config.persist_steps + 1]) for b in e_row])
    # old leader's track extrapolated forward and new leader's backward, compared at mid-transition
    jump = series.gap[e_row] - series.gap[s_row] - 0.5 * (rv_pre + rv_post) * duration * DT
    jump = np.nan_to_num(jump, nan=0.0)
    pre_clean = _window_all(ok, s_row - config.pre_steps, s_row + 1) & _window_all(
        ~anomalous, s_row - config.pre_steps, s_row)
    post_clean = _window_all(ok, e_row, e_row + config.persist_steps + 1) & _window_all(
        ~anomalous, e_row, e_row + config.persist_steps)
    big = np.abs(jump) >= config.jump_min
    # dropout pairs: consecutive transitions close in time whose big jumps cancel
    undone = np.zeros(len(jump), dtype=bool)
    if len(jump) > 1:
        close = (s_row[1:] - e_row[:-1]) <= config.dropout_steps
        cancel = big[1:] & big[:-1] & (np.sign(jump[1:]) != np.sign(jump[:-1])) & (
            np.abs(jump[1:] + jump[:-1]) < config.jump_min)
        pair = close & cancel
        undone[:-1] |= pair
        undone[1:] |= pair

    tid = series.track_id
    tb = np.array([_track_mode(tid, a - config.pre_steps, a + 1) for a in s_row])
    ta = np.array([_track_mode(tid, b, b + config.persist_steps + 1) for b in e_row])
    changed = np.isfinite(tb) & np.isfinite(ta) & (tb != ta)

    reason = np.full(len(jump), "accepted", dtype=object)
    reason[~post_clean] = "new gap not persistent / invalid rows after"
    reason[~pre_clean] = "no clean following before / invalid rows"
    if config.require_track_change:
        reason[~changed] = "same radar track before and after"
        reason[~(np.isfinite(tb) & np.isfinite(ta))] = "no radar record (integer TrackID) before or after"
    reason[duration > config.max_transition_steps] = "transition too long"
    reason[undone] = "dropout: undone by the next transition"
    reason[~big] = "jump below jump_min"

    s, e = s_row, e_row
    cand = pd.DataFrame({
        "drive": series.name,
        "kind": np.where(jump < 0, "in", "out"),
        "row_before": s, "row_after": e, "t_before": s * DT,
        "gap_before": series.gap[s], "gap_after": series.gap[e], "jump": jump,
        "ratio": series.gap[e] / series.gap[s],
        "v_ego": series.v_ego[s], "v_lead_before": series.v_ego[s] + rv_pre,
        "v_lead_after": series.v_ego[e] + rv_post,
        "rel_v_before": rv_pre, "rel_v_after": rv_post,
        "track_before": tb, "track_after": ta, "track_changed": changed,
        "lateral_before": series.lateral[s], "lateral_after": series.lateral[e],
        "duration_steps": duration, "reason": reason,
    })
    events = cand[cand["reason"] == "accepted"][list(EVENT_COLUMNS)].reset_index(drop=True)
    return Detection(series.name, events, cand, exp_gap, exp_v, res, int(ok.sum()))


