"""Figures of the ACC comparison (issue 22, :mod:`trafficsmooth.studies.acc_comparison`): the gains per cell and
controller as dots, the smoothing per AV, and the set speed a policy commands against the speed it drives."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from ..studies.acc_comparison import CONTROLLERS
from . import comparison_plots
from .comparison_plots import Style

ACC_COLORS = {"rl_set_speed": "tab:blue", "rl_set_speed_tanh": "tab:brown", "rl_set_speed_wide": "tab:pink",
              "rl_set_speed_gap": "tab:cyan",
              "rl_set_speed_own": "tab:purple", "acc_limit": "0.45", "acc_planner": "tab:olive", "fs": "tab:orange",
              "rl_accel": "tab:red"}
"""One colour per controller of :data:`~trafficsmooth.studies.acc_comparison.CONTROLLERS`."""
ACC_MARKERS = {"rl_set_speed": "o", "rl_set_speed_tanh": "*", "rl_set_speed_wide": "p",
               "rl_set_speed_gap": "D", "rl_set_speed_own": "v",
               "acc_limit": "s", "acc_planner": "P", "fs": "^", "rl_accel": "X"}
ACC_STYLES = {name: Style(label, ACC_COLORS[name], ACC_MARKERS[name]) for name, label in CONTROLLERS.items()}


def controller_dots(ax, cells: Sequence[str], values: Mapping[str, Sequence[Sequence[float]]],
                    means: Mapping[str, Sequence[float]]) -> None:
    """The dots per cell and controller (:func:`~trafficsmooth.viz.comparison_plots.entry_dots`), from
    :func:`trafficsmooth.studies.acc_comparison.dot_data`."""
    comparison_plots.entry_dots(ax, cells, values, means, ACC_STYLES)


def per_av_curves(ax, smoothing: pd.DataFrame, metric: str, ylabel: str) -> None:
    """``metric`` of every AV per controller (:func:`~trafficsmooth.viz.comparison_plots.per_av_curves`), from
    :func:`trafficsmooth.studies.acc_comparison.per_av_smoothing`."""
    comparison_plots.per_av_curves(ax, smoothing, metric, ylabel, ACC_STYLES, "controller")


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
