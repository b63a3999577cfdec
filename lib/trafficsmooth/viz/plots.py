"""Figure helpers behind the notebooks: the paper's figures, at IEEE column widths, every axis with units.

Sizes follow the IEEE conference template: :data:`SINGLE_COLUMN` (3.5 in) for ``figure`` and
:data:`DOUBLE_COLUMN` (7.2 in) for ``figure*``; fonts are 8 pt (tick labels 7 pt would be too small once
printed, so every text is at least :data:`FONT_SIZE`). Use :func:`paper_style` around figure creation::

    with plots.paper_style():
        fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 2.2))
        plots.gap_plot(ax, t, gap, h_min, h_max)

The helpers draw into axes they are given and return what a caller may want (a colorbar mappable, the
lines), so that the notebooks only arrange panels and save with :func:`trafficsmooth.common.outputs.save_figure`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.ticker import MaxNLocator

if TYPE_CHECKING:
    import pandas as pd

SINGLE_COLUMN = 3.5
"""Width of one IEEE column (in)."""
DOUBLE_COLUMN = 7.2
"""Width of the two IEEE columns, for ``figure*`` (in)."""
FONT_SIZE = 8
"""Smallest font size used anywhere (pt)."""

LEADER_COLOR = "tab:red"
FIRST_AV_COLOR = "tab:blue"
LAST_AV_COLOR = "tab:green"
H_MAX_COLOR = "tab:orange"
H_MIN_COLOR = "tab:green"
WARMUP_COLOR = "0.85"

SPEED_VMAX = 35.0
"""Top of the speed colour scale (m/s): the AVs' speed limit."""

SPEED_CMAP = LinearSegmentedColormap.from_list(
    "trafficsmooth_speed",
    [(0.0, "black"), (0.2, "#7f0000"), (0.4, "red"), (0.65, "gold"), (0.85, "#7ad151"), (1.0, "#00b300")],
)
"""Speed colours of the time-space diagrams: black and red in waves, bright green in free flow (Fig. 4)."""


def paper_style() -> contextlib.AbstractContextManager:
    """A ``matplotlib.rc_context`` with the paper's sizes: 8 pt fonts, thin lines, tight PDF fonts."""
    return mpl.rc_context({
        "font.size": FONT_SIZE,
        "axes.titlesize": FONT_SIZE,
        "axes.labelsize": FONT_SIZE,
        "xtick.labelsize": FONT_SIZE,
        "ytick.labelsize": FONT_SIZE,
        "legend.fontsize": FONT_SIZE,
        "legend.title_fontsize": FONT_SIZE,
        "figure.titlesize": FONT_SIZE + 1,
        "lines.linewidth": 1.0,
        "axes.linewidth": 0.6,
        "xtick.major.width": 0.6,
        "ytick.major.width": 0.6,
        "grid.linewidth": 0.4,
        "grid.alpha": 0.5,
        "legend.frameon": True,
        "legend.framealpha": 0.9,
        "legend.borderpad": 0.3,
        "legend.handlelength": 1.6,
        "pdf.fonttype": 42,
        "ps.fonttype": 42,
        "savefig.dpi": 300,
        "figure.dpi": 120,
        "figure.constrained_layout.use": True,
    })


# --------------------------------------------------------------------------------------------------------------
# Time-space diagram (Fig. 4)


def _segments(t: np.ndarray, x: np.ndarray, v: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (n, 2, 2) of every vehicle column of x (time along axis 0) and their speed colours."""
    idx = np.arange(0, len(t), stride)
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    tt, xx, vv = t[idx], x[idx], v[idx]
    start = np.stack([np.broadcast_to(tt[:-1, None], xx[:-1].shape), xx[:-1]], axis=-1)
    end = np.stack([np.broadcast_to(tt[1:, None], xx[1:].shape), xx[1:]], axis=-1)
    segs = np.stack([start, end], axis=-2).reshape(-1, 2, 2)
    colour = vv[:-1].reshape(-1)
    ok = np.isfinite(segs).all(axis=(1, 2)) & np.isfinite(colour)
    return segs[ok], colour[ok]


THROUGHPUT_NA_NOTE = "n/a: not every vehicle reached that position before the run ended (no throughput)"
"""Footnote for the "n/a" throughput labels of :func:`time_space`."""


def time_space(ax, t: np.ndarray, x: np.ndarray, v: np.ndarray, *, throughput: Mapping[float, float] | None = None,
               throughput_ref: Mapping[float, float] | None = None, warmup_end: float | None = 0.0,
               vmax: float = SPEED_VMAX, max_segments: int = 150_000, linewidth: float = 0.35, km: bool = True,
               warmup_label: bool = True):
    """Time-space diagram: each vehicle's position over time, coloured by its speed.

    Args:
        ax: matplotlib axes.
        t: times (s), (n_steps + 1,).
        x, v: positions (m) and speeds (m/s) by vehicle, (n_steps + 1, n_vehicles), NaN while absent
            (:func:`trafficsmooth.evaluation.metrics.by_vehicle` gives them).
        throughput: position (m) -> vehicles per hour; each is drawn as a dashed horizontal line with its
            value written in the right margin ("n/a" where it is NaN: see :data:`THROUGHPUT_NA_NOTE`).
        throughput_ref: the same for a reference run (e.g. all IDM); each label then also gives the change
            from it (%).
        warmup_end: positions below it (m) are shaded as the warm-up, where the AVs drive as humans and
            nothing is scored; ``None`` draws no shading.
        vmax: top of the speed colour scale (m/s).
        max_segments: the time axis is subsampled so that at most this many segments are drawn.
        km: positions in km (else m).

    Returns the ``LineCollection`` (use it for the colorbar, see :func:`speed_colorbar`).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    scale = 1e-3 if km else 1.0
    n_cells = max(int(np.isfinite(x).sum()), 1)
    stride = max(1, int(np.ceil(n_cells / max_segments)))
    segs, colour = _segments(t, x * scale, v, stride)
    # matplotlib takes the (n, 2, 2) array as it is; its annotation names only a sequence of (2, 2) arrays
    lc = LineCollection(segs, cmap=SPEED_CMAP, norm=Normalize(0.0, vmax),  # type: ignore[arg-type]
                        linewidths=linewidth, rasterized=True, zorder=2)
    lc.set_array(colour)
    ax.add_collection(lc)
    finite = x[np.isfinite(x)] * scale
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    pad = 0.02 * (hi - lo if hi > lo else 1.0)
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_ylim(lo - pad, hi + pad)
    unit = "km" if km else "m"
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(f"Position ({unit})")
    if warmup_end is not None and lo < warmup_end * scale:
        # grey below the lines, and a veil over them: the warm-up part reads as greyed out
        ax.axhspan(lo - pad, warmup_end * scale, color=WARMUP_COLOR, alpha=0.45, lw=0, zorder=0)
        ax.axhspan(lo - pad, warmup_end * scale, color="white", alpha=0.4, lw=0, zorder=2.5)
        ax.axhline(warmup_end * scale, color="0.3", lw=0.6, zorder=3)
        if warmup_label:
            ax.text(0.01, 0.015, "warm-up: position < 0, AVs drive as IDM", transform=ax.transAxes,
                    ha="left", va="bottom", fontsize=FONT_SIZE, color="0.15", zorder=4,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    if throughput:
        for pos, q in throughput.items():
            y = float(pos) * scale
            if not lo - pad <= y <= hi + pad:
                continue
            ax.axhline(y, color="0.15", lw=0.7, ls=(0, (4, 2)), zorder=3)
            label = f"{q:,.0f} veh/h" if np.isfinite(q) else "n/a"
            ref = (throughput_ref or {}).get(pos, np.nan)
            if throughput_ref is not None:
                label += f"\n{100 * (q / ref - 1):+.1f} %" if np.isfinite(q) and np.isfinite(ref) and ref > 0 else "\n"
            ax.text(1.01, y, label, transform=ax.get_yaxis_transform(), ha="left", va="center",
                    fontsize=FONT_SIZE - 1, color="0.1", zorder=4, clip_on=False, linespacing=1.0)
    return lc


def speed_colorbar(fig, mappable, ax, label: str = "Speed (m/s)", **kwargs):
    """A colorbar for :func:`time_space` with its unit."""
    cb = fig.colorbar(mappable, ax=ax, **kwargs)
    cb.set_label(label)
    return cb


# --------------------------------------------------------------------------------------------------------------
# AV speeds (Fig. 2) and gap (Fig. 5)


def av_alphas(n_avs: int, last: float = 0.25) -> np.ndarray:
    """Opacity of AVs 1..n: 1 for the first, decreasing linearly to ``last`` for the one before the last;
    the last AV (drawn green) is opaque again."""
    if n_avs <= 2:
        return np.ones(n_avs)
    return np.concatenate([np.linspace(1.0, last, n_avs - 1), [1.0]])


def av_speeds(ax, t: np.ndarray, v_leader: np.ndarray, v_avs: np.ndarray, controlled: np.ndarray | None = None):
    """Leader (red) and AV speeds: the first AV blue, the next ones blue with decreasing opacity, the last green.

    Args:
        t: times (s), (n,).
        v_leader: the trajectory leader's speed (m/s), (n,).
        v_avs: AV speeds (m/s), (n, n_avs), platoon order.
        controlled: (n, n_avs) bool, True where the AV is controlled (position >= 0); the warm-up part of
            each AV's curve is drawn dotted. ``None``: all solid.
    """
    v_avs = np.atleast_2d(np.asarray(v_avs, dtype=float).T).T
    n_avs = v_avs.shape[1]
    alphas = av_alphas(n_avs)
    ax.plot(t, v_leader, color=LEADER_COLOR, lw=1.0, label="trajectory leader", zorder=5)
    for j in range(n_avs):
        colour = LAST_AV_COLOR if (j == n_avs - 1 and n_avs > 1) else FIRST_AV_COLOR
        if j == 0:
            label = "AV 1 (first)"
        elif j == n_avs - 1:
            label = f"AV {n_avs} (last)"
        else:
            label = None
        z = 4 if j in (0, n_avs - 1) else 3
        v = v_avs[:, j]
        if controlled is None:
            ax.plot(t, v, color=colour, alpha=alphas[j], lw=0.9, label=label, zorder=z)
        else:
            on = np.asarray(controlled[:, j], dtype=bool)
            ax.plot(t, np.where(on, v, np.nan), color=colour, alpha=alphas[j], lw=0.9, label=label, zorder=z)
            ax.plot(t, np.where(on, np.nan, v), color=colour, alpha=alphas[j], lw=0.6, ls=":", zorder=z - 1)
        if j == 1 and n_avs > 2:
            # one legend entry for the fading middle AVs, drawn at their middle opacity
            middle = f"AVs 2–{n_avs - 1} (fading)" if n_avs > 3 else "AV 2"
            ax.plot([], [], color=FIRST_AV_COLOR, alpha=float(np.mean(alphas[1:-1])), lw=0.9, label=middle)
    if controlled is not None and not np.all(controlled):
        ax.plot([], [], color="0.3", lw=0.6, ls=":", label="warm-up (drives as IDM)")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Speed (m/s)")
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_ylim(bottom=0)
    ax.grid(True)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def gap_plot(ax, t: np.ndarray, gap: np.ndarray, h_min: np.ndarray, h_max: np.ndarray,
             warmup: np.ndarray | None = None, label: str = "space gap $h$ of the AV"):
    """Space gap of an AV (blue) with the gap-closing threshold h_max (orange) and failsafe h_min (green).

    ``h_min`` = 6 v_diff may be negative (when the leader is much faster): the axis goes below 0 m to show
    it, and the band [h_min, h_max] in which the policy's own action applies is shaded.
    ``warmup``: (n,) bool, True while the AV drives as a human; that time is shaded grey.
    """
    ax.fill_between(t, h_min, h_max, color=H_MAX_COLOR, alpha=0.08, lw=0, zorder=1,
                    label="policy acts (between the thresholds)")
    ax.plot(t, gap, color=FIRST_AV_COLOR, lw=1.0, label=label, zorder=4)
    ax.plot(t, h_max, color=H_MAX_COLOR, lw=0.9, label=r"$h^\mathrm{max}$ (gap-closing)")
    ax.plot(t, h_min, color=H_MIN_COLOR, lw=0.9, label=r"$h^\mathrm{min}$ (failsafe)")
    ax.axhline(0.0, color="0.4", lw=0.6, zorder=2)
    if warmup is not None and np.any(warmup):
        w = np.asarray(warmup, dtype=bool)
        edges = np.diff(np.concatenate([[0], w.astype(int), [0]]))
        for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            ax.axvspan(t[s], t[min(int(e), len(t) - 1)], color=WARMUP_COLOR, alpha=0.6, lw=0, zorder=0)
        if w.mean() >= 0.01:  # a warm-up of a second or two is not visible: no legend entry for it
            ax.fill_between([], [], color=WARMUP_COLOR, alpha=0.6, label="warm-up (drives as IDM)")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Space gap (m)")
    ax.set_xlim(float(t[0]), float(t[-1]))
    top = np.nanmax(np.concatenate([np.asarray(gap, float), np.asarray(h_max, float)]))
    low = np.nanmin(np.asarray(h_min, float)) if np.isfinite(np.asarray(h_min, float)).any() else 0.0
    span = top if np.isfinite(top) and top > 0 else 1.0
    # below 0 m by at least 4 % of the range, so that an h_min at or just below 0 is seen, not cut by the axis;
    # at most half the range, so that a very negative h_min does not squeeze the gap
    bottom = min(-0.04 * span, max(low * 1.05, -0.5 * span))
    ax.set_ylim(bottom, 1.05 * top if np.isfinite(top) and top > 0 else None)
    ax.grid(True)
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False, columnspacing=0.8,
                     handlelength=1.5, fontsize=FONT_SIZE - 1)


# --------------------------------------------------------------------------------------------------------------
# Data (Fig. 3)


def drive_panels(axes, drives: Sequence, labels: Sequence[str], vmax: float | None = None) -> None:
    """Speed over time of each drive in its own panel, the panel's label (e.g. its index) in a corner.

    ``axes`` is a 2-D array of axes with at least ``len(drives)`` cells (extra cells are hidden); all panels
    get the time range of the longest drive and the same speed range, and only the outer ones axis labels.
    """
    flat = np.asarray(axes).reshape(-1)
    top = vmax or 1.05 * max(float(np.max(d.v)) for d in drives)
    longest = max(d.duration for d in drives)  # one time scale for all panels (they may share the x axis)
    for ax, d, lab in zip(flat, drives, labels, strict=False):
        ax.plot(d.t, d.v, color="tab:blue", lw=0.7)
        ax.set_xlim(0, longest)
        ax.set_ylim(0, top)
        ax.grid(True)
        ax.text(0.03, 0.06, lab, transform=ax.transAxes, ha="left", va="bottom", fontweight="bold",
                fontsize=FONT_SIZE + 1, bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", lw=0.5))
    for ax in flat[len(drives):]:
        ax.set_visible(False)
    grid = np.asarray(axes)
    if grid.ndim == 1:
        grid = grid[:, None]
    n_rows, n_cols = grid.shape
    for i in range(n_rows):
        for j in range(n_cols):
            k = i * n_cols + j
            if k >= len(drives):
                continue
            ax = grid[i, j]
            below = (i + 1) * n_cols + j
            if below >= len(drives):
                ax.set_xlabel("Time (s)")
            if j == 0:
                ax.set_ylabel("Speed (m/s)")


# --------------------------------------------------------------------------------------------------------------
# Training curves


TRAINING_PANELS = (
    ("reward_per_step", "Reward per step (–)"),
    ("penalty_energy", "Energy penalty $c_1 \\bar E$ (–)"),
    ("penalty_accel", "Acceleration penalty $c_2 a^2$ (–)"),
    ("penalty_gap_band", "Gap-band penalty $c_3 \\mathbb{1}$ (–)"),
    ("penalty_time_gap", "Time-gap penalty $c_4 h/v$ (–)"),
    ("episode_mpg", "Episode MPG of AV + 24 (mi/gal)"),
)
"""Columns of ``progress.csv`` drawn by :func:`training_curves`, with their axis labels."""


def training_curves(axes, progress: Mapping[str, pd.DataFrame], smooth: int | None = None) -> None:
    """One line per run (label -> ``progress.csv`` DataFrame) in each panel of :data:`TRAINING_PANELS`.

    The raw values are drawn faintly, a centred rolling mean over ``smooth`` iterations on top (default:
    1/50 of the run, at least 1).
    """
    flat = np.asarray(axes).reshape(-1)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (col, label) in zip(flat, TRAINING_PANELS, strict=False):
        for i, (name, df) in enumerate(progress.items()):
            if col not in df:
                continue
            it, y = df["iteration"].to_numpy(), df[col].to_numpy(dtype=float)
            window = smooth or max(1, len(y) // 50)
            c = colours[i % len(colours)]
            if window > 1:
                ax.plot(it, y, color=c, alpha=0.25, lw=0.5)
                y = df[col].rolling(window, center=True, min_periods=1).mean().to_numpy()
            ax.plot(it, y, color=c, lw=1.0, label=name, marker="o" if len(y) < 10 else None, ms=2.5)
        ax.set_ylabel(label)
        ax.grid(True)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5, integer=True))
    grid = np.asarray(axes)
    bottom = grid[-1] if grid.ndim == 2 else grid
    for ax in np.asarray(bottom).reshape(-1):
        ax.set_xlabel("PPO iteration")
    for ax in flat[len(TRAINING_PANELS):]:
        ax.set_visible(False)
    flat[0].legend(loc="best")


# --------------------------------------------------------------------------------------------------------------
# Models: fuel map, IDM string stability


def fuel_map(ax, fuel, v_max: float = 35.0, a_range: tuple[float, float] = (-3.5, 3.0),
             feasible: Mapping[str, float] | None = None, av_bounds: tuple[float, float] | None = (-3.0, 1.5),
             n: int = 300):
    """Fuel rate (gal/h) over speed x acceleration as a filled contour map, with the feasible-acceleration curve
    ``a_max(v) = b1 exp(-b2 v) + b3`` (``feasible`` = {"b1", "b2", "b3"}; the region above it is hatched) and
    the AV's action bounds as dashed lines. The colour scale ends at the largest feasible rate (higher rates,
    only reached above the limit, share the top colour). Returns the contour set (for the colorbar)."""
    v = np.linspace(0.0, v_max, n)
    a = np.linspace(a_range[0], a_range[1], n)
    vv, aa = np.meshgrid(v, a)
    rate = fuel.gallons_per_hour(vv, aa)
    amax = None
    if feasible is not None:
        amax = feasible["b1"] * np.exp(-feasible["b2"] * v) + feasible["b3"]
        top = float(rate[aa <= amax[None, :]].max())
    else:
        top = float(rate.max())
    levels = np.asarray(MaxNLocator(nbins=12).tick_values(0.0, top))  # an array already; annotated as a sequence
    levels = levels[levels <= top + 1e-9]
    if levels[-1] < top:
        levels = np.append(levels, levels[-1] + (levels[1] - levels[0]))
    cs = ax.contourf(vv, aa, rate, levels=levels, cmap="viridis", extend="max")
    lines = ax.contour(vv, aa, rate, levels=levels[2::2], colors="white", linewidths=0.4, alpha=0.8)
    ax.clabel(lines, fmt="%g", fontsize=FONT_SIZE, inline_spacing=2)
    if amax is not None:
        ax.plot(v, amax, color="white", lw=1.8)
        ax.plot(v, amax, color="black", lw=0.9, label=r"feasible limit $a_\max(v)$")
        ax.fill_between(v, amax, a_range[1], facecolor="white", alpha=0.6, hatch="////", edgecolor="0.45",
                        lw=0, label="infeasible")
    if av_bounds is not None:
        for b in av_bounds:
            ax.axhline(b, color="tab:red", lw=0.8, ls="--")
        ax.plot([], [], color="tab:red", lw=0.8, ls="--", label="AV action bounds")
    ax.set_xlim(0, v_max)
    ax.set_ylim(*a_range)
    ax.set_xlabel("Speed (m/s)")
    ax.set_ylabel("Acceleration (m/s$^2$)")
    ax.legend(loc="lower right")  # over the braking region, where the rate is the constant idle floor
    return cs


def _stability_curves(ax, x: np.ndarray, curves: Mapping[str, np.ndarray], boundaries: Mapping[str, float],
                      label) -> None:
    """The shared part of the string-stability plots: stable/unstable shading, the zero line, and each curve
    with its boundary (a marker on the zero line and a dotted line) where it has a finite one; ``label(name,
    boundary)`` names each curve."""
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ax.axhspan(0.0, 1e3, color="tab:green", alpha=0.07, lw=0)
    ax.axhspan(-1e3, 0.0, color="tab:red", alpha=0.07, lw=0)
    ax.axhline(0.0, color="black", lw=0.7)
    for i, (name, y) in enumerate(curves.items()):
        c = colours[i % len(colours)]
        b = boundaries.get(name)
        ax.plot(x, y, color=c, lw=1.1, label=label(name, b))
        if b is not None and np.isfinite(b):
            ax.axvline(b, color=c, lw=0.7, ls=":")
            ax.plot([b], [0.0], marker="o", color=c, ms=4, zorder=5)


def _stability_axes(ax, x: np.ndarray, curves: Mapping[str, np.ndarray], xlabel: str, linthresh: float):
    """Symmetric-log y axis around the curves, labels, the stable/unstable notes and the legend below."""
    lo = min(float(np.nanmin(y)) for y in curves.values())
    hi = max(float(np.nanmax(y)) for y in curves.values())
    ax.set_yscale("symlog", linthresh=linthresh)
    ax.set_ylim(1.5 * lo if lo < 0 else -linthresh, 1.5 * hi if hi > 0 else linthresh)
    ax.set_xlim(float(x[0]), float(x[-1]))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$f_v^2 - 2 f_v f_{\Delta v} - 2 f_s$ (s$^{-2}$)")
    box = dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8)
    ax.text(0.02, 0.96, "> 0: string-stable", transform=ax.transAxes, ha="left", va="top", bbox=box)
    ax.text(0.98, 0.04, "< 0: string-unstable", transform=ax.transAxes, ha="right", va="bottom", bbox=box)
    ax.grid(True, which="major")
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=1, frameon=False)


def string_stability_plot(ax, v: np.ndarray, curves: Mapping[str, np.ndarray], boundaries: Mapping[str, float],
                          claimed: float | None = 18.0, linthresh: float = 1e-3):
    """The linear string-stability criterion ``f_v^2 - 2 f_v f_dv - 2 f_s`` (s^-2) over speed for several IDM
    sets (name -> values), a zero line, each set's boundary (a marker on the zero line and a dotted line) and
    the paper's claimed boundary ``claimed`` (m/s). Symmetric-log y axis (``linthresh`` in s^-2); the legend
    goes below the axes."""
    _stability_curves(ax, v, curves, boundaries, lambda name, b: f"IDM '{name}'" + (
        f": unstable below {b:.1f} m/s" if b is not None and np.isfinite(b) else ""))
    if claimed is not None:
        ax.axvline(claimed, color="0.3", lw=0.9, ls="--", label=f"paper's claim: unstable below {claimed:g} m/s")
    return _stability_axes(ax, v, curves, "Equilibrium speed (m/s)", linthresh)


def acc_stability_plot(ax, t: np.ndarray, curves: Mapping[str, np.ndarray], boundaries: Mapping[str, float],
                       settings: Sequence[float], linthresh: float = 1e-2):
    """The linear string-stability criterion (s^-2) of the ACC's gap laws (name -> values) over the time gap
    ``t`` (s), each law's boundary (a marker on the zero line and a dotted line) and the ACC's gap settings
    ``settings`` (s, dashed). Symmetric-log y axis; the legend goes below the axes."""
    _stability_curves(ax, t, curves, boundaries, lambda name, b: f"{name}: stable from {b:.2f} s")
    for k, g in enumerate(settings):
        ax.axvline(g, color="0.3", lw=0.9, ls="--", label="the ACC's gap settings" if k == 0 else None)
    return _stability_axes(ax, t, curves, "Time gap $t_h$ (s)", linthresh)


@contextlib.contextmanager
def figure(width: float = SINGLE_COLUMN, height: float = 2.2, nrows: int = 1, ncols: int = 1,
           **kwargs) -> Iterator[tuple]:
    """``plt.subplots`` inside :func:`paper_style`; yields (fig, axes)."""
    with paper_style():
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), **kwargs)
        yield fig, axes
