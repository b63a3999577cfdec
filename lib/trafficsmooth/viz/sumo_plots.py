"""Figures of the SUMO referee (notebook ``sumo_validation``): both engines' speed traces, their largest speed
difference over time, each engine's MPG gain per drive, and a time-space diagram per lane of the multi-lane
highway with the AVs marked."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..evaluation.metrics import Recorder
from ..sim.simulator import AV
from ..sumo.highway import HighwayRecord
from .plots import FONT_SIZE, time_space

ENGINE_STYLE = {"project": dict(ls="-", lw=1.0), "sumo": dict(ls=(0, (3, 2)), lw=1.2)}
"""Line style of each engine (the project's solid, SUMO's dashed over it)."""
CONTROLLER_COLORS = {"rl": "tab:blue", "fs": "tab:orange", "pi": "tab:green", "acc": "tab:purple"}
CONTROLLER_LABELS = {"rl": "RL", "fs": "FollowerStopper", "pi": "PI with saturation", "acc": "ACC"}


def speed_traces(ax, runs: Mapping[str, Recorder], slots: Sequence[int]) -> None:
    """Speeds (m/s) over time (s) of the vehicles in ``slots`` in each engine's record ``runs``
    ({"project": rec, "sumo": rec}), one colour per slot, one line style per engine."""
    for n, slot in enumerate(slots):
        colour = f"C{n}"
        for engine, rec in runs.items():
            ax.plot(rec.t, rec.v[: rec.n, slot], color=colour, **ENGINE_STYLE[engine],
                    label=f"follower {slot}" if engine == "project" else None)
    for engine, style in ENGINE_STYLE.items():
        ax.plot([], [], color="0.3", **style, label="project" if engine == "project" else "SUMO")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Speed (m/s)")


def max_speed_difference(ax, pairs: Mapping[str, tuple[Recorder, Recorder]], floor: float = 1e-16) -> None:
    """max over followers of |v_project - v_SUMO| (m/s) at each time (s), log scale, one line per label of
    ``pairs`` ({label: (project record, SUMO record)})."""
    for n, (label, (a, b)) in enumerate(pairs.items()):
        dv = np.abs(a.v[: a.n, 1:] - b.v[: b.n, 1:]).max(axis=1)
        ax.plot(a.t, np.maximum(dv, floor), color=f"C{n + 4}", lw=0.9, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Largest |Δv| over followers (m/s)")


def gain_bars(ax, table: pd.DataFrame, penetration: float, controllers: Sequence[str] = ("rl", "fs", "pi"),
              engines: Sequence[tuple[str, str]] = (("project_mpg_gain_pct", "project"),
                                                    ("sumo_mpg_gain_pct", "SUMO"))) -> None:
    """MPG gain (%) per evaluation drive at one penetration: for each controller, one bar per engine (the mean
    over model seeds; the whiskers the seeds' range); the SUMO bar hatched."""
    sel = table[np.isclose(table["penetration_pct"], penetration)]
    drives = sorted(sel["index"].unique())
    groups = [(c, col, eng) for c in controllers if (sel["controller"] == c).any() for col, eng in engines]
    width = 0.8 / max(len(groups), 1)
    for n, (c, col, eng) in enumerate(groups):
        g = sel[sel["controller"] == c].groupby("index")[col]
        mean, lo, hi = g.mean().reindex(drives), g.min().reindex(drives), g.max().reindex(drives)
        xs = np.arange(len(drives)) + (n - (len(groups) - 1) / 2) * width
        ax.bar(xs, mean, width, color=CONTROLLER_COLORS.get(c, "0.5"), alpha=1.0 if eng == "project" else 0.55,
               hatch=None if eng == "project" else "////", edgecolor="0.2", lw=0.4,
               label=f"{CONTROLLER_LABELS.get(c, c)}, {eng}")
        err = np.vstack([mean - lo, hi - mean])
        if (err > 0).any():
            ax.errorbar(xs, mean, yerr=err, fmt="none", ecolor="0.1", elinewidth=0.6, capsize=1.5)
    ax.axhline(0.0, color="0.2", lw=0.6)
    ax.set_xticks(np.arange(len(drives)), [str(d) for d in drives])
    ax.set_xlabel("Evaluation drive (1: free flow … 6: most waves)")
    ax.set_ylabel("MPG gain over all-IDM (%)")


def lane_time_space(axes, rec: HighwayRecord, vmax: float = 35.0, av_marker_every: int = 50):
    """One time-space diagram per lane (``axes``, one per lane) of a multi-lane run: every vehicle while it is in
    that lane, coloured by speed; the AVs' positions marked in black every ``av_marker_every`` steps. Returns the
    last ``LineCollection`` (for the colour bar)."""
    t = np.arange(rec.x.shape[0]) * rec.dt
    avs = rec.kind == AV
    lc = None
    for lane, ax in enumerate(axes):
        here = rec.lane == lane
        x = np.where(here, rec.x, np.nan)
        lc = time_space(ax, t, x, np.where(here, rec.v, np.nan), warmup_end=None, vmax=vmax, max_segments=60_000)
        k = np.arange(0, len(t), av_marker_every)
        xa = x[k][:, avs]
        tt = np.broadcast_to(t[k][:, None], xa.shape)
        ok = np.isfinite(xa)
        ax.scatter(tt[ok], xa[ok] * 1e-3, s=0.6, color="black", lw=0, zorder=5, rasterized=True)
        ax.set_title(f"lane {lane}", fontsize=FONT_SIZE)
    return lc


def penetration_panels(axes, table: pd.DataFrame, title: str, penetrations: Sequence[float] = (4.0, 10.0),
                       markers: Mapping[float, pd.Series] | None = None, marker_label: str = "", **bar_kwargs):
    """:func:`gain_bars` of ``table`` at each penetration (%) on ``axes`` (one per penetration, sharing the gain
    axis, labelled once on the left), titled ``title.format(pct)``; ``markers``: per penetration, a value per
    drive index drawn as black diamonds (``marker_label``). Returns the first panel's legend (handles, labels)."""
    for ax, pct in zip(axes, penetrations, strict=True):
        gain_bars(ax, table, pct, **bar_kwargs)
        if markers is not None and pct in markers:
            drives = sorted(table["index"].unique())
            ax.plot(range(len(drives)), markers[pct].reindex(drives).to_numpy(), "kD", ms=3.5, label=marker_label)
        ax.set_title(title.format(pct), loc="left")
    for ax in axes[1:]:
        ax.tick_params(labelleft=False)
        ax.set_ylabel("")
    return axes[0].get_legend_handles_labels()
