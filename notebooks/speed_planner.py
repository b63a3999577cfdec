# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: kernelspec,-jupytext.text_representation.jupytext_version
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The speed planner on the evaluation drives (§II-B)
#
# The figure `speed_planner_drives` has one column per evaluation drive (1 = free flow ... 6 = heaviest
# stop-and-go, `data/splits.json`), and in each column, on a shared time axis:
#
# 1. the drive's speed;
# 2. the INRIX segment speeds it was matched with (real INRIX where it exists, else synthetic INRIX from
#    `trafficsmooth.synthetic_inrix`), as broadcast (already delayed): a time-position heat map, each update
#    held until the next, with the drive's trajectory overlaid;
# 3. the target speed of the speed planner (`trafficsmooth.planner`, Fu et al.'s uniform 5 km window with the
#    15 m/s congestion cut-off) that a vehicle following the drive's trajectory would read at its own position
#    and 1 km ahead. The trajectory leader's positions stand in for the first AV's (in the simulation the
#    first AV drives some vehicles behind the leader, so it reaches each position a little later).
#
# `synthetic_vs_real_inrix` puts the real INRIX of one drive next to the synthetic INRIX generated from the
# drive alone, with the RMSE of the synthetic speeds at the real (update time, segment centre) cells.
#
# Each figure is written as PNG and PDF with a JSON provenance record (parameters, data SHA-256).
# Run alone with
# `.venv/bin/python -m papermill -k python3 notebooks/speed_planner.ipynb output/notebooks/speed_planner.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check: the first two drives and the comparison).

# %% tags=["parameters"]
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
out_dir = "../figures"  # figures; relative paths start at notebooks/
smoke = False  # True: only the first two selected drives and the comparison figure (well under a minute)
drives = "eval"  # "eval": the six evaluation drives; or evaluation indices 1..6, e.g. "1 6" or [3, 4]
seed = 0  # seed of the synthetic INRIX (segments and update phase)
compare_drive = 6  # evaluation index (1..6) of the real-vs-synthetic INRIX figure
field_shift = False  # planner option: read old plans 4.2 m/s x age further downstream (field deployment)
models_dir = "../models"  # unused here (no models); kept for the common interface

# %%
from trafficsmooth import experiments as ex

smoke, out_dir, models_dir, data_root, seed = ex.check_common(smoke, out_dir, models_dir, data_root, seed)
if isinstance(drives, str) and drives.strip() == "eval":
    drives = [1, 2, 3, 4, 5, 6]
else:
    drives = ex.check_int_list("drives", drives, minimum=1, maximum=6)
compare_drive = ex.check_int("compare_drive", compare_drive, minimum=1, maximum=6)
field_shift = ex.check_bool("field_shift", field_shift)
PARAMS = dict(data_root=data_root, out_dir=out_dir, smoke=smoke, drives=drives, seed=seed,
              compare_drive=compare_drive, field_shift=field_shift)
RECORD_PARAMS = {k: (str(v) if v is not None and k in ("data_root", "out_dir") else v) for k, v in PARAMS.items()}

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np

from trafficsmooth import outputs, plots
from trafficsmooth.data import data_root as find_data_root
from trafficsmooth.data import load_drive, load_splits
from trafficsmooth.inrix import has_inrix, load_inrix
from trafficsmooth.planner import PlannerParams, SpeedPlanner, segments_for_drive
from trafficsmooth.synthetic_inrix import SyntheticParams, covered_cells, speeds_at_real_cells, synthetic_inrix
from trafficsmooth.synthetic_inrix import rmse as rmse_of

DATA_ROOT, _ = ex.prepare_run(out_dir, None, data_root, smoke)
BASE = find_data_root(DATA_ROOT).resolve()
EVAL_NAMES = load_splits()["eval"]
SELECTED = ex.effective(smoke, drives=drives).drives
PLANNER_PARAMS = dataclasses.replace(PlannerParams(), field_shift=field_shift)
PLOT_DT = 1.0  # time step of the target-speed curve (s)
print(f"outputs in {out_dir}; drives {SELECTED}; smoke={smoke}; planner {PLANNER_PARAMS}")


# %%
def checksums(drive, seg) -> dict:
    """SHA-256 of the drive file (relative to the data folder) and of the INRIX files behind ``seg``."""
    try:
        key = str(drive.path.resolve().relative_to(BASE))
    except ValueError:
        key = str(drive.path)
    out = {key: drive.sha256}
    out.update({k: v for k, v in seg.sha256.items() if k != str(drive.path)})
    return out


def cell_edges(seg, t_end: float, x_lo: float, x_hi: float):
    """Time edges (update k holds until update k+1; the last until t_end) and position edges (m)."""
    t_edges = np.append(seg.update_times, max(t_end, seg.update_times[-1] + 1.0))
    x_edges = np.append(seg.segment_starts, seg.segment_ends[-1])
    return t_edges, x_edges


def heat_map(ax, seg, t_end, x_lim):
    t_edges, x_edges = cell_edges(seg, t_end, *x_lim)
    return ax.pcolormesh(t_edges, x_edges / 1000.0, seg.speeds.T, cmap=plots.SPEED_CMAP, vmin=0.0,
                         vmax=plots.SPEED_VMAX, shading="flat", rasterized=True)


def drive_column(axes, index: int, first: bool):
    """Draw drive ``index`` into a column of three axes (leader speed, segment speeds, planner target);
    returns the heat map (for the colour bar), the provenance of the column and a one-line summary."""
    ax_v, ax_h, ax_p = axes
    name = EVAL_NAMES[index - 1]
    drive = load_drive(name, DATA_ROOT)
    real = has_inrix(name, DATA_ROOT)
    seg = segments_for_drive(drive, DATA_ROOT, synthetic_if_missing=True, seed=seed)
    planner = SpeedPlanner.from_segments(seg, PLANNER_PARAMS)
    step = int(round(PLOT_DT / (drive.t[1] - drive.t[0])))
    t, x, v = drive.t[::step], drive.x[::step], drive.v[::step]
    target = planner.targets(t, x, offsets=(0.0, 1000.0))           # (n, 2) m/s
    x_lim = (-3.0, drive.x[-1] / 1000.0 + 2.0)                         # km
    source = "real INRIX" if real else "synthetic INRIX"
    ax_v.plot(t, v, color=plots.LEADER_COLOR, lw=0.7, label="trajectory leader")
    ax_v.set_title(f"Drive {index}\n{source}", loc="left")
    mesh = heat_map(ax_h, seg, drive.duration, x_lim)
    ax_h.plot(drive.t, drive.x / 1000.0, color="white", lw=1.4)
    ax_h.plot(drive.t, drive.x / 1000.0, color="black", lw=0.6, label="the drive")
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
    record = {"drive_index": index, "drive": name, "inrix": source,
              "synthetic_params": None if real else dataclasses.asdict(SyntheticParams()),
              "checksums": checksums(drive, seg)}
    summary = (f"drive {index} ({name}, {source}): {seg.n_updates} updates x {seg.n_segments} segments; "
               f"target {target[:, 0].min():.1f}..{target[:, 0].max():.1f} m/s")
    return mesh, record, summary


def planner_figure(indices):
    """Every selected drive in one figure: a column per drive, rows leader speed, segment speeds, target."""
    n = len(indices)
    with plots.paper_style():
        fig, axes = plt.subplots(3, n, figsize=(plots.DOUBLE_COLUMN, 5.2), squeeze=False, sharex="col", sharey="row",
                                 height_ratios=[1.0, 1.4, 1.0])
        columns = [drive_column(axes[:, j], i, j == 0) for j, i in enumerate(indices)]
        for ax in axes[:2].flat:
            plt.setp(ax.get_xticklabels(), visible=False)
        fig.colorbar(columns[-1][0], ax=axes[1, :], label="Segment speed (m/s)", fraction=0.03, pad=0.01)
        handles = [h for row in (0, 1, 2) for h in zip(*axes[row, 0].get_legend_handles_labels(), strict=True)]
        fig.legend(*zip(*handles, strict=True), loc="outside lower center", ncol=len(handles), frameon=False)
        fig.suptitle("Speed planner on the evaluation drives: INRIX segment speeds as broadcast and the target "
                     "speed (the leader's positions stand in for the first AV's)")
    checks, drives_rec = {}, []
    for _, rec, summary in columns:
        checks |= rec.pop("checksums")
        drives_rec.append(rec)
        print(summary)
    record = outputs.provenance({**RECORD_PARAMS, "planner_params": dataclasses.asdict(PLANNER_PARAMS),
                                 "drives_shown": drives_rec,
                                 "target_proxy": "trajectory leader's positions stand in for the first AV's"},
                                data_checksums=checks, seed=seed, data_root=DATA_ROOT)
    written = outputs.save_figure(fig, out_dir / "speed_planner_drives", record=record)
    print(f"-> {[p.name for p in written]}")
    return fig


# %%
fig = planner_figure(SELECTED)
plt.show()
plt.close(fig)

# %% [markdown]
# ## Real versus synthetic INRIX
#
# The synthetic segment speeds are generated from the drive alone (adaptive smoothing, random segments,
# 60 s updates, 3 min delay). The RMSE is over the real (update time, segment centre) cells: the synthetic
# value there is the one the planner would read (latest synthetic update, segment containing the centre).
# `scripts/validate_synthetic_inrix.py` gives the table over all 11 drives with real INRIX.

# %%
name = EVAL_NAMES[compare_drive - 1]
drive = load_drive(name, DATA_ROOT)
real = load_inrix(name, DATA_ROOT)
syn = synthetic_inrix(drive, seed=seed)
seen = speeds_at_real_cells(syn, real)
ok = covered_cells(real, drive) & np.isfinite(seen)  # the cells scripts/validate_synthetic_inrix.py scores
rmse = rmse_of(seen[ok] - real.speeds[ok])
baseline = rmse_of(drive.v.mean() - real.speeds[ok])
x_lim = (-3.0, drive.x[-1] / 1000.0 + 2.0)
t_lim = (min(real.update_times[0], syn.update_times[0]), drive.duration)
with plots.paper_style():
    fig, axes = plt.subplots(1, 2, figsize=(plots.DOUBLE_COLUMN, 2.6), sharex=True, sharey=True,
                             layout="constrained")
    for ax, seg, label in ((axes[0], real, "Real INRIX"), (axes[1], syn, f"Synthetic INRIX (seed {seed})")):
        mesh = heat_map(ax, seg, drive.duration, x_lim)
        ax.plot(drive.t, drive.x / 1000.0, color="white", lw=1.6)
        ax.plot(drive.t, drive.x / 1000.0, color="black", lw=0.7)
        ax.set_title(f"{label}: {seg.n_segments} segments, {seg.n_updates} updates", loc="left")
        ax.set_xlabel("Time since the drive's start (s)")
        ax.set_xlim(*t_lim)
        ax.set_ylim(*x_lim)
    axes[0].set_ylabel("Position (km)")
    fig.colorbar(mesh, ax=axes, label="Speed (m/s)", fraction=0.04, pad=0.01)
    fig.suptitle(f"Drive {compare_drive}: synthetic vs real segment speeds, RMSE {rmse:.2f} m/s over "
                 f"{int(ok.sum())} cells (constant drive-mean speed: {baseline:.2f} m/s)")
record = outputs.provenance(
    {**RECORD_PARAMS, "drive": name,
     "rmse_m_s": rmse, "rmse_constant_m_s": baseline, "n_cells": int(ok.sum()),
     "synthetic_params": dataclasses.asdict(SyntheticParams())},
    data_checksums=checksums(drive, real), seed=seed, data_root=DATA_ROOT)
written = outputs.save_figure(fig, out_dir / "synthetic_vs_real_inrix", record=record)
print(f"drive {compare_drive}: RMSE {rmse:.2f} m/s (baseline {baseline:.2f}) -> {[p.name for p in written]}")
plt.show()
plt.close(fig)
