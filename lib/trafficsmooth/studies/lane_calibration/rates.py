"""Event rates per step in bins, with Wilson and Poisson confidence intervals."""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import stats

from .radar import Z95


def wilson_interval(k, n, z: float = Z95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion ``k / n`` (arrays); (0, 1) where ``n == 0``."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n > 0, k / n, 0.0)
        denom = 1.0 + z * z / n
        center = (p + z * z / (2 * n)) / denom
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
        lo = np.where(n > 0, np.clip(center - half, 0.0, p), 0.0)  # lo <= p <= hi despite round-off
        hi = np.where(n > 0, np.clip(center + half, p, 1.0), 1.0)
    return lo, hi


def poisson_interval(k, exposure, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Exact (Garwood) interval of a Poisson rate ``k / exposure`` (per step)."""
    k = np.asarray(k, dtype=float)
    e = np.asarray(exposure, dtype=float)
    alpha = 1.0 - level
    lo = np.where(k > 0, stats.chi2.ppf(alpha / 2, 2 * k) / 2, 0.0)
    hi = stats.chi2.ppf(1 - alpha / 2, 2 * (k + 1)) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(e > 0, lo / e, 0.0), np.where(e > 0, hi / e, np.inf)


def bin_rates(event_x: ArrayLike, exposure_x: ArrayLike, edges: ArrayLike) -> pd.DataFrame:
    """Per-step event rate in bins of a variable, with Wilson 95 % intervals.

    ``event_x``: the variable at each event, ``exposure_x``: at each exposure step (same unit). Returns one
    row per bin: lo, hi, x_mean (mean over the exposure steps of the bin), exposure (steps), events, rate,
    ci_lo, ci_hi. Values outside the edges are dropped.
    """
    edges = np.asarray(edges, dtype=float)
    ev = np.asarray(event_x, dtype=float)
    ex = np.asarray(exposure_x, dtype=float)
    n_bins = len(edges) - 1
    ev_bin = np.searchsorted(edges, ev, side="right") - 1
    ex_bin = np.searchsorted(edges, ex, side="right") - 1
    ev_bin = ev_bin[(ev_bin >= 0) & (ev_bin < n_bins)]
    keep = (ex_bin >= 0) & (ex_bin < n_bins)
    ex_bin, ex = ex_bin[keep], ex[keep]
    n = np.bincount(ex_bin, minlength=n_bins).astype(float)
    k = np.bincount(ev_bin, minlength=n_bins).astype(float)
    sx = np.bincount(ex_bin, weights=ex, minlength=n_bins)
    lo, hi = wilson_interval(k, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_mean = np.where(n > 0, sx / n, 0.5 * (edges[:-1] + edges[1:]))
        rate = np.where(n > 0, k / n, np.nan)
    return pd.DataFrame({"lo": edges[:-1], "hi": edges[1:], "x_mean": x_mean, "exposure": n.astype(np.int64),
                         "events": k.astype(np.int64), "rate": rate, "ci_lo": lo, "ci_hi": hi})


