"""Maximum-likelihood fits of the cut-in and cut-out rates, the breakpoint choice and the gap-ratio law."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import pandas as pd
from scipy import optimize, stats

from ...sim.lanes import MIN_GAP, PLACEMENT_HEADWAY
from ...sim.simulator import VEHICLE_LENGTH
from .detector import Detection
from .radar import DEFAULT_BREAKPOINTS, LIKELIHOOD_FLOOR, MIN_PIECE_EVENTS
from .rates import bin_rates


@dataclass(frozen=True)
class PolyFit:
    """A per-step rate ``max(c0 + c1 x + c2 x^2, 0)`` fitted by maximum likelihood.

    ``coeffs`` (c0, c1, c2) in units of the variable x; ``loglik``: Poisson log-likelihood at the optimum
    (up to a constant); ``n_events``, ``exposure`` (steps); ``x_range``: (min, max) of the exposure.
    """

    coeffs: tuple[float, float, float]
    loglik: float
    n_events: int
    exposure: int
    x_range: tuple[float, float]

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        c0, c1, c2 = self.coeffs
        return np.clip(c0 + x * (c1 + x * c2), 0.0, 1.0)


def _exposure_histogram(exposure_x: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean x, count) of the exposure in bins of width ``resolution`` (empty bins dropped)."""
    if exposure_x.size == 0:
        return np.zeros(0), np.zeros(0)
    b = np.floor(exposure_x / resolution).astype(np.int64)
    b -= b.min()
    n = np.bincount(b).astype(float)
    sx = np.bincount(b, weights=exposure_x)
    keep = n > 0
    return sx[keep] / n[keep], n[keep]


def fit_poly_rate(event_x, exposure_x, resolution: float = 0.5) -> PolyFit:
    """Fit ``P(x) = max(c0 + c1 x + c2 x^2, 0)`` per step to events at ``event_x``, steps at ``exposure_x``.

    Maximises ``sum_events log P(x_e) - sum_steps P(x_k)`` (the Poisson approximation of independent
    Bernoulli steps; the step sum is taken over an exposure histogram of width ``resolution`` in x's unit).
    Raises ValueError without exposure. With no events the fit is identically 0.
    """
    ev = np.asarray(event_x, dtype=float)
    ex = np.asarray(exposure_x, dtype=float)
    if ex.size == 0:
        raise ValueError("fit_poly_rate: no exposure steps to fit on")
    xr = (float(ex.min()), float(ex.max()))
    if ev.size == 0:
        return PolyFit((0.0, 0.0, 0.0), 0.0, 0, int(ex.size), xr)
    xm, n = _exposure_histogram(ex, resolution)
    scale_x = max(float(np.abs(ex).max()), 1e-9)
    rate0 = ev.size / ex.size
    u_ev, u_ex = ev / scale_x, xm / scale_x

    def nll(a: np.ndarray) -> float:
        p_ev = rate0 * (a[0] + u_ev * (a[1] + u_ev * a[2]))
        p_ex = rate0 * (a[0] + u_ex * (a[1] + u_ex * a[2]))
        return float(np.sum(n * np.maximum(p_ex, 0.0)) - np.sum(np.log(np.maximum(p_ev, LIKELIHOOD_FLOOR))))

    starts = [np.array([1.0, 0.0, 0.0])]
    # weighted least squares on a coarse binning as a second starting point
    edges = np.quantile(ex, np.linspace(0, 1, 9))
    edges = np.unique(edges)
    if len(edges) > 3:
        tab = bin_rates(ev, ex, edges)
        w = tab["exposure"].to_numpy(float)
        xb = tab["x_mean"].to_numpy() / scale_x
        yb = np.nan_to_num(tab["rate"].to_numpy()) / rate0
        A = np.stack([np.ones_like(xb), xb, xb * xb], axis=1) * np.sqrt(w)[:, None]
        sol, *_ = np.linalg.lstsq(A, yb * np.sqrt(w), rcond=None)
        starts.append(sol)
    best = None
    for a0 in starts:
        r = optimize.minimize(nll, a0, method="Nelder-Mead",
                              options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 20000, "maxfev": 40000})
        r = optimize.minimize(nll, r.x, method="Nelder-Mead",
                              options={"xatol": 1e-9, "fatol": 1e-11, "maxiter": 20000, "maxfev": 40000})
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None  # starts is never empty
    a = best.x
    coeffs = (float(rate0 * a[0]), float(rate0 * a[1] / scale_x), float(rate0 * a[2] / scale_x**2))
    return PolyFit(coeffs, float(-best.fun), int(ev.size), int(ex.size), xr)


@dataclass(frozen=True)
class PiecewiseFit:
    """``P_in(h, v_lead)``: ``low`` for v_lead <= ``breakpoint`` (m/s), ``high`` above; ``scan``: the
    log-likelihood of every candidate breakpoint (NaN where a piece had too few events), with the held-out
    log-likelihood ``cv_loglik`` when the breakpoint was chosen by cross-validation."""

    breakpoint: float
    low: PolyFit
    high: PolyFit
    scan: pd.DataFrame
    method: str = "ml"

    def __call__(self, h, v_lead) -> np.ndarray:
        h, v_lead = np.broadcast_arrays(np.asarray(h, float), np.asarray(v_lead, float))
        return np.where(v_lead <= self.breakpoint, self.low(h), self.high(h))


def fit_piecewise_cut_in(event_h, event_v, exposure_h, exposure_v,
                         candidates: Sequence[float] = DEFAULT_BREAKPOINTS,
                         min_events: int = MIN_PIECE_EVENTS, resolution: float = 0.5,
                         choose: float | None = None) -> PiecewiseFit:
    """Fit ``P_in`` as two quadratics in the gap h (m), split at a v_lead (m/s) breakpoint.

    Every candidate leaving ``min_events`` events on each side is fitted; the breakpoint is the one of
    largest likelihood, or ``choose`` when given (it must be a valid candidate).
    """
    eh, ev = np.asarray(event_h, float), np.asarray(event_v, float)
    xh, xv = np.asarray(exposure_h, float), np.asarray(exposure_v, float)
    rows, fits = [], {}
    for b in candidates:
        b = float(b)
        lo_e, lo_x = ev <= b, xv <= b
        n_lo, n_hi = int(lo_e.sum()), int((~lo_e).sum())
        if n_lo < min_events or n_hi < min_events or lo_x.sum() == 0 or (~lo_x).sum() == 0:
            rows.append({"breakpoint": b, "loglik": np.nan, "events_low": n_lo, "events_high": n_hi})
            continue
        f_lo = fit_poly_rate(eh[lo_e], xh[lo_x], resolution)
        f_hi = fit_poly_rate(eh[~lo_e], xh[~lo_x], resolution)
        fits[b] = (f_lo, f_hi)
        rows.append({"breakpoint": b, "loglik": f_lo.loglik + f_hi.loglik, "events_low": n_lo,
                     "events_high": n_hi})
    scan = pd.DataFrame(rows)
    if not fits:
        raise ValueError(
            f"fit_piecewise_cut_in: no candidate breakpoint leaves {min_events} events on each side "
            f"({eh.size} events in all); lower min_events or widen the candidates"
        )
    if choose is None:
        best, method = float(cast(float, scan.loc[cast(int, scan["loglik"].idxmax()), "breakpoint"])), "ml"
    elif float(choose) in fits:
        best, method = float(choose), "given"
    else:
        raise ValueError(f"fit_piecewise_cut_in: breakpoint {choose} is not a candidate with a valid fit")
    return PiecewiseFit(best, *fits[best], scan, method)


def poly_loglik(fit: PolyFit, event_x, exposure_x, resolution: float = 0.5) -> float:
    """Poisson log-likelihood ``sum_events log P(x_e) - sum_steps P(x_k)`` of ``fit`` on other data."""
    ev = np.asarray(event_x, float)
    xm, n = _exposure_histogram(np.asarray(exposure_x, float), resolution)
    return float(np.sum(np.log(np.maximum(fit(ev), LIKELIHOOD_FLOOR))) - np.sum(n * fit(xm)))


def breakpoint_cv(detections: list[Detection], candidates: Sequence[float] = DEFAULT_BREAKPOINTS,
                  n_folds: int = 5, seed: int = 0, min_events: int = MIN_PIECE_EVENTS) -> pd.DataFrame:
    """Held-out log-likelihood of the cut-in model for each candidate breakpoint (m/s).

    The drives are split at random (seeded) into ``n_folds`` groups; each group is predicted by the fit on
    the others. Returns breakpoint, cv_loglik (summed over folds; NaN when a training set, which holds about
    ``(n_folds - 1) / n_folds`` of the data, leaves fewer than that share of ``min_events`` events on a side).
    """
    min_train = max(1, int(np.floor(min_events * (n_folds - 1) / n_folds)))
    used = [d for d in detections if not d.skipped and d.n_exposure > 0]
    if len(used) < n_folds:
        raise ValueError(f"breakpoint_cv: {len(used)} drives with data cannot make {n_folds} folds")
    fold = np.random.default_rng(seed).permutation(len(used)) % n_folds

    def pool(ds):
        frames = [d.events[d.events["kind"] == "in"] for d in ds]
        ins = pd.concat(frames, ignore_index=True)
        return (ins["gap_before"].to_numpy(), ins["v_lead_before"].to_numpy(),
                np.concatenate([d.exposure_gap for d in ds]), np.concatenate([d.exposure_v_lead for d in ds]))

    parts = [(pool([d for d, f in zip(used, fold, strict=True) if f != i]),
              pool([d for d, f in zip(used, fold, strict=True) if f == i])) for i in range(n_folds)]
    rows = []
    for b in candidates:
        total = 0.0
        for (eh, ev, xh, xv), (th, tv, txh, txv) in parts:
            lo_e, lo_x = ev <= b, xv <= b
            if lo_e.sum() < min_train or (~lo_e).sum() < min_train or lo_x.sum() == 0 or (~lo_x).sum() == 0:
                total = np.nan
                break
            for e_mask, x_mask, te_mask, tx_mask in ((lo_e, lo_x, tv <= b, txv <= b),
                                                     (~lo_e, ~lo_x, tv > b, txv > b)):
                f = fit_poly_rate(eh[e_mask], xh[x_mask])
                total += poly_loglik(f, th[te_mask], txh[tx_mask])
        rows.append({"breakpoint": float(b), "cv_loglik": total})
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class ClippedNormalFit:
    """A normal law clipped to [lo, hi]: ``mean``, ``std`` and the sample size ``n``."""

    mean: float
    std: float
    lo: float
    hi: float
    n: int


def fit_clipped_normal(x, lo: float = 0.0, hi: float = 1.0) -> ClippedNormalFit:
    """Censored maximum-likelihood normal for samples of ``clip(Normal(mean, std), lo, hi)``.

    Samples at or beyond a bound count as censored there; inside ones by their density. Needs >= 2 samples.
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        raise ValueError(f"fit_clipped_normal: need at least 2 finite samples, got {x.size}")
    at_lo, at_hi = x <= lo, x >= hi
    inner = x[~at_lo & ~at_hi]

    def nll(theta: np.ndarray) -> float:
        m, log_s = theta
        s = np.exp(log_s)
        ll = stats.norm.logpdf(inner, m, s).sum()
        ll += at_lo.sum() * stats.norm.logcdf(lo, m, s) + at_hi.sum() * stats.norm.logsf(hi, m, s)
        return -float(ll)

    m0, s0 = float(np.mean(x)), float(max(np.std(x), 1e-3))
    r = optimize.minimize(nll, np.array([m0, np.log(s0)]), method="Nelder-Mead",
                          options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 5000})
    return ClippedNormalFit(float(r.x[0]), float(np.exp(r.x[1])), lo, hi, int(x.size))


def placement_ratio(gap_before, gap_after, v_ego, v_inserted) -> np.ndarray:
    """The simulator's placement ratio ``(g - g_lo) / (g_hi - g_lo)`` of observed cut-ins (dimensionless).

    ``g`` = gap_after (m), with the bounds of :mod:`trafficsmooth.sim.lanes` for an ego at ``v_ego`` and an
    inserted vehicle at ``v_inserted`` (m/s); NaN where ``g_lo >= g_hi``.
    """
    h, g = np.asarray(gap_before, float), np.asarray(gap_after, float)
    g_lo = np.maximum(MIN_GAP, PLACEMENT_HEADWAY * np.asarray(v_ego, float))
    g_hi = h - VEHICLE_LENGTH - np.maximum(MIN_GAP, PLACEMENT_HEADWAY * np.asarray(v_inserted, float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(g_hi > g_lo, (g - g_lo) / (g_hi - g_lo), np.nan)


