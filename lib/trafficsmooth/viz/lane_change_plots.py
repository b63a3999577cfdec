"""The lane-change calibration's figures (notebook ``lane_change_calibration``): example events of the
detector on the radar, and the fitted rates against the binned data and the authors' coefficients. Gaps in
m, speeds in m/s, times in s, rates per 0.1 s step."""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..data.drives import DT, resolve_drive
from ..sim.lanes import LaneChangeParams, p_cut_in, p_cut_out
from ..studies import lane_calibration as lc
from . import plots

EXAMPLE_WINDOW = 40
"""Rows (0.1 s) shown either side of an example transition."""
H_GRID = np.linspace(0.0, 130.0, 261)
"""Space gaps at which the cut-in curves are drawn (m)."""
V_GRID = np.linspace(0.0, 40.0, 161)
"""Leader speeds at which the cut-out curve is drawn (m/s)."""
WELL_MEASURED_STEPS = 1000
"""Bins with at least this exposure set the y range; wider error bars of thinner bins are cut."""


def radar_reader(root: str | Path | None = None) -> Callable[[str], lc.RadarSeries]:
    """A function that reads (once) a drive's radar, the drive given by name, from the data folder ``root``."""
    cache: dict[str, lc.RadarSeries] = {}

    def series_of(drive: str) -> lc.RadarSeries:
        if drive not in cache:
            cache[drive] = lc.read_radar(resolve_drive(drive, root))
        return cache[drive]

    return series_of


def _spread(frame: pd.DataFrame, n: int) -> pd.DataFrame:
    """``n`` candidates spread over the range of |jump| (smallest, ..., largest)."""
    if len(frame) == 0:
        return frame
    order = frame.assign(aj=frame.jump.abs()).sort_values("aj")
    idx = np.unique(np.round(np.linspace(0, len(order) - 1, n)).astype(int))
    return order.iloc[idx]


def example_events(candidates: pd.DataFrame) -> pd.DataFrame:
    """The candidates to show: 3 accepted cut-ins and 3 cut-outs spread over |jump|, one radar dropout and the
    largest jump below ``jump_min``."""
    acc = candidates[candidates.reason == "accepted"]
    return pd.concat([
        _spread(acc[acc.kind == "in"], 3), _spread(acc[acc.kind == "out"], 3),
        candidates[candidates.reason.str.startswith("dropout")].head(1),
        candidates[candidates.reason == "jump below jump_min"].pipe(
            lambda f: f.iloc[(f.jump.abs()).argsort()[::-1][:1]]),
    ])


def detector_examples_figure(examples: pd.DataFrame, series_of: Callable[[str], lc.RadarSeries], direction: str,
                             ncols: int = 3):
    """One panel per example: the measured gap around the candidate and the gaps the relative velocity
    predicts forward from the last row before (old leader) and backward from the first row after (new
    leader); the transition shaded. ``series_of(drive)`` gives a drive's radar."""
    n_panels = len(examples)
    nrows = int(np.ceil(n_panels / ncols))
    with plots.paper_style():
        fig, axes = plt.subplots(nrows, ncols, figsize=(plots.DOUBLE_COLUMN, 2.1 * nrows), squeeze=False)
        for ax, (_, ev) in zip(axes.flat, examples.iterrows(), strict=False):
            s = series_of(ev.drive)
            a, b = int(ev.row_before), int(ev.row_after)
            rows = np.arange(max(a - EXAMPLE_WINDOW, 0), min(b + EXAMPLE_WINDOW, s.n - 1) + 1)
            t = (rows - a) * DT
            integral = np.concatenate([[0.0], np.cumsum(0.5 * (s.rel_v[1:] + s.rel_v[:-1]) * DT)])
            fwd = s.gap[a] + integral[rows] - integral[a]
            bwd = s.gap[b] + integral[rows] - integral[b]
            ax.plot(t, s.gap[rows], "k.-", ms=3, lw=0.8, label="measured gap")
            ax.plot(t[rows >= a], fwd[rows >= a], "C0--", lw=1.2, label="predicted by rel. velocity, old leader")
            ax.plot(t[rows <= b], bwd[rows <= b], "C1--", lw=1.2, label="predicted by rel. velocity, new leader")
            ax.axvspan(0, (b - a) * DT, color="0.85", zorder=0)
            verdict = ({"in": "cut-in", "out": "cut-out"}[ev.kind] if ev.reason == "accepted"
                       else f"rejected: {ev.reason}")
            ax.set_title("\n".join([*textwrap.wrap(f"{verdict}: jump J = {ev.jump:+.1f} m", 40),
                                    f"{ev.drive[:10]}, row {a}, track {ev.track_before:.0f} -> {ev.track_after:.0f}"]))
            ax.set_xlabel("time from the last row before (s)")
            ax.set_ylabel("space gap (m)")
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[n_panels:]:
            ax.axis("off")
        fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, frameon=False)
        fig.suptitle(f"Lane-change detector on the I-24 radar ({direction} drives): examples")
    return fig


def _paper_cut_in_mix(h: np.ndarray, v_exposure: np.ndarray, paper: LaneChangeParams) -> np.ndarray:
    """The authors' P_in(h) averaged over the leader speeds ``v_exposure`` (their breakpoint splits them)."""
    frac_low = np.mean(v_exposure <= paper.in_breaks[0]) if v_exposure.size else 0.0
    return frac_low * p_cut_in(h, 0.0, paper) + (1 - frac_low) * p_cut_in(h, 99.0, paper)


def _y_top(tab: pd.DataFrame, *curves) -> float:
    """Room for the curves and the well-measured bins."""
    well = tab[tab.exposure >= WELL_MEASURED_STEPS]
    top = max([float(np.nanmax(c)) for c in curves] + ([float(well.ci_hi.max())] if len(well) else []))
    return 1.15 * top if top > 0 else 1e-3


def _rates_panel(ax, tab: pd.DataFrame, x: np.ndarray, ours: np.ndarray, authors: np.ndarray) -> None:
    m = tab.exposure > 0
    ax.errorbar(tab.x_mean[m], tab.rate[m], yerr=[tab.rate[m] - tab.ci_lo[m], tab.ci_hi[m] - tab.rate[m]],
                fmt="ko", ms=4, capsize=2, label="data (binned, 95 % CI)")
    ax.plot(x, ours, "C0-", lw=2, label="ours (ML fit)")
    ax.plot(x, authors, "C3--", lw=1.5, label="authors' coefficients")
    ax.set_ylim(0, _y_top(tab, ours, authors))
    ax.grid(alpha=0.3)


def fit_figure(cal: lc.Calibration, paper: LaneChangeParams, min_events: int):
    """Top: binned cut-in rates (below and above our breakpoint) and cut-out rates with our fits and the
    authors' curves; bottom: the gap ratio at cut-ins, the breakpoint's likelihood profile, the exposure with
    the events. Returns the figure and the binned rates by panel."""
    b = cal.cut_in.breakpoint
    xh, xv = cal.exposure_gap, cal.exposure_v_lead
    events = cal.events
    ins, outs = events[events.kind == "in"], events[events.kind == "out"]
    tables = {}
    with plots.paper_style():
        fig, axes = plt.subplots(2, 3, figsize=(plots.DOUBLE_COLUMN, 6.0))
        for ax, (label, e_mask, x_mask, fit) in zip(axes[0, :2], [
                (f"v_lead <= {b:g} m/s", ins.v_lead_before <= b, xv <= b, cal.cut_in.low),
                (f"v_lead > {b:g} m/s", ins.v_lead_before > b, xv > b, cal.cut_in.high)], strict=True):
            tab = lc.bin_rates(ins.gap_before[e_mask], xh[x_mask], lc.DEFAULT_H_EDGES)
            tables[f"cut_in {label}"] = tab
            _rates_panel(ax, tab, H_GRID, fit(H_GRID), _paper_cut_in_mix(H_GRID, xv[x_mask], paper))
            ax.set_title(f"cut-in, {label.replace('<=', '≤')}\n{int(e_mask.sum())} events, {int(x_mask.sum()):,} steps")
            ax.set_xlabel("space gap to the leader (m)")
            ax.set_ylabel("cut-in probability\nper 0.1 s step (–)")
        ax = axes[0, 2]
        tab = lc.bin_rates(outs.v_lead_before, xv, lc.DEFAULT_V_EDGES)
        tables["cut_out"] = tab
        _rates_panel(ax, tab, V_GRID, cal.cut_out(V_GRID), p_cut_out(V_GRID, paper))
        ax.set_title(f"cut-out\n{len(outs)} events, {xv.size:,} steps")
        ax.set_xlabel("leader speed (m/s)")
        ax.set_ylabel("cut-out probability\nper 0.1 s step (–)")
        fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncol=3, frameon=False)

        ax = axes[1, 0]
        r = np.clip(ins.ratio.to_numpy(), 0, 1)
        ax.hist(r, bins=np.linspace(0, 1, 21), density=True, color="0.7", edgecolor="k",
                label=f"data ({r.size} cut-ins)")
        u = np.linspace(0, 1, 201)
        for mean, std, style, name in [(cal.gap_ratio.mean, cal.gap_ratio.std, "C0-", "ours"),
                                       (paper.ratio_mean, paper.ratio_std, "C3--", "authors'")]:
            ax.plot(u, np.exp(-0.5 * ((u - mean) / std) ** 2) / (std * np.sqrt(2 * np.pi)), style, lw=2,
                    label=f"{name}: N({mean:.2f}, {std:.2f})")
        ax.set_xlabel("gap ratio at a cut-in:\nnew gap / old gap (–)")
        ax.set_ylabel("density (–)")
        ax.set_title("gap ratio of the ego at a cut-in\n(normal, clipped to [0, 1])")
        ax.legend(loc="upper left", frameon=False)
        ax.grid(alpha=0.3)

        ax = axes[1, 1]
        scan = cal.cut_in.scan
        ax.plot(scan.breakpoint, scan.loglik - np.nanmax(scan.loglik), "C0o-", label="in sample")
        if "cv_loglik" in scan:
            ax.plot(scan.breakpoint, scan.cv_loglik - np.nanmax(scan.cv_loglik), "C2s-",
                    label=f"held out ({lc.CV_FOLDS} folds)")
        ax.axvline(b, color="k", ls=":", label=f"chosen ({cal.cut_in.method}): {b:g} m/s")
        ax.axvline(paper.in_breaks[0], color="C3", ls="--", label=f"authors': {paper.in_breaks[0]:g} m/s")
        ax.set_xlabel("candidate breakpoint:\nleader speed (m/s)")
        ax.set_ylabel("log-likelihood − its max (–)")
        ax.set_title(f"cut-in breakpoint profile\n(each piece ≥ {min_events} events)")
        ax.legend(loc="lower center")
        ax.grid(alpha=0.3)

        ax = axes[1, 2]
        hist = ax.hist2d(xh, xv, bins=[np.arange(0, 141, 5), np.arange(0, 41, 1)], cmap="Greys", cmin=1)
        ax.plot(ins.gap_before, ins.v_lead_before, "C0^", ms=4, label="cut-in")
        ax.plot(outs.gap_before, outs.v_lead_before, "C1v", ms=4, label="cut-out")
        ax.axhline(b, color="C0", ls=":")
        fig.colorbar(hist[3], ax=ax, label="exposure (steps per cell)")
        ax.set_xlabel("space gap to the leader (m)")
        ax.set_ylabel("leader speed (m/s)")
        ax.set_title("exposure (0.1 s steps)\nand lane changes")
        ax.legend(loc="lower right", frameon=False)
        fig.suptitle(f"Lane-change model: I-24 radar ({cal.direction} drives, {len(cal.drives_used)} drives) "
                     "vs the authors'")
    return fig, tables
