"""Figures of the multi-agent comparison (issue 23, :mod:`trafficsmooth.studies.multiagent_comparison`): the gains
per cell and variant as dots, the smoothing per AV over seeds, and the gain against penetration."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..studies.multiagent_comparison import VARIANTS
from . import comparison_plots
from .comparison_plots import Style

VARIANT_STYLES = {
    "single_agent": Style(VARIANTS["single_agent"], "tab:purple", "X"),
    "multi_sub_platoon": Style(VARIANTS["multi_sub_platoon"], "tab:blue", "o"),
    "multi_whole_platoon": Style(VARIANTS["multi_whole_platoon"], "tab:green", "D"),
    "multi_long_horizon": Style(VARIANTS["multi_long_horizon"], "tab:olive", "s"),
    "multi_chained": Style(VARIANTS["multi_chained"], "tab:red", "P"),
}
"""One look per variant of :data:`~trafficsmooth.studies.multiagent_comparison.VARIANTS`."""


def variant_dots(ax, cells: Sequence[str], values: Mapping[str, Sequence[Sequence[float]]],
                 means: Mapping[str, Sequence[float]]) -> None:
    """The dots per cell and variant (:func:`~trafficsmooth.viz.comparison_plots.entry_dots`)."""
    comparison_plots.entry_dots(ax, cells, values, means, VARIANT_STYLES)


def per_av_curves(ax, smoothing: pd.DataFrame, metric: str, ylabel: str) -> None:
    """``metric`` of every AV per variant, mean over seeds with a +- std band
    (:func:`~trafficsmooth.viz.comparison_plots.per_av_curves`)."""
    comparison_plots.per_av_curves(ax, smoothing, metric, ylabel, VARIANT_STYLES, "variant")


def penetration_curves(ax, penetration: pd.DataFrame) -> None:
    """The MPG gain (mean over drives, +- std over seeds) against the penetration (%, log axis) per variant, from
    :func:`trafficsmooth.studies.multiagent_comparison.penetration_table`; the trained penetrations (4 %, 10 %)
    shaded."""
    for name, style in VARIANT_STYLES.items():
        sub = penetration[penetration["variant"] == name].sort_values("penetration_pct")
        if sub.empty:
            continue
        x, y, s = sub["penetration_pct"], sub["mean_pct"], np.nan_to_num(sub["std_pct"].to_numpy(dtype=float))
        ax.errorbar(x, y, yerr=s, marker=style.marker, ms=3.5, lw=0.9, capsize=2, color=style.color,
                    label=style.label)
    for p in (4.0, 10.0):
        ax.axvspan(p * 0.93, p / 0.93, color="0.9", lw=0, zorder=0)
    ax.set_xscale("log")
    ticks = sorted(set(penetration["penetration_pct"].round(1)))
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("AV penetration (%; shaded: trained on)")
    ax.set_ylabel("MPG gain over all IDM (%)")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.grid(True)
