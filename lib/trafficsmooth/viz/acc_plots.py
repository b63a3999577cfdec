"""Figures of the ACC comparison (issue 22, :mod:`trafficsmooth.studies.acc_comparison`): the gains per cell and
controller as dots, the smoothing per AV, and the set speed a policy commands against the speed it drives."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..studies.acc_comparison import CONTROLLERS
from .plots import LEADER_COLOR

ACC_COLORS = {"rl_set_speed": "tab:blue", "rl_set_speed_gap": "tab:cyan", "rl_set_speed_own": "tab:purple",
              "acc_limit": "0.45", "acc_planner": "tab:olive", "fs": "tab:orange", "rl_accel": "tab:red"}
"""One colour per controller of :data:`~trafficsmooth.studies.acc_comparison.CONTROLLERS`."""
ACC_MARKERS = {"rl_set_speed": "o", "rl_set_speed_gap": "D", "rl_set_speed_own": "v", "acc_limit": "s",
               "acc_planner": "P", "fs": "^", "rl_accel": "X"}


def controller_dots(ax, cells: Sequence[str], values: Mapping[str, Sequence[Sequence[float]]],
                    means: Mapping[str, Sequence[float]]) -> None:
    """Per cell (x), each controller at its own offset: its runs (one per seed) as small dots and their mean as
    a larger marker. ``values[name][i]`` are the gains (%) of controller ``name`` in cell ``i``, ``means`` their
    means (from :func:`trafficsmooth.studies.acc_comparison.dot_data`)."""
    names = [n for n in CONTROLLERS if n in values]
    width = 0.8 / max(len(names), 1)
    for j, name in enumerate(names):
        offset = (j - (len(names) - 1) / 2) * width
        for i, runs in enumerate(values[name]):
            v = np.asarray(runs, dtype=float)
            if v.size > 1:
                ax.plot(np.full(v.size, i + offset), v, ".", ms=2, color=ACC_COLORS[name], alpha=0.5)
        ax.plot(np.arange(len(cells)) + offset, means[name], ACC_MARKERS[name], ms=3.5, color=ACC_COLORS[name],
                label=CONTROLLERS[name], ls="none")
    for i in range(1, len(cells)):
        ax.axvline(i - 0.5, color="0.85", lw=0.5)
    ax.set_xticks(np.arange(len(cells)), cells, rotation=90)
    ax.set_xlim(-0.5, len(cells) - 0.5)
    ax.set_ylabel("MPG gain over all IDM (%)")
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.grid(True, axis="y")


def per_av_curves(ax, smoothing: pd.DataFrame, metric: str, ylabel: str) -> None:
    """``metric`` of every AV (x: AV number, 1 = the first behind the leader) per controller, from
    :func:`trafficsmooth.studies.acc_comparison.per_av_smoothing`; the leader's value as a dashed line (of the
    first controller's run; the leader drives the same in every run)."""
    for name in [n for n in CONTROLLERS if n in set(smoothing["controller"])]:
        sub = smoothing[(smoothing["controller"] == name) & (smoothing["kind"] == "av")].sort_values("av_number")
        ax.plot(sub["av_number"], sub[metric], marker=ACC_MARKERS[name], ms=3, lw=0.9, color=ACC_COLORS[name],
                label=CONTROLLERS[name])
    leader = smoothing[smoothing["kind"] == "leader"][metric]
    if len(leader) and np.isfinite(leader.iloc[0]):
        ax.axhline(float(leader.iloc[0]), color=LEADER_COLOR, lw=0.8, ls="--", label="trajectory leader")
    ax.set_xlabel("AV number (1 = first behind the leader)")
    ax.set_ylabel(ylabel)
    ax.grid(True)


def set_speed_plot(ax, trace: pd.DataFrame) -> None:
    """The set speed a policy commands (from :func:`trafficsmooth.studies.acc_comparison.set_speed_trace`), the
    speed its AV drives and the speed of the vehicle ahead (m/s) against time, with the ACC alone's set speed
    (the planner's target) dotted."""
    t = trace["t_s"].to_numpy() / 60.0
    ax.plot(t, trace["leader_speed_m_s"], color="0.6", lw=0.7, label="vehicle ahead")
    ax.plot(t, trace["speed_m_s"], color="tab:blue", lw=0.9, label="AV speed")
    ax.plot(t, trace["set_speed_m_s"], color="tab:red", lw=0.8, label="set speed (policy)")
    ax.plot(t, trace["acc_set_speed_m_s"], color="black", lw=0.8, ls=":", label="planner's target (ACC alone)")
    ax.set_xlabel("Time (min)")
    ax.set_ylabel("Speed (m/s)")
    ax.set_ylim(bottom=0)
    ax.grid(True)
