"""The speed planner's figures (notebook ``speed_planner``): per evaluation drive, the leader's speed, the
INRIX segment speeds it drives through and the planner's target; and real against synthetic INRIX on one
drive. Times in s, positions in km on the axes (m in the data), speeds in m/s."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from ..controllers.planner import PlannerParams, SpeedPlanner, segments_for_drive
from ..data.drives import Drive, eval_drive, load_drive
from ..data.inrix import SegmentSpeeds, has_inrix
from ..data.synthetic_inrix import SyntheticParams
from . import plots

TARGET_OFFSETS = (0.0, 1000.0)
"""Where the figure reads the planner's target: at the vehicle and 1 km ahead (m)."""
PLOT_DT = 1.0
"""Time step of the plotted speed and target curves (s)."""
TRACK_MARGIN_KM = (3.0, 2.0)
"""Position axis: this far before the drive's start and beyond its end (km)."""


@dataclass(frozen=True)
class PlannerDrive:
    """One evaluation drive with the segment speeds its planner reads (real INRIX, or synthetic)."""

    index: int
    """Evaluation index (1..6)."""
    drive: Drive
    segments: SegmentSpeeds
    planner: SpeedPlanner
    real_inrix: bool

    @property
    def source(self) -> str:
        return "real INRIX" if self.real_inrix else "synthetic INRIX"

    def record(self) -> dict:
        """What the figure's sidecar says about this drive."""
        return {"drive_index": self.index, "drive": self.drive.name, "inrix": self.source,
                "synthetic_params": None if self.real_inrix else dataclasses.asdict(SyntheticParams())}


def planner_drive(index: int, data_root: str | None = None, seed: int = 0,
                  params: PlannerParams | None = None) -> PlannerDrive:
    """Evaluation drive ``index`` (1..6) and its planner (``params``, default :class:`PlannerParams`): real
    INRIX where the drive has it, else synthetic INRIX drawn with ``seed``."""
    name = eval_drive(index)
    drive = load_drive(name, data_root)
    segments = segments_for_drive(drive, data_root, synthetic_if_missing=True, seed=seed)
    return PlannerDrive(index, drive, segments, SpeedPlanner.from_segments(segments, params or PlannerParams()),
                        has_inrix(name, data_root))


def track_limits(drive: Drive) -> tuple[float, float]:
    """Position-axis limits (km) around the drive."""
    return -TRACK_MARGIN_KM[0], drive.x[-1] / 1000.0 + TRACK_MARGIN_KM[1]


def segment_heat_map(ax, seg: SegmentSpeeds, t_end: float):
    """Segment speeds as cells: update k holds until update k+1 (the last until ``t_end``, s), each segment
    from its start to its end; returns the mesh (for a colour bar)."""
    t_edges = np.append(seg.update_times, max(t_end, seg.update_times[-1] + 1.0))
    x_edges = np.append(seg.segment_starts, seg.segment_ends[-1])
    return ax.pcolormesh(t_edges, x_edges / 1000.0, seg.speeds.T, cmap=plots.SPEED_CMAP, vmin=0.0,
                         vmax=plots.SPEED_VMAX, shading="flat", rasterized=True)


def draw_track(ax, drive: Drive, width: float, halo: float) -> None:
    """The drive's position over time: a black line of ``width`` on a white one of ``halo`` (points), readable
    over any speed colour."""
    ax.plot(drive.t, drive.x / 1000.0, color="white", lw=halo)
    ax.plot(drive.t, drive.x / 1000.0, color="black", lw=width, label="the drive")


def _drive_column(axes, pd_: PlannerDrive, first: bool):
    """Drive ``pd_`` into a column of three axes (leader speed, segment speeds, planner target); returns the
    heat map and a one-line summary."""
    ax_v, ax_h, ax_p = axes
    drive, seg = pd_.drive, pd_.segments
    step = round(PLOT_DT / (drive.t[1] - drive.t[0]))
    t, x, v = drive.t[::step], drive.x[::step], drive.v[::step]
    target = pd_.planner.targets(t, x, offsets=TARGET_OFFSETS)  # (n, 2) m/s
    x_lim = track_limits(drive)
    ax_v.plot(t, v, color=plots.LEADER_COLOR, lw=0.7, label="trajectory leader")
    ax_v.set_title(f"Drive {pd_.index}\n{pd_.source}", loc="left")
    mesh = segment_heat_map(ax_h, seg, drive.duration)
    draw_track(ax_h, drive, width=0.6, halo=1.4)
    ax_h.set_ylim(*x_lim)
    ax_p.plot(t, v, color="0.75", lw=0.5, label="drive speed")
    ax_p.plot(t, target[:, 0], color=plots.FIRST_AV_COLOR, lw=0.9, label="target at the vehicle")
    ax_p.plot(t, target[:, 1], color=plots.FIRST_AV_COLOR, lw=0.7, ls="--", label="target 1 km ahead")
    ax_p.set_xlabel("Time (s)")
    for ax in (ax_v, ax_p):
        ax.set_ylim(0, 36)
        ax.grid(True)
    ax_v.set_xlim(min(seg.update_times[0], 0.0), drive.duration)
    if first:
        ax_v.set_ylabel("Leader speed (m/s)")
        ax_h.set_ylabel("Position (km)")
        ax_p.set_ylabel("Planner target (m/s)")
    summary = (f"drive {pd_.index} ({drive.name}, {pd_.source}): {seg.n_updates} updates x {seg.n_segments} "
               f"segments; target {target[:, 0].min():.1f}..{target[:, 0].max():.1f} m/s")
    return mesh, summary


def planner_drives_figure(drives: Sequence[PlannerDrive]):
    """Every drive in one figure: a column per drive; rows leader speed, segment speeds, planner target.
    Returns the figure and one summary line per drive."""
    with plots.paper_style():
        fig, axes = plt.subplots(3, len(drives), figsize=(plots.DOUBLE_COLUMN, 5.2), squeeze=False, sharex="col",
                                 sharey="row", height_ratios=[1.0, 1.4, 1.0])
        columns = [_drive_column(axes[:, j], d, j == 0) for j, d in enumerate(drives)]
        for ax in axes[:2].flat:
            plt.setp(ax.get_xticklabels(), visible=False)
        fig.colorbar(columns[-1][0], ax=axes[1, :], label="Segment speed (m/s)", fraction=0.03, pad=0.01)
        handles = [h for row in (0, 1, 2) for h in zip(*axes[row, 0].get_legend_handles_labels(), strict=True)]
        fig.legend(*zip(*handles, strict=True), loc="outside lower center", ncol=len(handles), frameon=False)
        fig.suptitle("Speed planner on the evaluation drives: INRIX segment speeds as broadcast and the target "
                     "speed (the leader's positions stand in for the first AV's)")
    return fig, [summary for _, summary in columns]


def inrix_comparison_figure(drive: Drive, index: int, real: SegmentSpeeds, synthetic: SegmentSpeeds, seed: int,
                            rmse: float, rmse_constant: float, n_cells: int):
    """Real (left) against synthetic (right) segment speeds of one drive, with the RMSE in the title."""
    x_lim = track_limits(drive)
    t_lim = (min(real.update_times[0], synthetic.update_times[0]), drive.duration)
    with plots.paper_style():
        fig, axes = plt.subplots(1, 2, figsize=(plots.DOUBLE_COLUMN, 2.6), sharex=True, sharey=True,
                                 layout="constrained")
        for ax, seg, label in ((axes[0], real, "Real INRIX"), (axes[1], synthetic, f"Synthetic INRIX (seed {seed})")):
            mesh = segment_heat_map(ax, seg, drive.duration)
            draw_track(ax, drive, width=0.7, halo=1.6)
            ax.set_title(f"{label}: {seg.n_segments} segments, {seg.n_updates} updates", loc="left")
            ax.set_xlabel("Time since the drive's start (s)")
            ax.set_xlim(*t_lim)
            ax.set_ylim(*x_lim)
        axes[0].set_ylabel("Position (km)")
        fig.colorbar(mesh, ax=axes, label="Speed (m/s)", fraction=0.04, pad=0.01)
        fig.suptitle(f"Drive {index}: synthetic vs real segment speeds, RMSE {rmse:.2f} m/s over "
                     f"{n_cells} cells (constant drive-mean speed: {rmse_constant:.2f} m/s)")
    return fig
