"""Figure helpers of the studies beyond the paper's figures: the smoothing profile along the platoon, Table I's
dot plot, the controllers' bars, the penetration and threshold trade-offs, the generalisation scatter. Drawn in
:func:`trafficsmooth.viz.plots.paper_style` at the IEEE column widths of :mod:`trafficsmooth.viz.plots`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from .plots import FONT_SIZE, LEADER_COLOR

SMOOTHING_LABELS = {
    "speed_std_m_s": "Speed std (m/s)",
    "accel_rms_m_s2": "Accel. RMS (m/s$^2$)",
    "wave_std_m_s": "Wave std (m/s)",
    "wave_std_lagged_m_s": "Wave std, lagged window (m/s)",
    "speed_std_lagged_m_s": "Speed std, lagged window (m/s)",
}
"""Axis labels of the smoothing metrics of :mod:`trafficsmooth.studies.fidelity`."""
CONTROLLER_STYLES = {"all IDM": dict(color="0.35", lw=0.9), "4 %": dict(color="tab:blue", lw=0.9),
                     "10 %": dict(color="tab:orange", lw=0.9)}


def smoothing_profile(ax, profiles: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                      av_slots: Mapping[str, np.ndarray] | None = None, metric: str = "wave_std_m_s",
                      legend: bool = True):
    """A smoothing metric against platoon position (slot 0 = trajectory leader), one curve per run kind.

    ``profiles`` maps a label ("all IDM", "4 %", "10 %") to (slot, mean over seeds, std over seeds), each (n,);
    a band shows ± 1 std. ``av_slots`` maps a label to the slots of its AVs, marked with dots on its curve.
    """
    for label, (slot, mean, std) in profiles.items():
        style = CONTROLLER_STYLES.get(label, dict(lw=0.9))
        ax.plot(slot, mean, label=label, **style)
        if std is not None and np.isfinite(std).any():
            ax.fill_between(slot, mean - std, mean + std, color=style.get("color"), alpha=0.2, lw=0)
        if av_slots is not None and label in av_slots:
            on = np.isin(slot, av_slots[label])
            ax.plot(slot[on], mean[on], "o", ms=2.5, color=style.get("color"), zorder=5)
    ax.set_xlabel("Position in the platoon (0 = leader)")
    ax.set_ylabel(SMOOTHING_LABELS.get(metric, metric))
    ax.set_ylim(bottom=0)
    ax.grid(True)
    if av_slots is not None:
        ax.plot([], [], "o", ms=2.5, color="0.3", label="AVs")  # a legend entry (here or the figure's)
    if legend:
        return ax.legend(loc="best", frameon=False)
    return None


def table1_dots(ax, cells: Sequence[str], values: Mapping[str, np.ndarray], paper: Mapping[str, float],
                title: str | None = None, show_paper_label: bool = True, dot_label: str = "seeds",
                mean_label: str = "ours, mean ± std"):
    """Table I as a dot plot: per cell (x) each seed a small dot, the mean ± std a bar, the paper a red cross.

    ``cells`` are the cell labels in order (e.g. "6 · 4% w/o LC"); ``values[cell]`` the per-seed gains (%);
    ``dot_label`` and ``mean_label`` name the dots and the bars in the legend.
    """
    x = np.arange(len(cells))
    for i, c in enumerate(cells):
        v = np.asarray(values.get(c, []), dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            ax.plot(np.full(v.size, i) + np.linspace(-0.15, 0.15, v.size), v, ".", ms=3, color="tab:blue",
                    alpha=0.6, label=dot_label if i == 0 else None)
            ax.errorbar(i, v.mean(), yerr=v.std(ddof=1) if v.size > 1 else 0.0, fmt="s", ms=3, color="tab:blue",
                        capsize=1.5, lw=0.8, label=mean_label if i == 0 else None)
        if c in paper and np.isfinite(paper[c]):
            ax.plot(i, paper[c], "x", ms=4, color=LEADER_COLOR, mew=1.0,
                    label="paper" if (i == 0 and show_paper_label) else None)
    ax.set_xticks(x, cells, rotation=90)
    ax.set_ylabel("MPG gain (%)")
    ax.axhline(0.0, color="0.5", lw=0.5)
    ax.grid(True, axis="y")
    if title:
        ax.set_title(title, loc="left")


CONTROLLER_COLORS = {"rl": "tab:blue", "fs": "tab:orange", "pi": "tab:purple", "onnx": "tab:cyan"}
CONTROLLER_LABELS = {"rl": "RL (ours)", "fs": "FollowerStopper", "pi": "PI with saturation", "onnx": "RL (ONNX)"}


def controller_bars(ax, summary, av_every: int, bound: Mapping[int, float] | None = None):
    """MPG gain per evaluation drive (x) and controller (bars, mean ± std over seeds) at one AV spacing;
    ``bound`` (drive index -> gain %) marks the physical bound of each drive with a black tick.

    ``summary`` has the columns of :func:`trafficsmooth.studies.studies.summarize_controllers`.
    """
    sub = summary[summary["av_every"] == av_every]
    drives = sorted(sub["drive_index"].unique())
    names = [c for c in CONTROLLER_COLORS if c in set(sub["controller"])]
    width = 0.8 / max(len(names), 1)
    for j, name in enumerate(names):
        rows = sub[sub["controller"] == name].set_index("drive_index").reindex(drives)
        x = np.arange(len(drives)) + (j - (len(names) - 1) / 2) * width
        err = rows["mpg_gain_pct_std"].to_numpy(dtype=float)
        ax.bar(x, rows["mpg_gain_pct_mean"], width, yerr=err if np.isfinite(err).any() else None,
               color=CONTROLLER_COLORS[name],
               label=CONTROLLER_LABELS[name], error_kw=dict(lw=0.6, capsize=1.0))
    if bound:
        for i, d in enumerate(drives):
            ax.plot([i - 0.45, i + 0.45], [bound[d]] * 2, color="black", lw=1.0,
                    label="constant-speed bound" if i == 0 else None)
    ax.set_xticks(np.arange(len(drives)), [str(d) for d in drives])
    ax.set_xlabel("Evaluation drive (1 = free flow, 6 = heaviest waves)")
    ax.set_ylabel("MPG gain (%)")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.grid(True, axis="y")


def penetration_curves(ax_gain, ax_tradeoff, runs):
    """The penetration sweep: MPG gain against penetration (log x) and MPG gain against throughput change,
    one line per controller, mean over drives (and seeds) at each penetration.

    ``runs`` has the columns of :func:`trafficsmooth.studies.studies.penetration_runs`.
    """
    mean = runs.groupby(["controller", "target_pct"], sort=True)[
        ["penetration_pct", "mpg_gain_pct", "throughput_change_pct"]].mean().reset_index()
    for name, sub in mean.groupby("controller", sort=False):
        style = dict(color=CONTROLLER_COLORS.get(name), label=CONTROLLER_LABELS.get(name, name), marker="o", ms=3,
                     lw=0.9)
        ax_gain.plot(sub["penetration_pct"], sub["mpg_gain_pct"], **style)
        ax_tradeoff.plot(sub["throughput_change_pct"], sub["mpg_gain_pct"], **style)
        for _, r in sub.iterrows() if name == "rl" else ():  # labels on the policy's curve only (legible)
            ax_tradeoff.annotate(f"{r['target_pct']:g}%", (r["throughput_change_pct"], r["mpg_gain_pct"]),
                                 textcoords="offset points", xytext=(3, 2), fontsize=FONT_SIZE - 1,
                                 color=style["color"])
    ax_gain.set_xscale("log")
    ticks = sorted(mean["target_pct"].unique())
    ax_gain.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax_gain.minorticks_off()
    ax_gain.set_xlabel("AV penetration (%)")
    ax_gain.set_ylabel("MPG gain, mean over drives (%)")
    ax_tradeoff.set_xlabel("Throughput change (%)")
    ax_tradeoff.set_ylabel("MPG gain (%)")
    for ax in (ax_gain, ax_tradeoff):
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.grid(True)
    ax_tradeoff.axvline(0.0, color="0.4", lw=0.6)
    ax_gain.legend(loc="best", frameon=False)


def threshold_tradeoff(ax, runs, paper: tuple[float, float] = (120.0, 6.0), retrained=None):
    """MPG gain against throughput change for each gap-closing threshold (g, τ), mean ± std over seeds of
    the mean over drives, one marker per threshold (the paper's in red) named in the legend. ``retrained``
    (rows of :func:`trafficsmooth.studies.studies.retrained_threshold_runs`) adds the policies trained for their
    threshold as filled squares."""
    per_seed = runs.groupby(["gap_closing_min_m", "gap_closing_time_s", "model_seed"])[
        ["mpg_gain_pct", "throughput_change_pct"]].mean()
    agg = per_seed.groupby(level=[0, 1]).agg(["mean", "std"]).reset_index()
    markers = ["v", "^", "<", ">", "D", "P", "X", "h", "*"]
    others = iter(c for c in plt.rcParams["axes.prop_cycle"].by_key()["color"] if c not in ("#d62728",))
    for k, (_, r) in enumerate(agg.iterrows()):
        g, tau = r[("gap_closing_min_m", "")], r[("gap_closing_time_s", "")]
        is_paper = (g, tau) == paper
        ax.errorbar(r[("throughput_change_pct", "mean")], r[("mpg_gain_pct", "mean")],
                    xerr=np.nan_to_num(r[("throughput_change_pct", "std")]),
                    yerr=np.nan_to_num(r[("mpg_gain_pct", "std")]), fmt="o" if is_paper else markers[k % 9],
                    ms=4, lw=0.6, capsize=1.5, mfc="none" if not is_paper else None,
                    color=LEADER_COLOR if is_paper else next(others),
                    label=f"{g:g} m, {tau:g} s" + (" (paper)" if is_paper else ""))
    if retrained is not None and len(retrained):
        points = retrained.groupby("trained_for", sort=False).agg(
            x=("throughput_change_pct", "mean"), y=("mpg_gain_pct", "mean"), g=("gap_closing_min_m", "first"),
            tau=("gap_closing_time_s", "first"))
        middle = 0.5 * (min(points["x"].min(), agg[("throughput_change_pct", "mean")].min())
                        + max(points["x"].max(), agg[("throughput_change_pct", "mean")].max()))
        level = 0.5 * (min(points["y"].min(), agg[("mpg_gain_pct", "mean")].min())
                       + max(points["y"].max(), agg[("mpg_gain_pct", "mean")].max()))
        for _, r in points.iterrows():
            ax.plot(r["x"], r["y"], "s", ms=4.5, color="black")
            right, high = r["x"] > middle, r["y"] > level  # label towards the middle, so that it stays inside
            ax.annotate(f"retrained\n{r['g']:g} m, {r['tau']:g} s", (r["x"], r["y"]), textcoords="offset points",
                        xytext=(-5 if right else 5, -4 if high else 4), ha="right" if right else "left",
                        va="top" if high else "bottom", fontsize=FONT_SIZE - 1)
    ax.set_xlabel("Throughput change, mean over drives (%)")
    ax.set_ylabel("MPG gain, mean over drives (%)")
    ax.grid(True)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3, frameon=False, fontsize=FONT_SIZE - 1,
              title="h_max = max(g, τ v), evaluation time; ■ retrained", title_fontsize=FONT_SIZE - 1)


def generalisation_scatter(ax, runs):
    """MPG gain against the drive's waviness, one dot per (drive, seed): west and east in two colours,
    the evaluation drives as stars."""
    colors = {"west": "tab:blue", "east": "tab:orange"}
    for direction, sub in runs.groupby("direction", sort=False):
        unseen = sub[~sub["role"].str.startswith("eval")]
        ev = sub[sub["role"].str.startswith("eval")]
        ax.plot(unseen["waviness_m_s_per_s"], unseen["mpg_gain_pct"], ".", ms=3, alpha=0.7,
                color=colors.get(direction), label=f"{direction} drives")
        if len(ev):
            ax.plot(ev["waviness_m_s_per_s"], ev["mpg_gain_pct"], "*", ms=6, color=colors.get(direction),
                    mec="black", mew=0.4, label=f"{direction}: evaluation drives 1-6")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.set_xlabel("Waviness of the drive, mean |Δv| per second (m/s$^2$)")
    ax.set_ylabel("MPG gain at 4 % (%)")
    ax.grid(True)
    ax.legend(loc="upper left", frameon=False)
