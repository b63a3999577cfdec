"""Figures of a side-by-side comparison (:class:`trafficsmooth.studies.comparison.Comparison`): the gains per
Table I cell and entry as dots, and a per-AV measure per entry. An entry's look is a :class:`Style`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from .plots import LEADER_COLOR


class Style(NamedTuple):
    """How one entry is drawn: legend label, colour, marker."""

    label: str
    color: str
    marker: str


def entry_dots(ax, cells: Sequence[str], values: Mapping[str, Sequence[Sequence[float]]],
               means: Mapping[str, Sequence[float]], styles: Mapping[str, Style]) -> None:
    """Per cell (x), each entry at its own offset: its runs (one per seed) as small dots and their mean as a larger
    marker. ``values[name][i]`` are the gains (%) of entry ``name`` in cell ``i``, ``means`` their means (from
    :meth:`~trafficsmooth.studies.comparison.Comparison.dot_data`); entries in the order of ``styles``."""
    names = [n for n in styles if n in values]
    width = 0.8 / max(len(names), 1)
    for j, name in enumerate(names):
        style = styles[name]
        offset = (j - (len(names) - 1) / 2) * width
        for i, runs in enumerate(values[name]):
            v = np.asarray(runs, dtype=float)
            if v.size > 1:
                ax.plot(np.full(v.size, i + offset), v, ".", ms=2, color=style.color, alpha=0.5)
        ax.plot(np.arange(len(cells)) + offset, means[name], style.marker, ms=3.5, color=style.color,
                label=style.label, ls="none")
    for i in range(1, len(cells)):
        ax.axvline(i - 0.5, color="0.85", lw=0.5)
    ax.set_xticks(np.arange(len(cells)), cells, rotation=90)
    ax.set_xlim(-0.5, len(cells) - 0.5)
    ax.set_ylabel("MPG gain over all IDM (%)")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.grid(True, axis="y")


def per_av_curves(ax, smoothing: pd.DataFrame, metric: str, ylabel: str, styles: Mapping[str, Style],
                  column: str = "controller") -> None:
    """``metric`` of every AV (x: AV number, 1 = the first behind the leader) per entry (``column``), from
    :meth:`~trafficsmooth.studies.comparison.Comparison.per_av_smoothing`: the mean over the entry's runs as a
    line and, with several runs, +- one std over them as a band; the leader's value as a dashed line (of the
    first run; the leader drives the same in every run)."""
    avs = smoothing[smoothing["kind"] == "av"]
    for name in [n for n in styles if n in set(avs[column])]:
        style = styles[name]
        stats = avs[avs[column] == name].groupby("av_number")[metric].agg(["mean", "std", "count"])
        ax.plot(stats.index, stats["mean"], marker=style.marker, ms=3, lw=0.9, color=style.color,
                label=style.label + (f" ({int(stats['count'].max())} seeds)" if stats["count"].max() > 1 else ""))
        if stats["count"].max() > 1:
            ax.fill_between(stats.index, stats["mean"] - stats["std"], stats["mean"] + stats["std"],
                            color=style.color, alpha=0.15, lw=0)
    leader = smoothing[smoothing["kind"] == "leader"][metric]
    if len(leader) and np.isfinite(leader.iloc[0]):
        ax.axhline(float(leader.iloc[0]), color=LEADER_COLOR, lw=0.8, ls="--", label="trajectory leader")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("AV number (1 = first behind the leader)")
    ax.set_ylabel(ylabel)
    ax.grid(True)
