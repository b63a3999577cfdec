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
#    `trafficsmooth.data.synthetic_inrix`), as broadcast (already delayed): a time-position heat map, each update
#    held until the next, with the drive's trajectory overlaid;
# 3. the target speed of the speed planner (`trafficsmooth.controllers.planner`, Fu et al.'s uniform 5 km window with the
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

# %%
from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start


def _drives(name, value, checked):
    if isinstance(value, str) and value.strip() == "eval":
        return [1, 2, 3, 4, 5, 6]
    return spec.integers(1, 6)(name, value, checked)


NB = start("speed_planner", globals(), {
    "drives": _drives,
    "compare_drive": spec.integer(1, 6),
    "field_shift": spec.boolean(),
}, cut=("drives",))

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np

from trafficsmooth.common import outputs
from trafficsmooth.controllers.planner import PlannerParams
from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.data.inrix import load_inrix
from trafficsmooth.data.synthetic_inrix import SyntheticParams, covered_cells, speeds_at_real_cells, synthetic_inrix
from trafficsmooth.data.synthetic_inrix import rmse as rmse_of
from trafficsmooth.viz import planner_plots

DATA_ROOT = NB.data_root
SELECTED = NB.effective.drives
PLANNER_PARAMS = dataclasses.replace(PlannerParams(), field_shift=field_shift)
print(f"outputs in {out_dir}; drives {SELECTED}; smoke={smoke}; planner {PLANNER_PARAMS}")

# %%
DRIVES = [planner_plots.planner_drive(i, DATA_ROOT, seed=seed, params=PLANNER_PARAMS) for i in SELECTED]
fig, summaries = planner_plots.planner_drives_figure(DRIVES)
print("\n".join(summaries))
REC = NB.record([d.drive.name for d in DRIVES],
                planner_params=dataclasses.asdict(PLANNER_PARAMS), drives_shown=[d.record() for d in DRIVES],
                target_proxy="trajectory leader's positions stand in for the first AV's")
written = outputs.save_figure(fig, out_dir / "speed_planner_drives", record=REC)
print(f"-> {[p.name for p in written]}")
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
name = eval_drive(compare_drive)
drive = load_drive(name, DATA_ROOT)
real = load_inrix(name, DATA_ROOT)
syn = synthetic_inrix(drive, seed=seed)
seen = speeds_at_real_cells(syn, real)
ok = covered_cells(real, drive) & np.isfinite(seen)  # the cells scripts/validate_synthetic_inrix.py scores
rmse = rmse_of(seen[ok] - real.speeds[ok])
baseline = rmse_of(drive.v.mean() - real.speeds[ok])
fig = planner_plots.inrix_comparison_figure(drive, compare_drive, real, syn, seed, rmse, baseline, int(ok.sum()))
REC = NB.record([name], drive=name, rmse_m_s=rmse,
                rmse_constant_m_s=baseline, n_cells=int(ok.sum()), synthetic_params=dataclasses.asdict(SyntheticParams()))
written = outputs.save_figure(fig, out_dir / "synthetic_vs_real_inrix", record=REC)
print(f"drive {compare_drive}: RMSE {rmse:.2f} m/s (baseline {baseline:.2f}) -> {[p.name for p in written]}")
plt.show()
plt.close(fig)
