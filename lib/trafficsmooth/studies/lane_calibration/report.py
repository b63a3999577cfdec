"""What the calibration reports beside its fits: our coefficients against the authors' with bootstrap intervals,
the probabilities at a few operating points, and the document written to ``data/lane_change_calibrated.json``.
Coefficients are effective (the polynomial divided by its divisor), per 0.1 s step."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ...sim.lanes import LaneChangeParams, p_cut_in, p_cut_out
from .calibration import Calibration

OPERATING_POINTS = ((20.0, 10.0), (40.0, 15.0), (60.0, 20.0), (40.0, 28.0), (60.0, 30.0), (100.0, 30.0))
"""(space gap h in m, leader speed in m/s) at which the probabilities are reported."""

BOOTSTRAP_DIGITS = 6
"""Significant digits kept of every statistic derived from the bootstrap draws (interval ends). The draws' fits
sum and exponentiate in numpy, whose kernels follow the CPU's SIMD width, so their last bits differ between AVX2
and AVX-512 hosts (seen: 5e-11 relative in the gap ratio's fitted mean); 200 draws place a 2.5 % percentile no
better than about a fifth of the spread, so 6 digits keep far more than the bootstrap supports and give the same
bytes on either host. The point estimates are not rounded: they were found identical on both."""


def significant(x: float, digits: int = BOOTSTRAP_DIGITS) -> float:
    """``x`` rounded to ``digits`` significant digits (NaN and infinities as they are)."""
    return float(f"{x:.{digits}g}") if np.isfinite(x) else float(x)


def bootstrap_ci(boot: pd.DataFrame, column: str) -> tuple[float, float]:
    """95 % interval (2.5 and 97.5 percentiles) of a bootstrap column, each end to :data:`BOOTSTRAP_DIGITS`
    significant digits; NaNs with fewer than 2 values."""
    if boot.empty or column not in boot or boot[column].notna().sum() < 2:
        return (np.nan, np.nan)
    lo, hi = np.nanpercentile(boot[column], [2.5, 97.5])
    return significant(lo), significant(hi)


def coefficient_table(cal: Calibration, paper: LaneChangeParams, boot: pd.DataFrame) -> pd.DataFrame:
    """One row per coefficient: the cut-in breakpoint, c0..c2 of each cut-in piece and of the cut-out, the gap
    ratio's mean and std; ours with its bootstrap interval, and the authors'."""
    b = cal.cut_in.breakpoint
    rows = [{"part": "cut-in breakpoint", "coefficient": "v_lead (m/s)", "ours": b, "ours_ci_lo": np.nan,
             "ours_ci_hi": np.nan, "authors": paper.in_breaks[0]}]
    for part, fit, key, coeffs, divisor in [
            (f"cut-in, v_lead <= {b:g} (ours) / <= 25 (authors')", cal.cut_in.low, "in_low",
             paper.in_coeffs[0], paper.in_divisors[0]),
            (f"cut-in, v_lead > {b:g} (ours) / > 25 (authors')", cal.cut_in.high, "in_high",
             paper.in_coeffs[1], paper.in_divisors[1]),
            ("cut-out", cal.cut_out, "out", paper.out_coeffs, paper.out_divisor)]:
        unit = "v_lead" if key == "out" else "h"
        for i, name in enumerate(["c0 (1)", f"c1 (1/{'(m/s)' if key == 'out' else 'm'})",
                                  f"c2 (1/{'(m/s)^2' if key == 'out' else 'm^2'})"]):
            lo, hi = bootstrap_ci(boot, f"{key}_c{i}")
            rows.append({"part": part, "coefficient": f"{name} of {unit}", "ours": fit.coeffs[i], "ours_ci_lo": lo,
                         "ours_ci_hi": hi, "authors": coeffs[i] / divisor})
    for name, ours, authors, key in [("mean (-)", cal.gap_ratio.mean, paper.ratio_mean, "ratio_mean"),
                                     ("std (-)", cal.gap_ratio.std, paper.ratio_std, "ratio_std")]:
        lo, hi = bootstrap_ci(boot, key)
        rows.append({"part": "gap ratio", "coefficient": name, "ours": ours, "ours_ci_lo": lo, "ours_ci_hi": hi,
                     "authors": authors})
    return pd.DataFrame(rows)


def _clipped_poly(c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, x: np.ndarray) -> np.ndarray:
    """c0 + c1 x + c2 x^2 clipped to [0, 1], for every draw (rows) at every x (columns)."""
    return np.clip(c0[:, None] + x[None, :] * (c1[:, None] + x[None, :] * c2[:, None]), 0.0, 1.0)


def operating_points(cal: Calibration, paper: LaneChangeParams, boot: pd.DataFrame,
                     points: tuple[tuple[float, float], ...] = OPERATING_POINTS) -> pd.DataFrame:
    """P_in and P_out, ours and the authors', at each (h, v_lead) point; with 95 % intervals of ours from the
    bootstrap draws when there are any (the coefficients are correlated, the probabilities better
    determined), their ends to :data:`BOOTSTRAP_DIGITS` significant digits."""
    out = pd.DataFrame({"h (m)": [h for h, _ in points], "v_lead (m/s)": [v for _, v in points]})
    h, v = out["h (m)"].to_numpy(), out["v_lead (m/s)"].to_numpy()
    out["P_in ours"] = cal.cut_in(h, v)
    out["P_in authors'"] = p_cut_in(h, v, paper)
    out["P_out ours"] = cal.cut_out(v)
    out["P_out authors'"] = p_cut_out(v, paper)
    if not boot.empty:
        def draws(key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return boot[f"{key}_c0"].to_numpy(), boot[f"{key}_c1"].to_numpy(), boot[f"{key}_c2"].to_numpy()

        draws_in = np.where(v[None, :] <= cal.cut_in.breakpoint, _clipped_poly(*draws("in_low"), h),
                            _clipped_poly(*draws("in_high"), h))
        draws_out = _clipped_poly(*draws("out"), v)
        rounded = np.vectorize(significant, otypes=[float])
        out["P_in ours 2.5%"], out["P_in ours 97.5%"] = rounded(np.nanpercentile(draws_in, [2.5, 97.5], axis=0))
        out["P_out ours 2.5%"], out["P_out ours 97.5%"] = rounded(np.nanpercentile(draws_out, [2.5, 97.5], axis=0))
    return out


def calibrated_document(cal: Calibration, boot: pd.DataFrame, points: pd.DataFrame, provenance: dict) -> dict:
    """The JSON document of the calibrated model: :meth:`Calibration.to_json` (the schema of
    ``lane_change_paper.json``), the bootstrap intervals and draw count, the operating points, the provenance."""
    doc = cal.to_json()
    doc["bootstrap_95ci"] = {col: list(bootstrap_ci(boot, col)) for col in boot.columns} if not boot.empty else {}
    doc["bootstrap_draws"] = len(boot)
    doc["operating_points"] = points.to_dict(orient="records")
    doc["provenance"] = provenance
    return doc
